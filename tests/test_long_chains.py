"""Long chains (issue 16, point 10): a documented size limit stops them at once with a clear message, an option
raises it, and long derivations print progress with an estimate while short ones stay quiet.

The chains here are tiny (2 and 3 joints, with a limit of 2) so that the tests stay fast; the 30-joint chain is
only loaded and refused.
"""

import json
import math
import os
import pathlib
import time

import numpy as np
import pytest

import hapticgen.pipeline
from hapticgen.cli import main
from hapticgen.errors import DerivationError, DerivationLimitError, HapticgenError
from hapticgen.pipeline import derive, generate
from hapticgen.progress import (
    DEFAULT_MAX_JOINTS,
    GENERATE,
    PROGRESS_AFTER,
    DerivationLimits,
    Progress,
    estimate,
    format_duration,
    reporter,
    stage_estimates,
)

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "benchmarks" / "results_derive_scaling.json"


def chain_urdf(directory: pathlib.Path, n: int, seed: int = 0) -> pathlib.Path:
    """A random spatial serial chain of ``n`` revolute joints (frames turned by multiples of pi/2), as URDF."""
    rng = np.random.default_rng(seed + 100 * n)
    links, joints = ['<link name="base"/>'], []
    for i in range(1, n + 1):
        m, cx = rng.uniform(0.2, 1.0), rng.uniform(0.02, 0.1)
        links.append(f'<link name="l{i}"><inertial><origin xyz="{cx:.3f} 0.01 0"/><mass value="{m:.3f}"/>'
                     f'<inertia ixx="0.002" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.004"/></inertial></link>')
        rpy = " ".join(f"{1.5707963267948966 * int(k)}" for k in rng.integers(-1, 2, 2)) + " 0"
        xyz = "0 0 0" if i == 1 else f"{rng.uniform(0.1, 0.3):.3f} 0 {rng.uniform(-0.05, 0.05):.3f}"
        joints.append(f'<joint name="q{i}" type="revolute"><parent link="{"base" if i == 1 else f"l{i - 1}"}"/>'
                      f'<child link="l{i}"/><origin xyz="{xyz}" rpy="{rpy if i > 1 else "0 0 0"}"/>'
                      f'<axis xyz="0 0 1"/><dynamics damping="0.05"/></joint>')
    path = directory / f"chain{n}.urdf"
    path.write_text(f'<robot name="chain{n}">' + "".join(links + joints) + "</robot>")
    return path


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    """A fresh, enabled derivation cache."""
    d = tmp_path / "cache"
    monkeypatch.setenv("HAPTICGEN_CACHE_DIR", str(d))
    monkeypatch.delenv("HAPTICGEN_NO_CACHE", raising=False)
    return d


def entries(d: pathlib.Path) -> list:
    return sorted(p.name for p in d.glob("*.entry")) if d.exists() else []


def test_a_30_joint_chain_is_refused_at_once_with_the_estimate(tmp_path, cache_dir, monkeypatch):
    path = chain_urdf(tmp_path, 30)

    def refuse(*args, **kwargs):
        raise AssertionError("the derivation started")

    monkeypatch.setattr(hapticgen.pipeline, "derive_dynamics", refuse)
    t0 = time.perf_counter()
    with pytest.raises(DerivationLimitError) as info:
        derive(path)
    assert time.perf_counter() - t0 < 10.0
    msg = str(info.value)
    for text in ("chain30", str(path), "30 movable joints", f"size limit of {DEFAULT_MAX_JOINTS}",
                 "DerivationLimits.max_joints", "--max-joints 30", "limits=DerivationLimits(max_joints=30)",
                 "estimated to take", "years", "GB", "Nothing was derived or cached", "docs/derivation.md#size-limits"):
        assert text in msg, (text, msg)
    assert isinstance(info.value, (DerivationError, HapticgenError, ValueError, ArithmeticError))
    assert info.value.found == "30 movable joints"
    assert entries(cache_dir) == []
    with pytest.raises(DerivationLimitError):   # generate refuses it before anything too
        generate(path)


