"""The step of a delta whose legs all differ (tests/deltas.py, seed 1) against the built-in delta3, same harness.

Usage: python benchmarks/delta_random_step.py [--rounds 11]

Issue 18 asks that the delta's speed not rest on the built-in's symmetry: the random delta is derived and
generated here (whether its loops were recognized as closed-form legs is printed), both steps are compiled with
bench_step.py's harness (hip angles in, hip torques out, a 0.1 rad sine about the start angles) and run
alternately ROUNDS times; the minimum of each is reported (load on the host can only raise them).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

import bench_step  # noqa: E402
from deltas import write_random_delta  # noqa: E402

import hapticgen  # noqa: E402
from hapticgen.build import write_files  # noqa: E402
from hapticgen.model.workspace import start_configuration  # noqa: E402
from hapticgen.pipeline import generate  # noqa: E402


def motors_start(dyn) -> list:
    """The motors' angles at the start configuration (the harness's sine is about them)."""
    f = dyn.joint.numeric()
    q0 = start_configuration(dyn, f)[0]
    tree, names = f.tree(q0), [q.name for q in dyn.kinematics.tree]
    return [tree[names.index(m)] for m in dyn.device.motors]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=11)
    args = ap.parse_args()
    work = tempfile.mkdtemp()
    dyn = hapticgen.derive(write_random_delta(work, 1), progress=False)
    files, ctx, _ = generate(dyn)
    out = os.path.join(work, "gen")
    os.makedirs(out)
    write_files(files, out)
    ref_dir, ref_info = bench_step.variant_info("delta3_admittance")
    with tempfile.TemporaryDirectory() as tmp:
        rand = bench_step._step_exe(tmp, out, "x", ctx["prefix"], motors_start(dyn), 3, 200000, "rand")
        ref = bench_step._step_exe(tmp, ref_dir, "delta3_admittance", "delta3", bench_step._start_q(ref_info), 3,
                                   200000, "ref")
        t_rand, t_ref = [], []
        for _ in range(args.rounds):
            t_ref.append(bench_step._run_step_exe(ref)[0])
            t_rand.append(bench_step._run_step_exe(rand)[0])
    print(f"random delta {min(t_rand):.1f} ns/step, delta3 {min(t_ref):.1f} ns/step, ratio "
          f"{min(t_rand) / min(t_ref):.3f}; step operations {ctx['ops_step']}; legs in closed form: {bool(ctx['legs'])}")


if __name__ == "__main__":
    main()
