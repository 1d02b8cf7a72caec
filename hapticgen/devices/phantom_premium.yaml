name: phantom_premium
description: |
  PHANToM Premium 1.5-type 3-DOF arm: base yaw q1, upper arm q2 and the forearm's absolute angle q3, the
  forearm driven through its parallelogram (closed loop), capstan drives on q1, q2, q3; tip force in x-y-z.
  Kinematics and link dynamics: the model of Cavusoglu, Feygin and Tendick, "A critical study of the
  mechanical and electrical properties of the PHANToM haptic interface and improvements for high-performance
  control", Presence 11(6):555-568, 2002 (after Cavusoglu and Feygin, "Kinematics and dynamics of
  PHANToM(TM) model 1.5 haptic interface", UC Berkeley technical report, 2001), in the paper's frame
  (y up, z toward the user, the origin at the tip at q = 0):
    x = sin q1 (l1 cos q2 + l2 sin q3),  y = l2 - l2 cos q3 + l1 sin q2,  z = -l1 + cos q1 (l1 cos q2 + l2 sin q3),
  l1 = 0.215, l2 = 0.170, l3 = 0.0325, l5 = -0.0368, l6 = 0.0527 m; segments a (forearm, l2), c (the
  parallelogram's link parallel to the upper arm, l1, on the crank's end at l3), be (upper arm and its
  capstan drum, q2), df (crank and its drum, q3) with m_a = 0.0202, m_c = 0.0249, m_be = 0.2359,
  m_df = 0.1906 kg, the inertias below (1e-4 kg m^2) and the base's Iyy = 11.87e-4 kg m^2.  Numbers as
  transcribed from the paper in public code (not checked against the printed paper here).
  Three departures, all exact in M, C, G:
  (1) the published M has no m_be l5^2 nor m_df l6^2 term: the be and df inertias are about the shoulder
  axis, converted here to the COM;  (2) Ibe_xx = 11.09 exceeds Ibe_yy + Ibe_zz = 10.651 and Idf_xx = 7.11
  exceeds Idf_yy + Idf_zz = 6.875 (no rigid body has these): the rigid tensors take the largest moment about
  the joint axis a rigid body can have (a flat body in the arm plane) and the rest, 0.439e-4 and 0.235e-4
  kg m^2, which enters only M22 and M33 as a constant, is carried as joint-axis inertia by the q2 and q3
  drives;  (3) the base carries a placeholder mass on the yaw axis (0.05 kg, no effect on M, C, G).
  Drives (not in the paper): capstan ratios 13.3, 11.2, 11.2, motor rotor 1.08e-6 kg m^2, torque constant
  0.0234 N m/A, peak torque 0.129 N m (Maxon RE25-type), joint damping 5e-4 N m s/rad, from a public
  C++ model of a PHANToM Premium (same source as the transcription); illustrative for a given device.
  The loop closes along base y and z: exact for |q1| < pi/2 (the arm's plane is never the base x-y plane).
  The workspace (q2 in [-0.1, 0.35], q3 in [0.05, 0.5]) keeps q3 - q2 within 0.45 rad of the assembly's
  0.15: the loop's (undamped) Newton solve falls onto the crossed branch of the four-bar from 0.5 rad away.
gravity: [0, -9.81, 0]
links:
  - {name: base}
  # the base's published inertia about the yaw axis; a flat disc (Ixx = Izz = Iyy/2); placeholder mass on the axis
  - {name: turret, mass: 0.05, com: [0, 0, 0], inertia: [5.935e-4, 0, 0, 11.87e-4, 0, 5.935e-4]}
  # be: COM at l5 along the arm (body z); about the COM: xx = Ibe_yy + Ibe_zz - m l5^2 (10.651e-4 - 0.2359*0.0368^2),
  # yy = Ibe_yy - m l5^2 (10.06e-4 - 0.2359*0.0368^2), zz = Ibe_zz (exact decimals)
  - {name: upper_arm, mass: 0.2359, com: [0, 0, -0.0368],
     inertia: [0.000745634784, 0, 0, 0.000686534784, 0, 0.0000591]}
  # df: COM at -l6 along the crank (the crank points along body -y at q3 = 0, its COM 5.27 cm the other way);
  # about the COM: xx = Idf_yy + Idf_zz - m l6^2 (6.875e-4 - 0.1906*0.0527^2), yy = Idf_yy, zz = Idf_zz - m l6^2
  - {name: crank, mass: 0.1906, com: [0, 0.0527, 0],
     inertia: [0.000158148526, 0, 0, 0.0000629, 0, 0.000095248526]}
  # a: the forearm along body -y, COM at l2/2, inertia about its COM
  - {name: forearm, mass: 0.0202, com: [0, -0.085, 0], inertia: [0.4864e-4, 0, 0, 0.001843e-4, 0, 0.4864e-4]}
  # c: the parallelogram link along body z from the crank's end, COM at l1/2, inertia about its COM
  - {name: link_c, mass: 0.0249, com: [0, 0, 0.1075], inertia: [0.959e-4, 0, 0, 0.959e-4, 0, 0.0051e-4]}
joints:
  - {name: q1, type: revolute, parent: base, child: turret, xyz: [0, 0.170, -0.215], axis: [0, 1, 0],
     damping: 0.0005, drive: {rotor_inertia: 1.08e-6, ratio: 13.3, torque_constant: 0.0234,
                              current_max: "0.129/0.0234"}}
  # q2: the upper arm's angle above the horizontal; q3: the forearm's angle from the vertical (absolute)
  - {name: q2, type: revolute, parent: turret, child: upper_arm, axis: [-1, 0, 0], damping: 0.0005,
     drive: {reflected_inertia: "11.2**2*1.08e-6 + 0.439e-4", ratio: 11.2, torque_constant: 0.0234,
             current_max: "0.129/0.0234"}}
  - {name: q3, type: revolute, parent: turret, child: crank, axis: [-1, 0, 0], damping: 0.0005,
     drive: {reflected_inertia: "11.2**2*1.08e-6 + 0.235e-4", ratio: 11.2, torque_constant: 0.0234,
             current_max: "0.129/0.0234"}}
  # passive: the elbow (forearm relative to the upper arm, q4 = q3 - q2) and link c on the crank (q5 = q2 - q3)
  - {name: q4, type: revolute, parent: upper_arm, child: forearm, xyz: [0, 0, 0.215], axis: [-1, 0, 0]}
  - {name: q5, type: revolute, parent: crank, child: link_c, xyz: [0, -0.0325, 0], axis: [-1, 0, 0]}
loops:
  # link c's far end meets the forearm l3 from the elbow (the parallelogram shoulder-elbow-(elbow + l3)-crank end)
  - {name: parallelogram, a: {link: link_c, point: [0, 0, 0.215]}, b: {link: forearm, point: [0, -0.0325, 0]},
     axes: [y, z]}
actuated: [q1, q2, q3]
assembly: {q1: 0, q2: 0.125, q3: 0.275, q4: 0.15, q5: -0.15}   # the workspace centre (the loop's Newton start)
task: {link: forearm, point: [0, -0.170, 0], axes: [x, y, z]}
workspace: {q1: [-0.7, 0.7], q2: [-0.1, 0.35], q3: [0.05, 0.5]}   # |(q3 - q2) - 0.15| <= 0.45: see the description
hand: {mass: [0.1, 0.1, 0.1], damping: [2.0, 2.0, 2.0], stiffness: [0.0, 0.0, 0.0]}
