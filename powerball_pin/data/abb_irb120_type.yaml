# An ABB IRB 120-type arm in standard DH (the published IRB 120 DH table: d1 0.290, a2 0.270, a3 0.070,
# d4 0.302, d6 0.072 m). OPW family: spherical wrist, parallel axes 2 and 3, elbow offset a3.
# Position and velocity limits from ABB's IRB 120 product specification. SI units.
name: abb_irb120_type
joints:
  - {name: joint_1, theta_offset: 0,     d: 0.290, a: 0.0,   alpha: -pi/2, limits: {lower: -165 deg, upper: 165 deg, velocity: 250 deg/s}}
  - {name: joint_2, theta_offset: -pi/2, d: 0.0,   a: 0.270, alpha: 0,     limits: {lower: -110 deg, upper: 110 deg, velocity: 250 deg/s}}
  - {name: joint_3, theta_offset: 0,     d: 0.0,   a: 0.070, alpha: -pi/2, limits: {lower: -110 deg, upper: 70 deg, velocity: 250 deg/s}}
  - {name: joint_4, theta_offset: 0,     d: 0.302, a: 0.0,   alpha: pi/2,  limits: {lower: -160 deg, upper: 160 deg, velocity: 320 deg/s}}
  - {name: joint_5, theta_offset: 0,     d: 0.0,   a: 0.0,   alpha: -pi/2, limits: {lower: -120 deg, upper: 120 deg, velocity: 320 deg/s}}
  - {name: joint_6, theta_offset: pi,    d: 0.072, a: 0.0,   alpha: 0,     limits: {lower: -360 deg, upper: 360 deg, velocity: 420 deg/s}}
