"""On-disk cache of derived dynamics, keyed by a hash of the device.

Symbolic derivation is the slow part of the pipeline; the derived exact
polynomials are stored as JSON (exponent tuples and rational coefficients)
under ``$HAPTICGEN_CACHE_DIR`` (default ``~/.cache/hapticgen``).  The key
is the device fingerprint plus the derivation version, so a changed device
or a changed derivation never reads stale data.  ``HAPTICGEN_NO_CACHE=1``
disables the cache.  Writes are atomic (temporary file + rename).
"""

from __future__ import annotations

import json
import os
import tempfile
from typing import TYPE_CHECKING

import sympy as sp
from sympy import QQ

from .model.dynamics import DERIVATION_VERSION, Dynamics, Quantity
from .model.kinematics import derive_kinematics

if TYPE_CHECKING:
    from .device.model import Device


def cache_dir() -> str:
    """The cache directory: ``$HAPTICGEN_CACHE_DIR``, default ``~/.cache/hapticgen``."""
    return os.environ.get("HAPTICGEN_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "hapticgen")


def enabled() -> bool:
    """False when ``$HAPTICGEN_NO_CACHE`` is ``1``, ``true`` or ``yes``."""
    return os.environ.get("HAPTICGEN_NO_CACHE", "") not in ("1", "true", "yes")


def _key(device, kind: str) -> str:
    return f"{kind}-{device.name}-{device.fingerprint()[:24]}-v{DERIVATION_VERSION}.json"


def _enc(x):
    """Nested lists of ring elements -> JSON; a polynomial is ``{"t": [[exponents, num, den], ...]}``."""
    if isinstance(x, list):
        return [_enc(y) for y in x]
    return {"t": [[list(m), str(c.numerator), str(c.denominator)] for m, c in x.terms()]}


def _decode(R, x):
    if isinstance(x, dict):
        return R.from_dict({tuple(m): QQ(int(a), int(b)) for m, a, b in x["t"]}) if x["t"] else R.zero
    return [_decode(R, y) for y in x]


def _enc_quantity(q):
    return {"power": q.power, "terms": [[None if s is None else s.name, _enc(X)] for s, X in q.terms.items()]}


def _dec_quantity(R, d):
    terms = {}
    for name, X in d["terms"]:
        terms[None if name is None else sp.Symbol(name, real=True)] = _decode(R, X)
    return Quantity(terms, d["power"])


def store_dynamics(dyn: Dynamics) -> None:
    """Write the derived polynomials of ``dyn`` to the cache (atomically)."""
    if not enabled():
        return
    data = {
        "theta": [s.name for s in dyn.theta],
        "nominal": [dyn.theta_nominal[s] for s in dyn.theta],
        "delta": _enc(dyn.delta),
        "M": _enc_quantity(dyn.M),
        "dM": [_enc_quantity(q) for q in dyn.dM],
        "G": _enc_quantity(dyn.G),
        "F": _enc_quantity(dyn.F),
        "J": None if dyn.J is None else _enc_quantity(dyn.J),
        "x": None if dyn.x is None else _enc_quantity(dyn.x),
        "dJ": [_enc_quantity(q) for q in dyn.dJ],
        "tree_M": _enc_quantity(dyn.tree_M),
        "tree_G": _enc_quantity(dyn.tree_G),
        "timings": dyn.timings,
    }
    path = os.path.join(cache_dir(), _key(dyn.device, "dynamics"))
    try:
        os.makedirs(cache_dir(), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=cache_dir(), suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh)
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only or full cache directory must never break a derivation


def load_dynamics(device: Device) -> Dynamics | None:
    """The cached Dynamics of ``device``, or None."""
    if not enabled():
        return None
    path = os.path.join(cache_dir(), _key(device, "dynamics"))
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return None
    kin = derive_kinematics(device)
    R = kin.ring.R
    theta = tuple(sp.Symbol(n, real=True) for n in data["theta"])
    return Dynamics(
        device=device,
        kinematics=kin,
        q=kin.independent,
        qd=tuple(sp.Symbol(f"{q.name}_d", real=True) for q in kin.independent),
        theta=theta,
        theta_nominal=dict(zip(theta, data["nominal"])),
        delta=_decode(R, data["delta"]),
        M=_dec_quantity(R, data["M"]),
        dM=tuple(_dec_quantity(R, q) for q in data["dM"]),
        G=_dec_quantity(R, data["G"]),
        F=_dec_quantity(R, data["F"]),
        J=None if data["J"] is None else _dec_quantity(R, data["J"]),
        x=None if data["x"] is None else _dec_quantity(R, data["x"]),
        dJ=tuple(_dec_quantity(R, q) for q in data["dJ"]),
        tree_M=_dec_quantity(R, data["tree_M"]),
        tree_G=_dec_quantity(R, data["tree_G"]),
        timings=dict(data["timings"], cached=True),
    )
