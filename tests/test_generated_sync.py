"""generated/ is what the generator produces today, byte for byte, whatever the hash seed."""

import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.join(os.path.dirname(__file__), "..")
GEN = os.path.join(ROOT, "generated")

SCRIPT = r"""
import json, sys
from hapticgen.builtins import render_all
files = render_all()
json.dump(files, sys.stdout)
"""


@pytest.mark.parametrize("seed", ["0", pytest.param("4242", marks=pytest.mark.slow)])   # the second hash seed: slow set
def test_generated_tree_is_in_sync_and_deterministic(seed, tmp_path):
    env = {**os.environ, "PYTHONHASHSEED": seed}
    res = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    files = json.loads(res.stdout)
    on_disk = {}
    for dirpath, _, names in os.walk(GEN):
        for nm in names:
            full = os.path.join(dirpath, nm)
            on_disk[os.path.relpath(full, GEN).replace(os.sep, "/")] = open(full, encoding="utf-8").read()
    missing = sorted(set(files) - set(on_disk))
    extra = sorted(set(on_disk) - set(files))
    stale = sorted(k for k in files if k in on_disk and files[k] != on_disk[k])
    assert not missing and not extra and not stale, (
        f"generated/ is out of date (run `hapticgen regenerate -o generated`): missing {missing}, "
        f"extra {extra}, different {stale}"
    )
    manifest = json.loads(files["MANIFEST.json"])
    dirs = {v["directory"] for v in manifest["variants"]}
    assert {"pantograph_admittance", "pantograph_impedance", "pantograph_coupler", "planar2r_admittance",
            "phantom3_admittance"} <= dirs
