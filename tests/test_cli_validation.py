"""The command line checks every value when it parses it (issue 16, point 9): a message, exit 2, no traceback;
an unexpected error gets a message and a hint (exit 1), its traceback only with ``--debug``.

Every bad value here is refused before any derivation, compilation or simulation, so these tests are fast.
"""

import os
import subprocess
import sys

import pytest

import hapticgen.cli_args as ca
from hapticgen.cli import main


@pytest.fixture
def no_work(monkeypatch):
    """Fail loudly if a command gets as far as deriving or building a simulator."""
    import hapticgen.pipeline
    import hapticgen.sim.experiments

    def refuse(*args, **kwargs):
        raise AssertionError("WORK STARTED")

    monkeypatch.setattr(hapticgen.pipeline, "derive", refuse)
    monkeypatch.setattr(hapticgen.sim.experiments, "simulator", refuse)


def run(argv, capsys):
    rc = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err and "WORK STARTED" not in err
    return rc, err


@pytest.mark.parametrize("value, found", [("-1", "found -1"), ("0.5", "found 0.5"), ("1e7", "found 1e7"),
                                          ("0", "found 0"), ("nan", "expected a finite number, found 'nan'"),
                                          ("soon", "expected a number, found 'soon'")])
def test_simulate_duration_out_of_range(capsys, no_work, tmp_path, value, found):
    rc, err = run(["simulate", "free", "--duration", value, "-o", str(tmp_path / "o")], capsys)
    assert rc == 2 and "argument --duration" in err and found in err
    if value in ("-1", "0.5", "1e7", "0"):
        assert "must be in [1, 600] s" in err and "run-up" in err and "documented limit" in err


@pytest.mark.parametrize("value, found", [("-0.1", "must be >= 0 kg per axis"), ("inf", "expected a finite number")])
def test_simulate_hand_mass_negative_or_infinite(capsys, no_work, tmp_path, value, found):
    rc, err = run(["simulate", "free", "--hand-mass", value, "-o", str(tmp_path / "o")], capsys)
    assert rc == 2 and "argument --hand-mass" in err and found in err


@pytest.mark.parametrize("n", ["0", "1", "100000"])
def test_zwidth_grid_size(capsys, no_work, tmp_path, n):
    rc, err = run(["zwidth", "pantograph", "--n", n, "-o", str(tmp_path / "z")], capsys)
    assert rc == 2 and "argument --n" in err and f"must be in [2, {ca.ZWIDTH_N_MAX}]" in err and f"found {n}" in err
    assert not (tmp_path / "z").exists()


def test_zwidth_stiffness_range(capsys, no_work, tmp_path):
    rc, err = run(["zwidth", "pantograph", "--k-min", "5000", "--k-max", "100", "-o", str(tmp_path / "z")], capsys)
    assert rc == 2 and "--k-min (5000 N/m) must be <= --k-max (100 N/m)" in err
    rc, err = run(["zwidth", "pantograph", "--k-min", "-1", "-o", str(tmp_path / "z")], capsys)
    assert rc == 2 and "argument --k-min: must be > 0, found -1" in err


def test_verify_samples(capsys, no_work):
    rc, err = run(["verify", "pantograph", "--samples", "-5"], capsys)
    assert rc == 2 and "argument --samples: must be >= 1 (workspace configurations), found -5" in err
    rc, err = run(["verify", "pantograph", "--samples", "1.5"], capsys)
    assert rc == 2 and "expected an integer, found '1.5'" in err


def test_prefix_is_checked_before_the_derivation(capsys, no_work, tmp_path):
    out = tmp_path / "g"
    rc, err = run(["generate", "pantograph", "--no-certify", "-o", str(out), "--prefix", "dev"], capsys)
    assert rc == 2 and "argument --prefix" in err and "'dev' collides" in err and "dev_" in err
    rc, err = run(["generate", "pantograph", "--no-certify", "-o", str(out), "--prefix", "static"], capsys)
    assert rc == 2 and "is a C keyword" in err
    assert not out.exists()


@pytest.mark.parametrize("argv", [["generate", "pantograph", "--no-certify"], ["simulate", "free"], ["regenerate"],
                                  ["zwidth", "pantograph"], ["certify", "pantograph"]])
def test_output_that_is_a_file(capsys, no_work, tmp_path, argv):
    f = tmp_path / "afile"
    f.write_text("keep me")
    rc, err = run([*argv, "-o", str(f)], capsys)
    assert rc == 2 and "argument -o/--output" in err and f"{str(f)!r} exists and is not a directory" in err
    rc, err = run([*argv, "-o", str(f / "sub")], capsys)
    assert rc == 2 and f"{str(f)!r} is a file" in err
    assert f.read_text() == "keep me"


