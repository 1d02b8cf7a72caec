"""The generated step refuses invalid parameters (issue 16, point 3).

``PREFIX_check_params`` and ``PREFIX_init`` return the code of the first field outside its range (the
ranges of hapticgen/control/validity.py, listed in the header); the step checks one part of params per
sample and returns 5 (tau = 0, state untouched) once it reaches an invalid field, checks tau_max and
det_min every sample, and checks every real field it writes into the state finite.  The contract is
checked on the compiled C, against the header's own promises: a step that returns 0 gives a finite
torque within tau_max and a finite state.
"""

from __future__ import annotations

import ctypes
import math
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hapticgen.control.options import options_for, params_fields, parse_assignments
from hapticgen.control.validity import OPTIONAL_RANGES, RANGES, field_problems
from hapticgen.pipeline import generate

pytestmark = pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None and shutil.which("gcc") is None,
                                reason="no C compiler")

GENERATED = os.path.join(os.path.dirname(__file__), "..", "generated")


def _state_bytes(c) -> bytes:
    return bytes(memoryview(c.state).cast("B"))


def _real_fields(c) -> list:
    """(name, length) of every real field of the params struct."""
    return [(f["name"], f["length"]) for f in c.ctx["params"] if f["ctype"] == "hg_real"]


def _state_finite(c) -> bool:
    for f in c.ctx["state"]:
        if f["ctype"] == "hg_real" and not np.all(np.isfinite(c.get(c.state, f["name"]))):
            return False
    return True


def _set(c, name: str, index: int, value) -> None:
    v = getattr(c.params, name)
    if hasattr(v, "__len__"):
        v[index] = value
    else:
        setattr(c.params, name, value)


def _run_until_refused(c, q, nmax: int) -> list:
    """rc of up to ``nmax`` steps at rest at ``q``, stopping at the first non-zero one, which must leave
    tau = 0 and the state as it was but for the fault counter."""
    rcs = []
    for _ in range(nmax):
        before, faults = _state_bytes(c), c.state.faults
        rc, tau = c.step(q, np.zeros(c.nq), np.zeros(c.nx))
        rcs.append(rc)
        if rc:
            assert np.all(tau == 0.0) and c.state.faults == faults + 1
            c.state.faults = faults
            assert _state_bytes(c) == before
            c.state.faults = faults + 1
            break
    return rcs


def test_every_field_has_a_range_and_the_defaults_hold(built, derived):
    """Every params field of every controller has a documented range; the generated defaults satisfy it.  The
    composite adaptation's fields exist only where it is generated (adapt_composite > 0 at generation)."""
    for controller in ("admittance", "impedance", "coupler"):
        c, _ = built("pantograph", controller)
        names = [f["name"] for f in c.ctx["params"]]
        assert names == list(RANGES), set(names) ^ set(RANGES)   # RANGES' order is the codes'
        assert c.check_params() == 0 and c.init() == 0
    _, ctx, _ = generate(derived("pantograph"), options=options_for("admittance", adapt_composite=0.3))
    assert {f["name"] for f in ctx["params"]} == set(RANGES) | set(OPTIONAL_RANGES)


VARIANTS = sorted(d for d in os.listdir(GENERATED) if os.path.isdir(os.path.join(GENERATED, d)))


@pytest.mark.parametrize("variant", VARIANTS)
def test_header_lists_every_range(variant):
    """Each params field's line in the shipped header says its valid range, and the codes are listed."""
    d = os.path.join(GENERATED, variant)
    header = next(open(os.path.join(d, f), encoding="utf-8").read() for f in os.listdir(d) if f.endswith(".h"))
    body = header.split("typedef struct {", 1)[1].split("_params;", 1)[0]
    fields = [ln for ln in body.splitlines() if ";" in ln and "/*" in ln]
    assert len(fields) == len(RANGES)
    for ln in fields:
        name = re.match(r"\s*\w+ (\w+)", ln).group(1)
        assert f"valid {RANGES[name].text()};" in ln, ln
    assert re.search(r"int \w+_check_params\(", header) and "5 = invalid parameter" in header
    for k, name in enumerate(RANGES):
        assert f"_PARAM_{name.upper()} = {k + 1}," in header


