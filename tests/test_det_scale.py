"""det_min is relative to the device's scale (issue 18, point 5): a correct device never faults at its nominal pose.

A 2R arm a thousand times smaller than the built-in planar2r has |det J| of about 5e-8 m^2, under the old
absolute threshold of 1e-6: every step faulted (3).  The generated source now compares |det J| with det_min
times the median |det J| over the declared workspace.
"""

from __future__ import annotations

import numpy as np

import hapticgen
from hapticgen.build import build
from hapticgen.pipeline import generate

MICRO_2R = """
name: micro2r
dh:
  - {joint: q1, type: revolute, a: 0.0003, alpha: 0, d: 0, theta: 0, link: link1,
     mass: 0.001, com: [-0.00015, 0, 0], inertia: [1e-12, 0, 0, 8e-12, 0, 8e-12], damping: 0.00002}
  - {joint: q2, type: revolute, a: 0.00025, alpha: 0, d: 0, theta: 0, link: link2,
     mass: 0.0008, com: [-0.000125, 0, 0], inertia: [1e-12, 0, 0, 5e-12, 0, 5e-12], damping: 0.00002}
task: {link: link2, point: [0, 0, 0], axes: [x, y]}
workspace: {q1: [-1.5, 1.5], q2: [0.4, 2.6]}
"""


def test_a_micro_arm_does_not_fault_at_its_nominal_pose(tmp_path):
    path = tmp_path / "micro2r.yaml"
    path.write_text(MICRO_2R)
    dyn = hapticgen.derive(path)
    files, ctx, par = generate(dyn)
    f = dyn.joint.numeric()
    q = np.array(ctx["start"])
    det = abs(np.linalg.det(f.J(q)))
    assert det < 1e-6                       # below the old absolute threshold
    ref = float(ctx["det_j_ref"])
    assert 1e-8 < ref < 1e-6 and abs(np.log10(det / ref)) < 1   # the median is of the pose's order
    c = build(files, ctx)
    rc, tau = c.step(q, np.zeros(2), np.zeros(2))
    assert rc == 0 and np.all(np.isfinite(tau))
    # the threshold still acts, relative to that scale: det_min = 2 |det J| / median puts it above this pose
    c.params.det_min = 2.0 * det / ref
    c.init()
    assert c.step(q, np.zeros(2), np.zeros(2))[0] == 3
