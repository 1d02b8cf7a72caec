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
  inequality (0.0125 + 0.066 < 0.086), which hapticgen rejects.  Not included: the motors' inertia
  (Jm G^2 = 0.784, 2.33, 0.577, 0.191, 0.171, 0.194 kg m^2 reflected to the joints), which the device
  format cannot declare yet.
gravity: [0, 0, -9.81]
dh:
  - {joint: q1, a: 0, alpha: pi/2, d: 0, link: link1, mass: 5.0, com: [0, 0, 0],
     inertia: [0.2, 0, 0, 0.35, 0, 0.2],
     damping: 1.48e-3*62.6111^2, friction: (0.395 + 0.435)/2*62.6111, limits: [-160*pi/180, 160*pi/180]}
  - {joint: q2, a: 0.4318, alpha: 0, d: 0, link: link2, mass: 17.4, com: [-0.3638, 0.006, 0.2275],
     inertia: [0.13, 0, 0, 0.524, 0, 0.539],
     damping: 0.817e-3*107.815^2, friction: (0.126 + 0.071)/2*107.815, limits: [-45*pi/180, 225*pi/180]}
  - {joint: q3, a: 0.0203, alpha: -pi/2, d: 0.15005, link: link3, mass: 4.8, com: [-0.0203, -0.0141, 0.070],
     inertia: [0.066, 0, 0, 0.086, 0, 0.0225],
     damping: 1.38e-3*53.7063^2, friction: (0.132 + 0.105)/2*53.7063, limits: [-225*pi/180, 45*pi/180]}
  - {joint: q4, a: 0, alpha: pi/2, d: 0.4318, link: link4, mass: 0.82, com: [0, 0.019, 0],
     inertia: [0.0018, 0, 0, 0.0013, 0, 0.0018],
     damping: 71.2e-6*76.0364^2, friction: (11.2e-3 + 16.9e-3)/2*76.0364, limits: [-110*pi/180, 170*pi/180]}
  - {joint: q5, a: 0, alpha: -pi/2, d: 0, link: link5, mass: 0.34, com: [0, 0, 0],
     inertia: [0.0003, 0, 0, 0.0004, 0, 0.0003],
     damping: 82.6e-6*71.923^2, friction: (9.26e-3 + 14.5e-3)/2*71.923, limits: [-100*pi/180, 100*pi/180]}
  - {joint: q6, a: 0, alpha: 0, d: 0, link: link6, mass: 0.09, com: [0, 0, 0.032],
     inertia: [0.00015, 0, 0, 0.00015, 0, 0.00004],
     damping: 36.7e-6*76.686^2, friction: (3.96e-3 + 10.5e-3)/2*76.686, limits: [-266*pi/180, 266*pi/180]}
workspace: {q1: [-160*pi/180, 160*pi/180], q2: [-45*pi/180, 225*pi/180], q3: [-225*pi/180, 45*pi/180],
            q4: [-110*pi/180, 170*pi/180], q5: [-100*pi/180, 100*pi/180], q6: [-266*pi/180, 266*pi/180]}
