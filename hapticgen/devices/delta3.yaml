name: delta3
description: |
  Three-DOF delta of the Novint Falcon type (published geometry), derived in its platform position, driven at its hips.
  Geometry: the published Falcon constants of libnifalcon's FalconGeometry.h (after R. E. Stamper,
  "A three degree of freedom parallel manipulator with only translational degrees of freedom", PhD
  thesis, University of Maryland, 1997), also used by S. Martin and N. Hillier, "Characterisation of
  the Novint Falcon haptic device for application as a robot manipulator", ACRA 2009:
  a = 0.060 m (thigh, hip to knee), b = 0.1025 m (parallelogram side), c = 0.014 m and f = -0.025 m
  (u and v offsets from the parallelogram's effector joint to the effector centre), d = e = 0.01125 m
  (the parallelogram's knee-side and effector-side joint offsets), r = 0.037233758 m and
  s = -0.027330909 m (u and v offsets of the hip from the base origin), legs at
  phi = pi/2 + pi/12, -pi/6 + pi/12, -5pi/6 + pi/12 about the base z axis.
  Frames as in libnifalcon: leg i's (u, v, w) frame is the base frame turned by phi_i about z; the
  hip axis is along v, and the hip angle here is Stamper's theta1 (knee at a (cos theta1, 0,
  sin theta1) in (u, w)); z points from the device towards the user, y up (gravity along -y).
  Modelling choices: each parallelogram is one rod on a two-revolute knee (kb about the
  hip-parallel axis, the shin's in-plane angle relative to the thigh, libnifalcon's theta2 - theta1;
  kc about the axis normal to the parallelogram plane, pi/2 - theta3' below), its end held on the
  effector by a point loop.  In Stamper's
  model the offsets d and e lie along the knee's in-plane direction, so that the knee-to-effector
  reach in the leg plane is L = d + e + b sin(theta3); modelled exactly (kc at d + e from the knee
  axis, rod b) the derivation's dM/dq ran over 10 CPU minutes without finishing (issue 18 report),
  so the rod here has the length b + d + e = 0.125 m and starts at the knee axis: L = (b + d + e)
  sin(theta3') with (b + d + e) cos(theta3') = b cos(theta3).  This is exact at theta3 = pi/2 and
  differs from Stamper's kinematics by at most 0.03 rad in the hip angle (1.4 mm in L) over the
  workspace box; tests/test_delta.py checks both.  The effector attachment of leg i is the point
  Rz(phi_i) (c, f, 0) of the platform.  The platform hangs on three virtual massless prismatic
  joints px, py, pz, the derivation's coordinates (`coordinates:`), which keeps it small; the motors
  are the hips (`actuated:`): the generated step reads the hip angles and velocities and outputs
  the hip torques (tau_a = J_a^-T tau, docs/device-format.md, motors other than the coordinates).
  Masses, centres of mass, inertias and damping are
  illustrative estimates (plastic/aluminium parts of the sizes above), NOT published values; the
  motors' rotors and capstan drives are not modelled.
gravity: [0, -9.81, 0]   # libnifalcon's y axis points up
links:
  - {name: base}
  - {name: sx}
  - {name: sy}
  # effector (grip mount); illustrative
  - {name: platform, mass: 0.05, com: [0, 0, 0], inertia: [0.00001, 0, 0, 0.00001, 0, 0.00001]}
  # thigh: 0.03 kg bar of length a (illustrative)
  - {name: thigh0, mass: 0.03, com: [0.03, 0, 0], inertia: [0.000001, 0, 0, 0.000012, 0, 0.000012]}
  - {name: knee0}
  # parallelogram as one rod: two 10 g rods 0.02 m apart (illustrative), centre of mass at mid-rod
  - {name: shin0, mass: 0.02, com: [0.0625, 0, 0], inertia: [0.000002, 0, 0, 0.000026, 0, 0.000028]}
  - {name: thigh1, mass: 0.03, com: [0.03, 0, 0], inertia: [0.000001, 0, 0, 0.000012, 0, 0.000012]}
  - {name: knee1}
  - {name: shin1, mass: 0.02, com: [0.0625, 0, 0], inertia: [0.000002, 0, 0, 0.000026, 0, 0.000028]}
  - {name: thigh2, mass: 0.03, com: [0.03, 0, 0], inertia: [0.000001, 0, 0, 0.000012, 0, 0.000012]}
  - {name: knee2}
  - {name: shin2, mass: 0.02, com: [0.0625, 0, 0], inertia: [0.000002, 0, 0, 0.000026, 0, 0.000028]}
joints:
  # the platform position (x, y, z) in the base frame: three virtual, massless prismatic joints
  - {name: px, type: prismatic, parent: base, child: sx, xyz: [0, 0, 0], axis: [1, 0, 0]}
  - {name: py, type: prismatic, parent: sx, child: sy, xyz: [0, 0, 0], axis: [0, 1, 0]}
  - {name: pz, type: prismatic, parent: sy, child: platform, xyz: [0, 0, 0], axis: [0, 0, 1]}
  # leg i: hip at Rz(phi_i) (r, s, 0), frame turned by phi_i; axis -v so that the angle is Stamper's theta1
  - {name: hip0, type: revolute, parent: base, child: thigh0, rpy: [0, 0, "7*pi/12"], axis: [0, -1, 0], damping: 0.001,
     xyz: ["0.037233758*cos(7*pi/12) + 0.027330909*sin(7*pi/12)", "0.037233758*sin(7*pi/12) - 0.027330909*cos(7*pi/12)", 0]}
  - {name: kb0, type: revolute, parent: thigh0, child: knee0, xyz: [0.06, 0, 0], axis: [0, -1, 0]}
  - {name: kc0, type: revolute, parent: knee0, child: shin0, xyz: [0, 0, 0], axis: [0, 0, 1]}
  - {name: hip1, type: revolute, parent: base, child: thigh1, rpy: [0, 0, "-pi/12"], axis: [0, -1, 0], damping: 0.001,
     xyz: ["0.037233758*cos(-pi/12) + 0.027330909*sin(-pi/12)", "0.037233758*sin(-pi/12) - 0.027330909*cos(-pi/12)", 0]}
  - {name: kb1, type: revolute, parent: thigh1, child: knee1, xyz: [0.06, 0, 0], axis: [0, -1, 0]}
  - {name: kc1, type: revolute, parent: knee1, child: shin1, xyz: [0, 0, 0], axis: [0, 0, 1]}
  - {name: hip2, type: revolute, parent: base, child: thigh2, rpy: [0, 0, "-3*pi/4"], axis: [0, -1, 0], damping: 0.001,
     xyz: ["0.037233758*cos(-3*pi/4) + 0.027330909*sin(-3*pi/4)", "0.037233758*sin(-3*pi/4) - 0.027330909*cos(-3*pi/4)", 0]}
  - {name: kb2, type: revolute, parent: thigh2, child: knee2, xyz: [0.06, 0, 0], axis: [0, -1, 0]}
  - {name: kc2, type: revolute, parent: knee2, child: shin2, xyz: [0, 0, 0], axis: [0, 0, 1]}
loops:
  # the rod's end (b + d + e along the rod) on the platform point Rz(phi_i) (c, f, 0)
  - {name: leg0, a: {link: shin0, point: [0.125, 0, 0]}, axes: [x, y, z],
     b: {link: platform, point: ["0.014*cos(7*pi/12) + 0.025*sin(7*pi/12)", "0.014*sin(7*pi/12) - 0.025*cos(7*pi/12)", 0]}}
  - {name: leg1, a: {link: shin1, point: [0.125, 0, 0]}, axes: [x, y, z],
     b: {link: platform, point: ["0.014*cos(-pi/12) + 0.025*sin(-pi/12)", "0.014*sin(-pi/12) - 0.025*cos(-pi/12)", 0]}}
  - {name: leg2, a: {link: shin2, point: [0.125, 0, 0]}, axes: [x, y, z],
     b: {link: platform, point: ["0.014*cos(-3*pi/4) + 0.025*sin(-3*pi/4)", "0.014*sin(-3*pi/4) - 0.025*cos(-3*pi/4)", 0]}}
coordinates: [px, py, pz]   # the platform position: the derivation's coordinates
actuated: [hip0, hip1, hip2]   # the motors: the step's inputs and outputs
# home pose: platform at (0, 0, 0.11) m, knees outward (libnifalcon's branch)
assembly: {px: 0.0, py: 0.0, pz: 0.11, hip0: 0.254146, kb0: 2.024978, kc0: 0.018648, hip1: 0.254146, kb1: 2.024978,
           kc1: 0.018648, hip2: 0.254146, kb2: 2.024978, kc2: 0.018648}
task: {link: platform, point: [0, 0, 0], axes: [x, y, z]}
workspace: {x: [-0.025, 0.025], y: [-0.025, 0.025], z: [0.09, 0.13]}
hand: {mass: [0.1, 0.1, 0.1], damping: [2.0, 2.0, 2.0], stiffness: [0.0, 0.0, 0.0]}
