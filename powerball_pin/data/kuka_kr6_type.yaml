# A KUKA KR 6-type arm (KR 6 R900 sixx dimensions) in standard DH: shoulder offset a1 0.025 m, upper arm
# a2 0.455 m, elbow offset a3 0.035 m, forearm d4 0.420 m, flange d6 0.080 m, base height d1 0.400 m.
# OPW family: spherical wrist, parallel axes 2 and 3. Limits from KUKA's KR 6 R900 sixx data sheet
# (axis 2 and 3 ranges shifted to this DH zero). SI units.
name: kuka_kr6_type
joints:
  - {name: a1, theta_offset: 0,     d: 0.400, a: 0.025, alpha: -pi/2, limits: {lower: -170 deg, upper: 170 deg, velocity: 360 deg/s}}
  - {name: a2, theta_offset: -pi/2, d: 0.0,   a: 0.455, alpha: 0,     limits: {lower: -100 deg, upper: 135 deg, velocity: 300 deg/s}}
  - {name: a3, theta_offset: 0,     d: 0.0,   a: 0.035, alpha: -pi/2, limits: {lower: -210 deg, upper: 66 deg, velocity: 360 deg/s}}
  - {name: a4, theta_offset: 0,     d: 0.420, a: 0.0,   alpha: pi/2,  limits: {lower: -185 deg, upper: 185 deg, velocity: 381 deg/s}}
  - {name: a5, theta_offset: 0,     d: 0.0,   a: 0.0,   alpha: -pi/2, limits: {lower: -120 deg, upper: 120 deg, velocity: 388 deg/s}}
  - {name: a6, theta_offset: 0,     d: 0.080, a: 0.0,   alpha: 0,     limits: {lower: -350 deg, upper: 350 deg, velocity: 615 deg/s}}
