# A second 6R arm, to prove nothing is Powerball-only: the Universal Robots UR5 in standard DH
# (Universal Robots' published DH table). Unlike the Powerball it has offsets a2, a3 on parallel
# axes 2-3-4 and a non-spherical wrist (d5, d6), so no closed-form spherical-wrist IK applies.
# Velocity limits are the 180 deg/s of UR's datasheet. SI units.
name: ur5
joints:
  - {name: shoulder_pan,  theta_offset: 0, d: 0.089159, a: 0.0,      alpha: pi/2,  limits: {lower: -360 deg, upper: 360 deg, velocity: 180 deg/s}}
  - {name: shoulder_lift, theta_offset: 0, d: 0.0,      a: -0.425,   alpha: 0,     limits: {lower: -360 deg, upper: 360 deg, velocity: 180 deg/s}}
  - {name: elbow,         theta_offset: 0, d: 0.0,      a: -0.39225, alpha: 0,     limits: {lower: -180 deg, upper: 180 deg, velocity: 180 deg/s}}
  - {name: wrist_1,       theta_offset: 0, d: 0.10915,  a: 0.0,      alpha: pi/2,  limits: {lower: -360 deg, upper: 360 deg, velocity: 180 deg/s}}
  - {name: wrist_2,       theta_offset: 0, d: 0.09465,  a: 0.0,      alpha: -pi/2, limits: {lower: -360 deg, upper: 360 deg, velocity: 180 deg/s}}
  - {name: wrist_3,       theta_offset: 0, d: 0.0823,   a: 0.0,      alpha: 0,     limits: {lower: -360 deg, upper: 360 deg, velocity: 180 deg/s}}
frames:
  tool: {xyz: [0.0, 0.0, 0.12], rpy: [0, 0, pi/2]}
