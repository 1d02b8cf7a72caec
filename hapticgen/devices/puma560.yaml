name: puma560
description: |
  Unimation PUMA 560 from published data (Corke's Robotics Toolbox), joint space only.
  Six revolute joints (standard DH), the classic stress test.  Source: Corke's Robotics Toolbox model
  of the arm (robotics-toolbox-python roboticstoolbox/models/DH/Puma560.py; robotics-toolbox-matlab
  mdl_puma560.m, "params of 8/95"; older copies of mdl_puma560.m swap the q2 and q3 limits), which
  tabulates per link the standard DH row, mass, centre of mass, principal moments, motor inertia Jm, gear
  ratio G, motor viscous friction B and motor Coulomb friction Tc = [Tc+, Tc-]; after Corke and
  Armstrong-Helouvry, "A search for consensus among model parameters reported for the PUMA 560 robot",
  ICRA 1994, pp. 1608-1613 (kinematics and dynamics; link inertias of Armstrong, Khatib and Burdick,
  ICRA 1986), and Wang and Chen, IEEE Trans. RA 7(4), 1991 (joint limits).  The DH rows are the
  toolbox's with no joint offsets (q here is the toolbox's q), gravity along -z of the base as there;
  the 0.672 m pedestal of the Python model is left out (a constant base offset along z changes no
  joint-space dynamics).
  Joint limits (deg): q1 [-160, 160], q2 [-45, 225], q3 [-225, 45], q4 [-110, 170], q5 [-100, 100],
  q6 [-266, 266]; the workspace is their box.  It holds the toolbox's poses ready qr = [0, 90, -90, 0, 0,
  0] deg and stretched qs = [0, 0, -90, 0, 0, 0] deg, and nominal qn = [0, 45, 180, 0, 45, 0] deg with
  q3 = 180 read as -180 (the same configuration; the toolbox's own tests use q3 = -pi).
  Friction at the joint, from the motor-side table: viscous B G^2 (5.80, 9.50, 3.98, 0.412, 0.427,
  0.216 N m s); Coulomb |Tc| |G| is 24.7/27.2, 13.6/7.65, 7.09/5.64, 0.852/1.29, 0.666/1.04 and
  0.304/0.805 N m for positive/negative joint velocity, declared as the mean of the two (hapticgen's
  Coulomb friction is symmetric; the half-difference, a direction-dependent offset, is not modelled).
  Edits to the table: link 1 given a mass and a physically consistent inertia (the table has m = 0 and
  diag(0, 0.35, 0)); with its centre of mass on both the q1 and the q2 axis this changes neither M, C
  nor G.  Link 3 izz raised from 0.0125 to 0.0225 kg m^2: the tabulated moments violate the triangle
  inequality (0.0125 + 0.066 < 0.086), which hapticgen rejects.  Drive trains: the table's motor
  inertia Jm and gear ratio G per joint (drive: rotor_inertia, ratio), reflected to the joints as
  Jm G^2 = 0.784, 2.33, 0.577, 0.191, 0.171, 0.194 kg m^2 (each its own adapted parameter Ia_q*); the
  motor friction is already in the joints' damping and friction above, so the drives declare none.
gravity: [0, 0, -9.81]
# damping = B G^2 and friction = (Tc+ - Tc-)/2 |G| of the table, exact decimals;
# limits and workspace: the published degrees in radians (q1 +-160, q2 -45..225, q3 -225..45, q4 -110..170,
# q5 +-100, q6 +-266)
dh:
  - {joint: q1, a: 0, alpha: pi/2, d: 0, link: link1, mass: 5.0, com: [0, 0, 0],
     inertia: [0.2, 0, 0, 0.35, 0, 0.2],
     damping: 5.8018217679508, friction: 25.9836065, limits: [-2.792526803190927, 2.792526803190927],
     drive: {rotor_inertia: 200e-6, ratio: -62.6111}}
  - {joint: q2, a: 0.4318, alpha: 0, d: 0, link: link2, mass: 17.4, com: [-0.3638, 0.006, 0.2275],
     inertia: [0.13, 0, 0, 0.524, 0, 0.539],
     damping: 9.496868641825, friction: 10.6197775, limits: [-0.7853981633974483, 3.9269908169872414],
     drive: {rotor_inertia: 200e-6, ratio: 107.815}}
  - {joint: q3, a: 0.0203, alpha: -pi/2, d: 0.15005, link: link3, mass: 4.8, com: [-0.0203, -0.0141, 0.070],
     inertia: [0.066, 0, 0, 0.086, 0, 0.0225],
     damping: 3.9804259903722, friction: 6.36419655, limits: [-3.9269908169872414, 0.7853981633974483],
     drive: {rotor_inertia: 200e-6, ratio: -53.7063}}
  - {joint: q4, a: 0, alpha: pi/2, d: 0.4318, link: link4, mass: 0.82, com: [0, 0.019, 0],
     inertia: [0.0018, 0, 0, 0.0013, 0, 0.0018],
     damping: 0.411645229697152, friction: 1.06831142, limits: [-1.9198621771937625, 2.9670597283903604],
     drive: {rotor_inertia: 33e-6, ratio: 76.0364}}
  - {joint: q5, a: 0, alpha: -pi/2, d: 0, link: link5, mass: 0.34, com: [0, 0, 0],
     inertia: [0.0003, 0, 0, 0.0004, 0, 0.0003],
     damping: 0.4272830209354, friction: 0.85444524, limits: [-1.7453292519943295, 1.7453292519943295],
     drive: {rotor_inertia: 33e-6, ratio: 71.923}}
  - {joint: q6, a: 0, alpha: 0, d: 0, link: link6, mass: 0.09, com: [0, 0, 0.032],
     inertia: [0.00015, 0, 0, 0.00015, 0, 0.00004],
     damping: 0.2158232532732, friction: 0.55443978, limits: [-4.642575810304916, 4.642575810304916],
     drive: {rotor_inertia: 33e-6, ratio: 76.686}}
workspace:   # the joint limits
  q1: [-2.792526803190927, 2.792526803190927]
  q2: [-0.7853981633974483, 3.9269908169872414]
  q3: [-3.9269908169872414, 0.7853981633974483]
  q4: [-1.9198621771937625, 2.9670597283903604]
  q5: [-1.7453292519943295, 1.7453292519943295]
  q6: [-4.642575810304916, 4.642575810304916]