def test_raising_the_limit_lets_a_chain_through_and_a_refusal_caches_nothing(tmp_path, cache_dir):
    path = chain_urdf(tmp_path, 3)
    with pytest.raises(DerivationLimitError, match=r"3 movable joints, more than the derivation's size limit of 2 "
                                                   r"\(DerivationLimits.max_joints\)") as info:
        derive(path, limits=DerivationLimits(max_joints=2))
    assert "--max-joints 3" in str(info.value)
    assert entries(cache_dir) == []
    dyn = derive(path, limits=DerivationLimits(max_joints=3))
    assert dyn.n == 3 and len(entries(cache_dir)) == 1


def test_the_terms_limit_stops_between_stages_and_caches_nothing(tmp_path, cache_dir):
    path = chain_urdf(tmp_path, 3)
    with pytest.raises(DerivationLimitError) as info:
        derive(path, limits=DerivationLimits(max_joints=3, max_terms=10))
    msg = str(info.value)
    for text in ("chain3", "a mass matrix of", "terms (3 movable joints)", "size limit of 10 terms",
                 "DerivationLimits.max_terms", "--max-terms", "estimated to take"):
        assert text in msg, (text, msg)
    assert entries(cache_dir) == []
    default = DerivationLimits()
    assert default.max_terms is None and default.terms_limit > 10_000   # scaled from max_joints
    assert DerivationLimits(max_joints=DEFAULT_MAX_JOINTS + 1).terms_limit > default.terms_limit


@pytest.mark.parametrize("kwargs", [{"max_joints": 0}, {"max_joints": -1}, {"max_joints": 2.5},
                                    {"max_joints": True}, {"max_terms": 0}])
def test_limits_are_validated(kwargs):
    with pytest.raises(ValueError, match="must be an integer >= 1"):
        DerivationLimits(**kwargs)


def test_short_runs_are_quiet_by_default(tmp_path, capsys):
    dyn = derive(chain_urdf(tmp_path, 2), cache=False)
    assert dyn.n == 2
    assert capsys.readouterr().err == ""


def test_progress_when_forced(tmp_path, capsys):
    lines = []
    p = Progress(sink=lines.append, after=0.0)
    files, ctx, par = generate(chain_urdf(tmp_path, 2), progress=p)
    assert capsys.readouterr().err == ""
    text = "\n".join(lines)
    assert lines[0].startswith("hapticgen: chain2 (") and "2 movable joints, estimated" in lines[0]
    for stage in ("kinematics", "tree inertia and gravity", "reduced M", "dM/dq", "regrouping", "grouping check",
                  "codegen (CSE)"):
        assert f"] {stage} (" in text, stage
    assert "; next: " in text and " left" in text
    assert p.groups == GENERATE and lines == p.lines
    # the default reporter prints to stderr once the run is long
    q = Progress(after=0.0)
    derive(chain_urdf(tmp_path, 2), progress=q, cache=False)
    err = capsys.readouterr().err
    assert "hapticgen: chain2" in err and "] kinematics (" in err


def test_progress_estimate_is_rescaled_by_the_stages_done():
    p = Progress(sink=[].append, after=1e9)

    class Dev:   # the two attributes Progress reads
        name = source = "fake"
        movable_joints = (None,) * 9

    p.begin(Dev(), GENERATE)
    first = p.remaining()
    assert first == pytest.approx(estimate(9)[0]) and not p.lines
    predicted = stage_estimates(9)
    p("kinematics", predicted["kinematics"] * 0.5)
    assert p.ratio() == 1.0   # a short first stage does not rescale the estimate yet
    p("tree inertia and gravity", predicted["tree inertia and gravity"] * 0.5)   # twice as fast as predicted
    assert p.ratio() == pytest.approx(0.5)
    rest = sum(v for k, v in predicted.items() if k not in ("kinematics", "tree inertia and gravity"))
    assert p.remaining() == pytest.approx(0.5 * rest)
    p("loaded from cache", 0.0)   # the derivation's stages skipped
    assert p.remaining() < 0.5 * rest
    assert reporter(False) is None and isinstance(reporter(None), Progress) and reporter(p) is p
    assert p.elapsed() < 60 and not p.lines   # never over `after`: nothing printed


