"""A non-editable install (wheel) carries the templates and the device library and can generate code."""

import glob
import os
import subprocess
import sys
import zipfile

import pytest

ROOT = os.path.join(os.path.dirname(__file__), "..")


@pytest.mark.slow
def test_wheel_contains_templates_and_generates(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", ROOT, "-w", str(tmp_path / "whl")],
                   check=True, capture_output=True)
    wheel = glob.glob(str(tmp_path / "whl" / "*.whl"))[0]
    names = zipfile.ZipFile(wheel).namelist()
    assert "hapticgen/templates/source.c.j2" in names and "hapticgen/devices/pantograph.yaml" in names
    assert "hapticgen/templates/_macros.j2" in names and "hapticgen/codegen/runtime/hg_linalg.h" in names
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), wheel],
                   check=True, capture_output=True)
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import hapticgen, hapticgen.codegen.render as cg; "
            "assert hapticgen.__file__.startswith(sys.argv[1]), hapticgen.__file__; "
            "print(cg.template_dir()); files, ctx, par = hapticgen.generate('hapkit'); print(sorted(files))")
    run = subprocess.run([sys.executable, "-c", code, str(site)], cwd=str(tmp_path), capture_output=True, text=True,
                         env={**os.environ, "HAPTICGEN_CACHE_DIR": str(tmp_path / "cache")})
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines()[0].startswith(str(site)) and "hapkit.c" in run.stdout