# The cases (point 3): a field, an element, a value, and whether the step refuses it at once.
CASES = [
    ("tau_max", 0, math.nan, True), ("tau_max", 1, -5.0, True), ("tau_max", 0, math.inf, True),
    ("det_min", None, math.nan, True), ("det_min", None, -1.0, False), ("theta_min", 3, math.nan, False),
    ("theta_max", 0, math.nan, False), ("T", None, 0.0, False), ("T", None, -1e-3, False),
    ("Kd", 1, -1.0, False), ("Lambda", 0, -100.0, False), ("Gamma", 2, -1.0, False),
    ("m_tool", None, 0.0, False), ("m_tool", None, -0.35, False), ("wall_normal", 0, 0.0, False),
    ("acc_max", None, math.nan, False), ("M1", None, 0.0, False), ("newton_tol", None, 0.0, False),
    ("adapt_contact", None, 2.0, False), ("hand_comp", 0, math.inf, False), ("x_min", 0, math.nan, False),
]


@pytest.mark.parametrize("controller", ["admittance", "impedance", "coupler"])
@pytest.mark.parametrize("name,index,value,at_once", CASES)
def test_invalid_field_is_refused(built, centre, controller, name, index, value, at_once):
    """init and check_params name the field; the step returns 5 with tau = 0 and the state untouched (but the
    fault counter) within the check's parts, and at once for tau_max and a NaN det_min (a NaN det_min faults
    the singularity test, and a faulted step runs the whole check)."""
    c, par = built("pantograph", controller)
    q = centre(par)
    assert c.step(q, np.zeros(2), np.zeros(2))[0] == 0
    _set(c, name, index or 0, value)
    code = _expected_code(c, _values(c))   # a NaN theta_max fails theta_min <= theta_max first
    assert code and c.check_params() == code
    assert c.param_name(code) == (name if name != "theta_max" else "theta_min")
    parts = c.ctx["n_param_samples"]
    rcs = _run_until_refused(c, q, 1 if at_once else parts)
    assert rcs[-1] == 5 and (len(rcs) == 1 or not at_once), rcs
    # it stays refused, and a fresh init reports the field too
    assert c.step(q, np.zeros(2), np.zeros(2))[0] != 0
    assert c.init() == code


def test_init_flags_nan_theta0_and_starts_finite(built, centre):
    c, par = built("pantograph", "admittance")
    c.params.theta0[4] = math.nan
    assert c.init() == list(RANGES).index("theta0") + 1
    assert np.all(np.isfinite(c.get(c.state, "theta_hat")))
    c.default_params()
    assert c.check_params() == 0
    # the state from that init is usable once the field is fixed
    assert c.step(centre(par), np.zeros(2), np.zeros(2))[0] == 0


def test_double_mass_with_zero_mass_no_longer_writes_nan(built, centre, numeric):
    """The issue's case: ve_mode 3 with M1 = 0 wrote NaN into the VE state on a step that returned 0."""
    c, par = built("pantograph", "admittance")
    f = numeric(par)
    q0 = centre(par)
    c.params.ve_mode = 3
    c.params.M1 = 0.0
    x0 = f.x(q0)
    for k in range(40):   # push into the wall, past the offset
        q = f.ik(x0 + [0.0005 * k, 0.0])
        rc, tau = c.step(q, np.zeros(2), np.array([5.0, 0.0]))
        if rc == 0:
            assert _state_finite(c) and np.all(np.abs(tau) <= np.asarray(c.params.tau_max[:]))
        else:
            assert np.all(tau == 0.0)
    assert c.check_params() == list(RANGES).index("M1") + 1


def test_newton_iterations_are_bounded(built, centre):
    """newton_tol = 0 with a huge newton_iter: refused by the check, and one step stays bounded (the loop is
    capped at the range's upper end) even before the check reaches the field."""
    c, par = built("pantograph", "admittance", closed_form=False)
    q = centre(par)
    c.params.newton_tol = 0.0
    c.params.newton_iter = 10 ** 9
    import time
    t0 = time.perf_counter()
    rcs = _run_until_refused(c, q, c.ctx["n_param_samples"])
    assert time.perf_counter() - t0 < 5.0
    assert rcs[-1] in (3, 5)


def test_set_values_are_checked_at_parse_time():
    with pytest.raises(ValueError, match=r"--set 'tau_max=-1'.*tau_max: expected values in \(0, \+Inf\), found -1"):
        parse_assignments(["tau_max=-1"])
    with pytest.raises(ValueError, match=r"T: expected values in \(0, 1\]"):
        parse_assignments(["T=0"])
    with pytest.raises(ValueError, match=r"ve_mode: expected values in \[0, 3\], found 7"):
        parse_assignments(["ve_mode=7"])


def test_generator_refuses_invalid_defaults(derived):
    """Swapped theta bounds from a caller of params_fields (the Python side checks the same ranges)."""
    from hapticgen.identification.parameterization import parameterize

    dyn = derived("planar2r")
    par = parameterize(dyn)
    fields = params_fields(dyn, par, "admittance")
    assert field_problems(fields) == []
    bad = [f if f.name != "theta_min" else type(f)(f.name, f.ctype, f.length, f.unit, f.doc,
                                                    [v + 1e9 for v in f.default]) for f in fields]
    probs = field_problems(bad)
    assert len(probs) == 2 and probs[0].startswith("theta_min[0]: expected a value in (-Inf, theta_max]")
    assert probs[1].startswith("theta0[0]")