@pytest.mark.parametrize("argv", [["generate", "pantograph", "--no-certify"], ["simulate", "free"], ["regenerate"]])
def test_output_in_a_read_only_directory(capsys, no_work, tmp_path, monkeypatch, argv):
    ro = tmp_path / "ro"
    ro.mkdir()
    monkeypatch.setattr(ca, "_writable", lambda d: os.path.abspath(d) != str(ro))   # root may write anywhere
    rc, err = run([*argv, "-o", str(ro / "new" / "out")], capsys)
    assert rc == 2 and f"cannot write to the directory {str(ro)!r}" in err and "read-only" in err
    rc, err = run([*argv, "-o", str(ro)], capsys)
    assert rc == 2 and f"cannot write to the directory {str(ro)!r}" in err
    assert list(ro.iterdir()) == []


def test_generate_needs_the_parent_of_an_existing_output_writable(capsys, no_work, tmp_path, monkeypatch):
    """``generate`` writes through a temporary sibling directory: the parent must be writable too."""
    out = tmp_path / "out"
    out.mkdir()
    monkeypatch.setattr(ca, "_writable", lambda d: os.path.abspath(d) != str(tmp_path))
    rc, err = run(["generate", "pantograph", "--no-certify", "-o", str(out)], capsys)
    assert rc == 2 and f"cannot write to the directory {str(tmp_path)!r} (needed for {str(out)!r})" in err


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="needs a user that permissions apply to")
def test_output_in_a_really_read_only_directory(capsys, no_work, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        rc, err = run(["simulate", "free", "-o", str(ro / "out")], capsys)
    finally:
        ro.chmod(0o755)
    assert rc == 2 and "cannot write to the directory" in err


def test_certify_ranges(capsys, no_work, tmp_path):
    rc, err = run(["certify", "pantograph", "--hand-mass", "0.5:0.1", "-o", str(tmp_path)], capsys)
    assert rc == 2 and "expected LO <= HI, found '0.5:0.1'" in err
    rc, err = run(["certify", "pantograph", "--delay=-1:2", "-o", str(tmp_path)], capsys)
    assert rc == 2 and "argument --delay: must be >= 0 samples, found -1" in err


def test_the_types_accept_the_valid_values(tmp_path):
    assert ca.duration("1") == 1.0 and ca.duration("600") == 600.0
    assert ca.hand_mass("0") == 0.0 and ca.grid_points("2") == 2 and ca.grid_points(str(ca.ZWIDTH_N_MAX)) == 200
    assert ca.samples("1") == 1 and ca.prefix("my_arm") == "my_arm"
    assert ca.value_range(float)("0.05:0.5") == (0.05, 0.5) and ca.value_range(int)("3") == (3, 3)
    assert ca.output_dir(str(tmp_path / "a" / "b")) == str(tmp_path / "a" / "b")
    assert ca.atomic_output_dir(str(tmp_path)) == str(tmp_path)


def test_help_returns_zero(capsys):
    assert main(["--help"]) == 0
    assert "--debug" in capsys.readouterr().out


def _boom(*args, **kwargs):
    raise RuntimeError("boom: an internal error")


def test_an_unexpected_error_is_a_message_and_a_hint(capsys, monkeypatch):
    import hapticgen.device

    monkeypatch.setattr(hapticgen.device, "builtin_devices", _boom)
    rc, err = run(["devices"], capsys)
    assert rc == 1
    assert "hapticgen: error: RuntimeError: boom: an internal error" in err
    assert "run the command again with --debug for the traceback" in err and "report" in err


@pytest.mark.parametrize("argv", [["--debug", "devices"], ["devices", "--debug"]])
def test_debug_shows_the_traceback(monkeypatch, argv):
    import hapticgen.device

    monkeypatch.setattr(hapticgen.device, "builtin_devices", _boom)
    with pytest.raises(RuntimeError, match="boom"):
        main(argv)


def test_debug_traceback_from_the_command_line():
    code = ("import hapticgen.device as d, sys\n"
            "def boom(): raise RuntimeError('boom')\n"
            "d.builtin_devices = boom\n"
            "from hapticgen.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")
    plain = subprocess.run([sys.executable, "-c", code, "devices"], capture_output=True, text=True)
    assert plain.returncode == 1 and "Traceback" not in plain.stderr and "--debug" in plain.stderr
    debug = subprocess.run([sys.executable, "-c", code, "--debug", "devices"], capture_output=True, text=True)
    assert debug.returncode == 1 and "Traceback" in debug.stderr and "RuntimeError: boom" in debug.stderr
