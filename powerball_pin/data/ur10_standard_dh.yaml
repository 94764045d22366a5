# The Universal Robots UR10 in standard DH (Universal Robots' published DH table). Axes 2, 3 and 4 are
# parallel and axes 5 and 6 meet (UR family). Velocity limits: UR's datasheet (120 deg/s for the base and
# shoulder, 180 deg/s for the others). SI units.
name: ur10
joints:
  - {name: shoulder_pan,  theta_offset: 0, d: 0.1273,   a: 0.0,     alpha: pi/2,  limits: {lower: -360 deg, upper: 360 deg, velocity: 120 deg/s}}
  - {name: shoulder_lift, theta_offset: 0, d: 0.0,      a: -0.612,  alpha: 0,     limits: {lower: -360 deg, upper: 360 deg, velocity: 120 deg/s}}
  - {name: elbow,         theta_offset: 0, d: 0.0,      a: -0.5723, alpha: 0,     limits: {lower: -180 deg, upper: 180 deg, velocity: 180 deg/s}}
  - {name: wrist_1,       theta_offset: 0, d: 0.163941, a: 0.0,     alpha: pi/2,  limits: {lower: -360 deg, upper: 360 deg, velocity: 180 deg/s}}
  - {name: wrist_2,       theta_offset: 0, d: 0.1157,   a: 0.0,     alpha: -pi/2, limits: {lower: -360 deg, upper: 360 deg, velocity: 180 deg/s}}
  - {name: wrist_3,       theta_offset: 0, d: 0.0922,   a: 0.0,     alpha: 0,     limits: {lower: -360 deg, upper: 360 deg, velocity: 180 deg/s}}
