# Schunk Powerball LWA 4P, nominal geometry.
# DH values: thesis Table 4.1 (standard DH, eq. 4.1: Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha)).
# Position limits: the symmetric limits of the thesis's appendix A (170, 110, 155, 170, 140, 170 deg).
# Velocity limits: 72 deg/s per joint, Schunk's catalogue figure for the LWA 4P modules
# (an assumption: the thesis gives no velocity limits; edit for your drives).
# Effort limits (N m): 370, 370, 176, 176, 41.6, 20.1, the <limit effort> of the same public ROS
#   description (ipa320/schunk_modular_robotics lwa4p.urdf.xacro), i.e. the peak torques of the
#   ERB 145 / ERB 115 / ERB 070 modules as that description gives them (the thesis gives no torques;
#   Schunk's catalogue could not be consulted: an assumption, check your modules' data sheets).
# Inertials (mass of the link each joint moves, centre of mass in that joint's DH frame i): ESTIMATES.
#   The arm is three two-axis Powerball modules (ERB 145 at the shoulder, joints 1-2; ERB 115 at the
#   elbow, joints 3-4; ERB 070 at the wrist, joints 5-6) joined by the 350 mm upper arm and 305 mm forearm.
#   Masses: the per-link masses of the public ROS description ipa320/schunk_modular_robotics
#   (schunk_description/urdf/lwa4p/lwa4p.urdf.xacro, links arm_1..arm_6: 0.294, 1.683, 2.1, 1.683,
#   0.807, 0.819 kg; there they are commented out, i.e. unverified); Schunk's catalogue module masses
#   could not be consulted when this was written. Centres of mass: ours, each module's mass at the
#   intersection of its two axes and each tube at its midpoint. Replace with measured values if you have them.
# Compliance: 0 (unknown until calibrated; powerball calibrate estimates it).
# SI units: metres, radians, rad/s, kg, rad/Nm; strings like "170 deg", "-pi/2" or "2.1 kg" are converted on load.
name: schunk_powerball_lwa4p
joints:
  - {name: joint_1, theta_offset: 0,     d: 0.205, a: 0.0,   alpha: -pi/2, limits: {lower: -170 deg, upper: 170 deg, velocity: 72 deg/s, effort: 370 Nm},
     inertial: {mass: 0.294 kg, com: [0, 0, 0]}}
  - {name: joint_2, theta_offset: -pi/2, d: 0.0,   a: 0.350, alpha: pi,    limits: {lower: -110 deg, upper: 110 deg, velocity: 72 deg/s, effort: 370 Nm},
     inertial: {mass: 1.683 kg, com: [-175 mm, 0, 0]}}
  - {name: joint_3, theta_offset: -pi/2, d: 0.0,   a: 0.0,   alpha: -pi/2, limits: {lower: -155 deg, upper: 155 deg, velocity: 72 deg/s, effort: 176 Nm},
     inertial: {mass: 2.1 kg, com: [0, 0, 0]}}
  - {name: joint_4, theta_offset: 0,     d: 0.305, a: 0.0,   alpha: pi/2,  limits: {lower: -170 deg, upper: 170 deg, velocity: 72 deg/s, effort: 176 Nm},
     inertial: {mass: 1.683 kg, com: [0, -152.5 mm, 0]}}
  - {name: joint_5, theta_offset: 0,     d: 0.0,   a: 0.0,   alpha: -pi/2, limits: {lower: -140 deg, upper: 140 deg, velocity: 72 deg/s, effort: 41.6 Nm},
     inertial: {mass: 0.807 kg, com: [0, 0, 0]}}
  - {name: joint_6, theta_offset: 0,     d: 0.075, a: 0.0,   alpha: 0,     limits: {lower: -170 deg, upper: 170 deg, velocity: 72 deg/s, effort: 20.1 Nm},
     inertial: {mass: 0.819 kg, com: [0, 0, -37.5 mm]}}
