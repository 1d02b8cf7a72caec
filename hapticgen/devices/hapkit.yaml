name: hapkit
description: |
  One-DOF Hapkit-type paddle: a sector pulley with a handle, rotating about a
  horizontal axis (base z), gravity along -y.  Illustrative values.
gravity: [0, -9.81, 0]
links:
  - {name: base}
  - {name: paddle, mass: 0.08, com: [0, 0.03, 0], inertia: [0.00003, 0, 0, 0.00001, 0, 0.00004]}
joints:
  - {name: q1, type: revolute, parent: base, child: paddle, axis: [0, 0, 1], damping: 0.0003}
task: {link: paddle, point: [0, 0.09, 0], axes: [x]}
workspace: {x: [-0.04, 0.04]}
hand: {mass: [0.05], damping: [1.0], stiffness: [0.0]}