def test_a_long_estimate_is_announced_before_the_work():
    lines = []
    p = Progress(sink=lines.append, after=PROGRESS_AFTER)

    class Dev:
        name, source = "big", "big.urdf"
        movable_joints = (None,) * DEFAULT_MAX_JOINTS

    p.begin(Dev(), GENERATE)
    assert len(lines) == 1 and lines[0].startswith(f"hapticgen: big (big.urdf): {DEFAULT_MAX_JOINTS} movable joints, "
                                                   "estimated") and "MB" in lines[0]


def test_a_run_that_turns_out_long_is_reported_from_then_on():
    lines = []
    p = Progress(sink=lines.append, after=0.05)

    class Dev:
        name = source = "one"
        movable_joints = (None,)

    p.begin(Dev(), ("derive",))   # estimated at a few milliseconds: quiet
    assert not lines
    time.sleep(0.06)
    p("kinematics", 0.06)
    assert len(lines) == 2 and "longer than 0.05 s" in lines[0] and "] kinematics (0.06 s)" in lines[1]
    p("tree inertia and gravity", 0.0)
    assert len(lines) == 3


def test_format_duration():
    assert [format_duration(s) for s in (0.25, 12, 90, 900, 7200, 5 * 86400, 3e9 * 86400 * 365.25)] == \
        ["0.2 s", "12 s", "1.5 min", "15 min", "2.0 h", "5 days", "10^9 years"]


def test_the_estimate_follows_the_measured_scaling():
    """The tables of hapticgen/progress.py fit benchmarks/results_derive_scaling.json (derive_scaling.py --fit):
    within a factor 2 for every spatial chain measured, and the default limit finishes within minutes."""
    rows = [r for r in json.loads(RESULTS.read_text())["rows"] if r["spatial"] and "groups" in r and r["n"] >= 5]
    assert {r["n"] for r in rows} >= {5, 6, 7, 8, 9}
    for r in rows:
        measured = sum(r["groups"][g] for g in GENERATE)
        predicted, mb = estimate(r["n"])
        assert 0.5 < predicted / measured < 2.0, (r["n"], predicted, measured)
        assert 0.5 < (mb - 80) / (r["peak_mb"]["all"] - 80) < 2.0, (r["n"], mb, r["peak_mb"])
    assert 60 < estimate(DEFAULT_MAX_JOINTS)[0] < 600
    assert estimate(30)[0] > 365 * 86400 and math.isfinite(estimate(30)[0])


def run(argv, capsys):
    rc = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return rc, err


@pytest.mark.parametrize("command", [["verify", "planar2r"], ["generate", "planar2r", "-o", "OUT"],
                                     ["simulate", "free", "-o", "OUT"], ["zwidth", "planar2r", "-o", "OUT"],
                                     ["certify", "planar2r", "-o", "OUT"]])
@pytest.mark.parametrize("option", ["--max-joints", "--max-terms"])
@pytest.mark.parametrize("value, found", [("0", "must be >= 1"), ("-1", "must be >= 1"),
                                          ("x", "expected an integer, found 'x'"), ("2.5", "expected an integer")])
def test_cli_limit_options_are_validated(capsys, tmp_path, monkeypatch, command, option, value, found):
    import hapticgen.sim.experiments

    def refuse(*args, **kwargs):
        raise AssertionError("WORK STARTED")

    monkeypatch.setattr(hapticgen.pipeline, "derive", refuse)
    monkeypatch.setattr(hapticgen.sim.experiments, "simulator", refuse)
    argv = [str(tmp_path / "o") if a == "OUT" else a for a in command]
    rc, err = run(argv + [option, value], capsys)
    assert rc == 2 and f"argument {option}" in err and found in err and "WORK STARTED" not in err
    if value in ("0", "-1"):
        assert f"found {value}" in err and "size limit" in err
    assert not (tmp_path / "o").exists()


