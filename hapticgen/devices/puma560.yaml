name: puma560
description: |
  Unimation PUMA 560, six revolute joints (standard DH), joint space only: the
  classic stress test.  Kinematics and link inertias after Armstrong, Khatib
  and Burdick (1986) as tabulated by Corke; link 1 given a mass and a
  physically consistent inertia (the table's diag(0, 0.35, 0) has none), and
  link 3 izz raised from 0.0125 to 0.0225 kg m^2: the tabulated moments violate
  the triangle inequality (0.0125 + 0.066 < 0.086), which hapticgen rejects.
  Friction values are illustrative.
gravity: [0, 0, -9.81]
dh:
  - {joint: q1, a: 0, alpha: pi/2, d: 0, link: link1, mass: 5.0, com: [0, 0, 0],
     inertia: [0.2, 0, 0, 0.35, 0, 0.2], damping: 1.0}
  - {joint: q2, a: 0.4318, alpha: 0, d: 0, link: link2, mass: 17.4, com: [-0.3638, 0.006, 0.2275],
     inertia: [0.13, 0, 0, 0.524, 0, 0.539], damping: 1.0}
  - {joint: q3, a: 0.0203, alpha: -pi/2, d: 0.15005, link: link3, mass: 4.8, com: [-0.0203, -0.0141, 0.070],
     inertia: [0.066, 0, 0, 0.086, 0, 0.0225], damping: 0.5}
  - {joint: q4, a: 0, alpha: pi/2, d: 0.4318, link: link4, mass: 0.82, com: [0, 0.019, 0],
     inertia: [0.0018, 0, 0, 0.0013, 0, 0.0018], damping: 0.1}
  - {joint: q5, a: 0, alpha: -pi/2, d: 0, link: link5, mass: 0.34, com: [0, 0, 0],
     inertia: [0.0003, 0, 0, 0.0004, 0, 0.0003], damping: 0.1}
  - {joint: q6, a: 0, alpha: 0, d: 0, link: link6, mass: 0.09, com: [0, 0, 0.032],
     inertia: [0.00015, 0, 0, 0.00015, 0, 0.00004], damping: 0.05}
workspace: {q1: [-2.8, 2.8], q2: [-3.9, 0.7], q3: [-0.8, 3.9], q4: [-1.9, 2.9], q5: [-1.7, 1.7], q6: [-4.6, 4.6]}
