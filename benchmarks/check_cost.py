"""The step's parameter check (issue 16): the generated step against itself with the check taken out.

Usage: python benchmarks/check_cost.py [--rounds 21] [variants...]   (default: planar2r, hapkit, pantograph admittance)

Copies the variants of ``generated/`` into a temporary tree, removes from each copy the three pieces of the
per-step parameter check (the part check folded into ``finish_step``, the every-sample ``tau_max`` validity test
and the ``pcheck`` counter's update; ``PREFIX_check_params`` and ``init`` keep theirs), and runs
``bench_step.py --against`` that tree: the ratio is the shipped step over the step without the check.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
GENERATED = os.path.join(HERE, "..", "generated")
#: (text in finish_step, its replacement): the check's three pieces
EDITS = (
    ("        const int pok = params_part_ok(p, s->pcheck);", "        const int pok = 1; (void)params_part_ok;"),
    ("            bad |= !(tm > HG_R(0.0) && tm < HG_R(INFINITY));\n", ""),
    ("    s->pcheck = s->pcheck >= 0 && s->pcheck < PC_STRIDE * NPCHECK - 1 ? s->pcheck + 1 : 0;\n", ""),
)


def strip_check(source: str) -> str:
    """``source`` without the step's parameter check; ValueError if a piece is not found (the template changed)."""
    for old, new in EDITS:
        if source.count(old) != 1:
            raise ValueError(f"check_cost: expected one {old.strip()!r} in the generated source")
        source = source.replace(old, new)
    return source


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("variants", nargs="*", default=["planar2r_admittance", "hapkit_admittance",
                                                    "pantograph_admittance"])
    ap.add_argument("--rounds", type=int, default=21)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for v in args.variants:
            shutil.copytree(os.path.join(GENERATED, v), os.path.join(tmp, v))
            for name in os.listdir(os.path.join(tmp, v)):
                if name.endswith(".c") and name != "example_main.c":
                    path = os.path.join(tmp, v, name)
                    with open(path, encoding="utf-8") as fh:
                        text = strip_check(fh.read())
                    with open(path, "w", encoding="utf-8") as fh:
                        fh.write(text)
        subprocess.run([sys.executable, os.path.join(HERE, "bench_step.py"), "--against", tmp, "--rounds",
                        str(args.rounds), *args.variants], check=True)


if __name__ == "__main__":
    main()
