name: pantograph
description: |
  Two-DOF planar five-bar pantograph of the Quanser type used in the paper
  (direct-drive proximal joints q1, q3; passive elbows q2, q4).  Dimensions
  and masses are plausible illustrative values, not Quanser's data sheet.
gravity: [0, 0, -9.81]   # horizontal plane: gravity does no work
parameters:
  a: {nominal: 0.15, min: 0.149, max: 0.151}   # proximal link length, m
  b: {nominal: 0.20, min: 0.199, max: 0.201}   # distal link length, m
links:
  - {name: base}
  # proximal links: aluminium bar 0.15 kg plus motor rotor and hub (izz about the joint)
  - {name: prox_left,  mass: 0.20, com: [0.06, 0, 0], inertia: [0.00002, 0, 0, 0.0006, 0, 0.0006]}
  - {name: dist_left,  mass: 0.12, com: [0.10, 0, 0], inertia: [0.00001, 0, 0, 0.0004, 0, 0.0004]}
  - {name: prox_right, mass: 0.20, com: [0.06, 0, 0], inertia: [0.00002, 0, 0, 0.0006, 0, 0.0006]}
  - {name: dist_right, mass: 0.12, com: [0.10, 0, 0], inertia: [0.00001, 0, 0, 0.0004, 0, 0.0004]}
joints:
  - {name: q1, type: revolute, parent: base, child: prox_left, xyz: [-0.025, 0, 0], axis: [0, 0, 1], damping: 0.002}
  - {name: q2, type: revolute, parent: prox_left, child: dist_left, xyz: [a, 0, 0], axis: [0, 0, 1], damping: 0.0005}
  - {name: q3, type: revolute, parent: base, child: prox_right, xyz: [0.025, 0, 0], axis: [0, 0, 1], damping: 0.002}
  - {name: q4, type: revolute, parent: prox_right, child: dist_right, xyz: [a, 0, 0], axis: [0, 0, 1], damping: 0.0005}
loops:
  - {name: end_effector, a: {link: dist_left, point: [b, 0, 0]}, b: {link: dist_right, point: [b, 0, 0]}, axes: [x, y]}
actuated: [q1, q3]
assembly: {q1: 2.39, q2: -1.56, q3: 0.75, q4: 1.56}
task: {link: dist_left, point: [b, 0, 0], axes: [x, y]}
workspace: {x: [-0.08, 0.08], y: [0.18, 0.30]}
hand: {mass: [0.1, 0.1], damping: [2.0, 2.0], stiffness: [0.0, 0.0]}
