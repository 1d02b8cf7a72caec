name: phantom3
description: |
  Three-DOF spatial arm of PHANToM type (base yaw q1, shoulder q2, elbow q3,
  tip force in x-y-z), modelled as a serial chain.  Illustrative values.
gravity: [0, 0, -9.81]
links:
  - {name: base}
  - {name: turret, mass: 0.30, com: [0, 0, 0.01], inertia: [0.0004, 0, 0, 0.0004, 0, 0.0006]}
  - {name: upper_arm, mass: 0.08, com: [0, 0.07, 0], inertia: [0.00013, 0, 0, 0.000002, 0, 0.00013]}
  - {name: forearm, mass: 0.05, com: [0, 0, -0.07], inertia: [0.00008, 0, 0, 0.00008, 0, 0.000001]}
joints:
  - {name: q1, type: revolute, parent: base, child: turret, axis: [0, 0, 1], damping: 0.001}
  - {name: q2, type: revolute, parent: turret, child: upper_arm, xyz: [0, 0, 0.03], axis: [1, 0, 0], damping: 0.001}
  - {name: q3, type: revolute, parent: upper_arm, child: forearm, xyz: [0, 0.14, 0], axis: [1, 0, 0], damping: 0.001}
task: {link: forearm, point: [0, 0, -0.14], axes: [x, y, z]}
workspace: {q1: [-0.8, 0.8], q2: [-0.4, 0.6], q3: [-0.2, 0.8]}   # the tip stays off the yaw axis
hand: {mass: [0.1, 0.1, 0.1], damping: [2.0, 2.0, 2.0], stiffness: [0.0, 0.0, 0.0]}