def test_cli_refuses_a_long_chain_and_the_option_raises_the_limit(tmp_path, capsys, cache_dir):
    path = str(chain_urdf(tmp_path, 30))
    t0 = time.perf_counter()
    rc, err = run(["verify", path], capsys)
    assert rc == 2 and "30 movable joints" in err and "--max-joints 30" in err and "hapticgen: error:" in err
    rc, err = run(["generate", path, "-o", str(tmp_path / "g")], capsys)
    assert rc == 2 and "30 movable joints" in err and not (tmp_path / "g").exists()
    assert time.perf_counter() - t0 < 20.0
    small = str(chain_urdf(tmp_path, 3))
    rc, err = run(["verify", small, "--samples", "20", "--max-joints", "2"], capsys)
    assert rc == 2 and "3 movable joints" in err and "size limit of 2" in err
    rc, err = run(["verify", small, "--samples", "20", "--max-terms", "10", "-q"], capsys)
    assert rc == 2 and "terms" in err and "--max-terms" in err and err.count("\n") == 1
    assert entries(cache_dir) == []
    rc, err = run(["verify", small, "--samples", "20", "--max-joints", "3"], capsys)
    assert rc in (0, 1) and "size limit" not in err and "] kinematics (" in err   # verify prints every stage
    assert len(entries(cache_dir)) == 1
    assert os.path.exists(small)


def test_the_scaling_benchmark_runs():
    """benchmarks/derive_scaling.py's child measures every stage of the model (smoke test, 2 joints)."""
    import sys

    sys.path.insert(0, str(RESULTS.parent))
    import derive_scaling

    r = derive_scaling.run_one(2, True, timeout=300.0)
    assert "error" not in r and "timeout" not in r, r
    assert set(r["groups"]) == set(GENERATE) | {"verify", "property III"}
    assert {"kinematics", "tree inertia and gravity", "dM/dq", "regrouping", "codegen (CSE)"} <= set(r["stages"])
    assert r["M_terms"] > 0 and r["peak_mb"]["all"] > 0


def test_a_run_found_long_at_its_last_stage_does_not_promise_time_left():
    lines = []
    p = Progress(sink=lines.append, after=0.05)

    class Dev:
        name = source = "one"
        movable_joints = (None,)

    p.begin(Dev(), ("derive",))
    time.sleep(0.06)
    for stage in list(p._predicted):
        p(stage, 0.0)
    assert lines and "longer than 0.05 s (derive)" in lines[0] and "left" not in lines[0], lines


def test_a_tree_is_estimated_by_its_longest_branch():
    """The progress model is a serial chain's: a closed chain's tree (the delta's legs of three joints, its
    platform on three prismatic joints) is estimated as a chain of its longest branch, not of all its joints
    (the delta's 12 joints were announced at 6 hours; it derives in seconds)."""
    from hapticgen.device import load_device
    from hapticgen.progress import Progress, chain_depth

    assert [chain_depth(load_device(d)) for d in ("delta3", "pantograph", "puma560", "hapkit")] == [3, 2, 6, 1]
    lines = []
    p = Progress(sink=lines.append)
    p.begin(load_device("delta3"), ("derive", "parameterize", "codegen"))
    assert not lines and p.remaining() < 20.0


def test_the_joint_limit_counts_the_longest_branch(tmp_path):
    """A user's delta (12 tree joints, 3 on each branch) passes the default limit as the built-in does; a tree
    over a lowered limit is refused with its branch and its total named."""
    import yaml

    from hapticgen.device import load_device

    data = yaml.safe_load((pathlib.Path(hapticgen.__file__).parent / "devices" / "delta3.yaml").read_text())
    data["name"] = "my_delta"
    path = tmp_path / "my_delta.yaml"
    path.write_text(yaml.safe_dump(data))
    dev = load_device(str(path))
    assert len(dev.movable_joints) == 12
    DerivationLimits().check_device(dev)   # no error
    with pytest.raises(DerivationLimitError, match=r"3 movable joints on its longest branch \(12 in all\), more "
                                                   r"than the derivation's size limit of 2") as info:
        DerivationLimits(max_joints=2).check_device(dev)
    assert "--max-joints 3" in str(info.value) and "my_delta.yaml" in str(info.value)
