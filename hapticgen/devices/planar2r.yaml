name: planar2r
description: |
  Planar two-link (2R) arm in a horizontal plane, tip force control in x-y.
  Illustrative dimensions and masses (slender aluminium links), not a product.
gravity: [0, 0, -9.81]
dh:
  # standard DH; link frames sit at the distal end of each link, so the
  # centres of mass are at -l/2 along the link frame's x axis.
  - {joint: q1, type: revolute, a: 0.3, alpha: 0, d: 0, theta: 0, link: link1,
     mass: 1.0, com: [-0.15, 0, 0], inertia: [0.0005, 0, 0, 0.0077, 0, 0.0077], damping: 0.02}
  - {joint: q2, type: revolute, a: 0.25, alpha: 0, d: 0, theta: 0, link: link2,
     mass: 0.8, com: [-0.125, 0, 0], inertia: [0.0004, 0, 0, 0.0044, 0, 0.0044], damping: 0.02}
task: {link: link2, point: [0, 0, 0], axes: [x, y]}
workspace: {q1: [-1.5, 1.5], q2: [0.4, 2.6]}
hand: {mass: [0.1, 0.1], damping: [2.0, 2.0], stiffness: [0.0, 0.0]}
