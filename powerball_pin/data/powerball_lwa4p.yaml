# Schunk Powerball LWA 4P, nominal geometry.
# DH values: thesis Table 4.1 (standard DH, eq. 4.1: Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha)).
# Position limits: the symmetric limits of the thesis's appendix A (170, 110, 155, 170, 140, 170 deg).
# Velocity limits: 72 deg/s per joint, Schunk's catalogue figure for the LWA 4P modules
# (an assumption: the thesis gives no velocity limits; edit for your drives).
# SI units: metres, radians, rad/s; strings like "170 deg" or "-pi/2" are converted on load.
name: schunk_powerball_lwa4p
joints:
  - {name: joint_1, theta_offset: 0,     d: 0.205, a: 0.0,   alpha: -pi/2, limits: {lower: -170 deg, upper: 170 deg, velocity: 72 deg/s}}
  - {name: joint_2, theta_offset: -pi/2, d: 0.0,   a: 0.350, alpha: pi,    limits: {lower: -110 deg, upper: 110 deg, velocity: 72 deg/s}}
  - {name: joint_3, theta_offset: -pi/2, d: 0.0,   a: 0.0,   alpha: -pi/2, limits: {lower: -155 deg, upper: 155 deg, velocity: 72 deg/s}}
  - {name: joint_4, theta_offset: 0,     d: 0.305, a: 0.0,   alpha: pi/2,  limits: {lower: -170 deg, upper: 170 deg, velocity: 72 deg/s}}
  - {name: joint_5, theta_offset: 0,     d: 0.0,   a: 0.0,   alpha: -pi/2, limits: {lower: -140 deg, upper: 140 deg, velocity: 72 deg/s}}
  - {name: joint_6, theta_offset: 0,     d: 0.075, a: 0.0,   alpha: 0,     limits: {lower: -170 deg, upper: 170 deg, velocity: 72 deg/s}}