def _values(c) -> dict:
    """The params struct's values by field name (lists for arrays)."""
    return {f["name"]: (list(c.get(c.params, f["name"])) if f["length"] else c.get(c.params, f["name"]))
            for f in c.ctx["params"]}


def _expected_code(c, values: dict) -> int:
    """The first invalid field's code by the Python ranges (field_problems on the struct's values)."""
    from hapticgen.control.options import Field

    fields = []
    for f in c.ctx["params"]:
        v = values[f["name"]]
        fields.append(Field(f["name"], "real" if f["ctype"] == "hg_real" else "int", f["length"], "", "", v))
    probs = field_problems(fields)
    if not probs:
        return 0
    first = re.match(r"(\w+)", probs[0]).group(1)
    return list(RANGES).index(first) + 1


_SPECIAL = st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 0.0, -0.0, 1e300, -1e-300])


@st.composite
def _mutations(draw, fields):
    """A list of (field, element, value) changes to the default params: special values or scaled defaults."""
    out = []
    for _ in range(draw(st.integers(1, 4))):
        name, length, ctype = draw(st.sampled_from(fields))
        i = draw(st.integers(0, max(length, 1) - 1))
        if ctype == "int":
            v = draw(st.integers(-3, 12))
        else:
            v = draw(st.one_of(_SPECIAL, st.floats(-10.0, 10.0, allow_nan=False)))
        out.append((name, i, v))
    return out


@settings(max_examples=30, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_random_params_keep_the_contract(built, centre, data):
    """Random parameter structs (special values, negatives, scaled, swapped): check_params agrees with the
    Python ranges, and every step that returns 0 gives a finite tau within |tau_max| and a finite state."""
    controller = data.draw(st.sampled_from(["admittance", "impedance", "coupler"]))
    c, par = built("pantograph", controller)
    fields = [(f["name"], f["length"], "int" if f["ctype"] == "int" else "real") for f in c.ctx["params"]]
    for name, i, v in data.draw(_mutations(fields)):
        _set(c, name, i, int(v) if isinstance(v, int) else float(v))
    expected = _expected_code(c, _values(c))
    assert c.check_params() == expected
    c.init()
    q0 = centre(par)
    rng = np.random.default_rng(data.draw(st.integers(0, 2 ** 16)))
    for _ in range(c.ctx["n_param_samples"] + 2):
        q = q0 + 0.02 * rng.normal(size=2)
        rc, tau = c.step(q, rng.normal(size=2), 3.0 * rng.normal(size=2))
        if rc == 0:
            tm = np.asarray(c.params.tau_max[:])
            assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= np.abs(tm))
            assert _state_finite(c)
        else:
            assert np.all(tau == 0.0)
    if expected:
        assert c.step(q0, np.zeros(2), np.zeros(2))[0] != 0


