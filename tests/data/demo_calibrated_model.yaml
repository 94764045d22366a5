# Calibrated by powerball calibrate from 7633 samples; held-out RMS 0.175 mm
# SI units: metres, radians, rad/s, kg, rad/Nm. Quaternions: quaternion_wxyz = w x y z.
name: schunk_powerball_lwa4p_calibrated
joints:
- name: joint_1
  theta_offset: 0.0
  d: 0.205
  a: -0.001828031959418985
  alpha: -1.575867105925984
  limits: {lower: -2.9670597283903604, upper: 2.9670597283903604, velocity: 1.2566370614359172}
  inertial:
    mass: 0.294
    com: [0.0, 0.0, 0.0]
- name: joint_2
  theta_offset: -1.5675029817742372
  d: -7.57418573901986e-05
  a: 0.35043466875133544
  alpha: 3.1440127967273446
  beta: 0.001773751383720394
  limits: {lower: -1.9198621771937625, upper: 1.9198621771937625, velocity: 1.2566370614359172}
  compliance: 8.503792808231339e-05
  inertial:
    mass: 1.683
    com: [-0.17500000000000002, 0.0, 0.0]
- name: joint_3
  theta_offset: -1.570260367514713
  d: 0.0
  a: 0.0012594198856523192
  alpha: -1.5759230435865235
  limits: {lower: -2.705260340591211, upper: 2.705260340591211, velocity: 1.2566370614359172}
  compliance: 0.00017155719997106192
  inertial:
    mass: 2.1
    com: [0.0, 0.0, 0.0]
- name: joint_4
  theta_offset: 0.003695408027272246
  d: 0.30310944871850776
  a: 0.00093594884725089
  alpha: 1.5672723537943882
  limits: {lower: -2.9670597283903604, upper: 2.9670597283903604, velocity: 1.2566370614359172}
  inertial:
    mass: 1.683
    com: [0.0, -0.1525, 0.0]
- name: joint_5
  theta_offset: 0.0037621383207771535
  d: 0.00016484468364813852
  a: -0.0008069869573504904
  alpha: -1.5714790552106792
  limits: {lower: -2.443460952792061, upper: 2.443460952792061, velocity: 1.2566370614359172}
  inertial:
    mass: 0.807
    com: [0.0, 0.0, 0.0]
- name: joint_6
  theta_offset: 0.0
  d: 0.075
  a: 0.0
  alpha: 0.0
  limits: {lower: -2.9670597283903604, upper: 2.9670597283903604, velocity: 1.2566370614359172}
  inertial:
    mass: 0.819
    com: [0.0, 0.0, -0.0375]
frames:
  marker_1:
    parent: flange
    xyz: [0.07248421329633456, 0.01942810148101611, 0.08626410284977747]
    quaternion_wxyz: [1.0, 0.0, 0.0, 0.0]
  marker_2:
    parent: flange
    xyz: [-0.033493637918239866, 0.04852657519961559, 0.0706191929574158]
    quaternion_wxyz: [1.0, 0.0, 0.0, 0.0]
  marker_3:
    parent: flange
    xyz: [-0.019901929125832916, -0.042068426763054036, 0.0532720968696078]
    quaternion_wxyz: [1.0, 0.0, 0.0, 0.0]