def _fuzz_source(ctx) -> str:
    """A C harness that mutates the params struct at random between steps and checks the contract."""
    prefix, P = ctx["prefix"], ctx["PREFIX"]
    reals = [(f["name"], f["length"]) for f in ctx["params"] if f["ctype"] == "hg_real"]
    ints = [f["name"] for f in ctx["params"] if f["ctype"] == "int"]
    sreal = [(f["name"], f["length"]) for f in ctx["state"] if f["ctype"] == "hg_real"]
    ptr = ", ".join(f"p.{n}" if ln else f"&p.{n}" for n, ln in reals)
    lens = ", ".join(str(ln or 1) for _, ln in reals)
    iptr = ", ".join(f"&p.{n}" for n in ints)
    state_checks = "\n".join(f"            for (int i = 0; i < {ln}; ++i) if (!isfinite(s.{n}[i])) STATE_FAIL({n});"
                             if ln else f"            if (!isfinite(s.{n})) STATE_FAIL({n});" for n, ln in sreal)
    start = "\n".join(f"        q[{i}] = {v!r} + 0.05 * (rnd() - 0.5);" for i, v in enumerate(ctx["start"]))
    return f"""
#include <stdio.h>
#include <stdint.h>
#include <string.h>
#include <math.h>
#include "{prefix}.h"
#define STATE_FAIL(f) do {{ printf("step %d returned 0 with a non-finite state." #f "\\n", k); return 7; }} while (0)
static uint64_t st = 88172645463325252ull;
static double rnd(void) {{
    st ^= st << 13; st ^= st >> 7; st ^= st << 17;
    return (double)(st >> 11) / 9007199254740992.0;
}}
static double special(double d) {{
    double u = rnd();
    if (u < 0.2) return NAN;
    if (u < 0.35) return INFINITY;
    if (u < 0.45) return -INFINITY;
    if (u < 0.6) return -d;
    if (u < 0.7) return 0.0;
    if (u < 0.8) return d * 1e6;
    return d * (0.5 + rnd());
}}
int main(void) {{
    {prefix}_params p, d, last; {prefix}_state s;
    {prefix}_default_params(&d); p = d; last = p;
    if ({prefix}_init(&s, &p) != 0) return 2;
    double *reals[] = {{ {ptr} }};
    const int lens[] = {{ {lens} }};
    int *ints[] = {{ {iptr} }};
    const int nreal = (int)(sizeof lens / sizeof lens[0]), nint = (int)(sizeof ints / sizeof ints[0]);
    int ok = 0, refused = 0, invalid_steps = 0, stale = 0;
    for (int k = 0; k < 100000; ++k) {{
        double u = rnd();
        if (u < 0.02) p = d;                                   /* back to the defaults */
        else if (u < 0.04) {{                                  /* one real element: NaN, Inf, negative, ... */
            int f = (int)(rnd() * nreal), i = (int)(rnd() * lens[f]);
            reals[f][i] = special(reals[f][i]);
        }} else if (u < 0.05) {{                               /* one int field */
            *ints[(int)(rnd() * nint)] = (int)(rnd() * 20.0) - 5;
        }} else if (u < 0.055) {{                              /* swapped projection bounds */
            int i = (int)(rnd() * {P}_NP);
            double t = p.theta_min[i]; p.theta_min[i] = p.theta_max[i]; p.theta_max[i] = t;
        }}
        double q[{P}_NQ], qd[{P}_NQ], fh[{P}_NX], tau[{P}_NQ];
        for (int i = 0; i < {P}_NQ; ++i) qd[i] = 2.0 * (rnd() - 0.5);
{start}
        for (int a = 0; a < {P}_NX; ++a) fh[a] = 6.0 * (rnd() - 0.5);
        const int valid = {prefix}_check_params(&p) == 0;
        int rc = {prefix}_step(&s, &p, q, qd, fh, tau);
        if (rc) {{
            ++refused;
            for (int i = 0; i < {P}_NQ; ++i) if (tau[i] != 0.0) return 3;
            if (rc == 5 && valid) return 8;                    /* refused a valid struct */
        }} else {{
            ++ok;
            for (int i = 0; i < {P}_NQ; ++i) if (!isfinite(tau[i]) || !(fabs(tau[i]) <= p.tau_max[i])) return 4;
{state_checks}
            if (valid)
                for (int i = 0; i < {P}_NP; ++i)
                    if (!(s.theta_hat[i] >= p.theta_min[i] && s.theta_hat[i] <= p.theta_max[i])) ++stale;
        }}
        /* an invalid struct left unchanged is refused within NPARTS steps */
        if (memcmp(&p, &last, sizeof p) != 0 || valid || rc == 5) invalid_steps = 0;
        else if (++invalid_steps > NPARTS) return 9;
        last = p;
    }}
    printf("ok %d refused %d stale %d\\n", ok, refused, stale);
    return ok > 0 && refused > 0 ? 0 : 6;
}}
"""


@pytest.mark.slow
def test_sanitizers_random_params_fuzz(tmp_path, built):
    """ASan/UBSan: the step under random parameter structs (NaN, Inf, negative, zero, huge, swapped bounds) and
    random inputs; every step that returns 0 has a finite tau within tau_max and a finite state, a valid struct
    is never refused with 5, and an invalid one is refused within the check's parts."""
    c, _ = built("pantograph", "admittance")
    src = os.path.join(GENERATED, "pantograph_admittance")
    harness = tmp_path / "fuzz.c"
    harness.write_text(_fuzz_source(c.ctx).replace("NPARTS", str(c.ctx["n_param_samples"])))
    exe = tmp_path / "fuzz"
    cmd = ["cc", "-std=c99", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-I", src,
           str(harness), os.path.join(src, "pantograph.c"), "-o", str(exe), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "runtime error" not in run.stderr and "AddressSanitizer" not in run.stderr
    print(run.stdout)


def test_ctypes_bindings_see_the_new_entry_points(built):
    c, _ = built("pantograph", "admittance")
    assert isinstance(c.lib.pantograph_check_params, ctypes._CFuncPtr)
    assert c.param_name(0) == "" and c.param_name(10 ** 6) == "" and c.param_name(1) == "T"
