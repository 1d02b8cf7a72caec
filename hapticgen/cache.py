"""On-disk cache of derived dynamics, keyed by a hash of the device.

Symbolic derivation is the slow part of the pipeline; the derived exact
polynomials are stored as JSON data (exponent tuples and rational coefficients
as decimal strings; nothing read back is ever evaluated as code) under
``$HAPTICGEN_CACHE_DIR`` (default ``~/.cache/hapticgen``).  The key is the
device name and fingerprint plus the derivation version, so a changed device
or a changed derivation never reads stale data.  ``HAPTICGEN_NO_CACHE=1``
disables the cache.  Writes are atomic (temporary file + rename).

An entry is two lines: a JSON header (format, versions, device fingerprint,
SHA-256 and size of the payload) and the JSON payload.  :func:`validate_entry`
checks the header, the payload's hash (before the payload is parsed) and the
payload's schema; an entry that fails any check is reported with a
:class:`CacheWarning` naming the file and the problem, and the model is derived
again and the entry rewritten.  A cache location that cannot be read or
written is reported once per process and location; derivation then proceeds
without caching.  The hash detects truncated, corrupted and edited entries; it
is not a signature (whoever can write the cache directory can also write a
matching hash).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tempfile
import warnings
from typing import TYPE_CHECKING

import sympy as sp
from sympy import QQ

from .model.dynamics import DERIVATION_VERSION, Dynamics, Quantity
from .model.kinematics import derive_kinematics

if TYPE_CHECKING:
    from .device.model import Device

#: Name and version of the entry format (the header's ``format`` and ``format_version``).
FORMAT = "hapticgen-dynamics-cache"
FORMAT_VERSION = 2

#: The payload's keys (every one required, no other allowed).
PAYLOAD_KEYS = frozenset({"theta", "nominal", "delta", "M", "dM", "G", "F", "J", "x", "dJ", "tree_M", "tree_G",
                          "timings"})


class CacheWarning(UserWarning):
    """A cache entry was rejected, or the cache location cannot be used."""


class CacheEntryError(ValueError):
    """Why a cache entry was rejected (raised by :func:`validate_entry`)."""


#: Cache locations already reported as unusable in this process.
_reported_locations: set = set()


def cache_dir() -> str:
    """The cache directory: ``$HAPTICGEN_CACHE_DIR``, default ``~/.cache/hapticgen``."""
    return os.environ.get("HAPTICGEN_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "hapticgen")


def enabled() -> bool:
    """False when ``$HAPTICGEN_NO_CACHE`` is ``1``, ``true`` or ``yes``."""
    return os.environ.get("HAPTICGEN_NO_CACHE", "") not in ("1", "true", "yes")


def _key(device, kind: str) -> str:
    """The entry's file name.

    A name with ``/``, other unsafe characters or over 64 bytes is shortened to a safe prefix plus a hash of
    the name, so every key is one file name within the usual 255-byte limit.  The entry format's version is
    part of the name, so entries of an older format (plain ``.json``) are never read.
    """
    name = device.name
    if not re.fullmatch(r"[A-Za-z0-9_.+-]{1,64}", name) or name.startswith("."):
        safe = re.sub(r"[^A-Za-z0-9_.+-]", "_", name)[:32].lstrip(".")
        name = f"{safe}~{hashlib.sha256(name.encode('utf-8', 'surrogatepass')).hexdigest()[:12]}"
    return f"{kind}-{name}-{device.fingerprint()[:24]}-v{DERIVATION_VERSION}.f{FORMAT_VERSION}.entry"


def _warn(message: str) -> None:
    warnings.warn(message, CacheWarning, stacklevel=4)


def _report_location(directory: str, err: OSError) -> None:
    """Report an unusable cache location once per process and location."""
    if directory not in _reported_locations:
        _reported_locations.add(directory)
        why = "it is not a directory" if os.path.exists(directory) and not os.path.isdir(directory) else \
            (err.strerror or str(err))
        _warn(f"hapticgen cache: cannot use the cache location {directory!r} ({why}); "
              "deriving without the cache (set HAPTICGEN_CACHE_DIR to a writable directory, or "
              "HAPTICGEN_NO_CACHE=1 to silence this)")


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


def _poly_ok(p, ngens: int) -> bool:
    """A polynomial ``{"t": [[exponents, numerator, denominator], ...]}`` with ``ngens`` exponents per term."""
    if not isinstance(p, dict) or set(p) != {"t"} or not isinstance(p["t"], list):
        return False
    for t in p["t"]:
        if not (isinstance(t, list) and len(t) == 3 and isinstance(t[0], list) and len(t[0]) == ngens
                and all(type(e) is int and e >= 0 for e in t[0])
                and isinstance(t[1], str) and re.fullmatch(r"-?[0-9]{1,4000}", t[1])
                and isinstance(t[2], str) and re.fullmatch(r"[1-9][0-9]{0,3999}", t[2])):
            return False
    return True


def _nested_ok(x, shape: tuple, ngens: int) -> bool:
    """``x`` is a nested list of the given shape (``()`` = one polynomial) of valid polynomials."""
    if not shape:
        return _poly_ok(x, ngens)
    return isinstance(x, list) and len(x) == shape[0] and all(_nested_ok(y, shape[1:], ngens) for y in x)


def _quantity_problem(q, shape: tuple, ngens: int) -> str | None:
    """What is wrong with an encoded Quantity of terms of the given shape, or None."""
    if not isinstance(q, dict) or set(q) != {"power", "terms"}:
        return "not a mapping with exactly the keys 'power' and 'terms'"
    if type(q["power"]) is not int or q["power"] < 0:
        return f"power {q['power']!r} is not a non-negative integer"
    if not isinstance(q["terms"], list):
        return "terms is not a list"
    names = []
    for t in q["terms"]:
        if not (isinstance(t, list) and len(t) == 2 and (t[0] is None or (isinstance(t[0], str) and t[0]))):
            return f"term {str(t)[:60]!r} is not [name or null, polynomials]"
        if not _nested_ok(t[1], shape, ngens):
            return f"term {t[0]!r} is not a {'x'.join(map(str, shape)) or 'scalar'} array of polynomials in " \
                   f"{ngens} variables"
        names.append(t[0])
    if len(set(names)) != len(names):
        return "a term name appears twice"
    return None


def _shapes_problem(data: dict, n: int, ngens: int) -> str | None:
    """What is wrong with the quantities of a payload for n coordinates, or None."""
    try:  # m, the number of tree coordinates, from the first tree_G term (checked below like every other)
        m = len(data["tree_G"]["terms"][0][1])
    except (TypeError, KeyError, IndexError):
        m = 0
    has_task = data["J"] is not None
    checks = [("M", data["M"], (n, n)), ("G", data["G"], (n,)), ("F", data["F"], (n, n)),
              ("tree_M", data["tree_M"], (m, m)), ("tree_G", data["tree_G"], (m,))]
    if has_task or data["x"] is not None:
        checks += [("J", data["J"], (n, n)), ("x", data["x"], (n,))]
    for key, count in (("dM", n), ("dJ", n if has_task else 0)):
        if not isinstance(data[key], list) or len(data[key]) != count:
            return f"{key} is not a list of {count} quantities"
        checks += [(f"{key}[{k}]", q, (n, n)) for k, q in enumerate(data[key])]
    for key, q, shape in checks:
        problem = _quantity_problem(q, shape, ngens)
        if problem:
            return f"{key}: {problem}"
    return None


def validate_entry(raw: bytes, device: Device, ngens: int) -> dict:
    """Check a cache entry read from disk and return its payload.

    The header is checked first (format, format and derivation versions, the device's name and full
    fingerprint), then the SHA-256 and size of the payload bytes against the header (before the payload is
    parsed), then the payload's schema: the keys, the parameter names and nominal values, and the shape of
    every quantity (n x n for ``M``, ``F``, ``J``, ``dM[k]`` and ``dJ[k]``, n for ``G`` and ``x``, m x m and m
    for the tree quantities) with polynomials in ``ngens`` variables and integer coefficients as decimal strings.
    Nothing is evaluated: the payload is JSON data only.

    Parameters
    ----------
    raw : bytes
        The file's content.
    device : Device
        The device the entry is expected to hold (its ``name``, ``fingerprint()`` and ``independent``).
    ngens : int
        Number of generators of the device's polynomial ring (exponents per term).

    Returns
    -------
    dict
        The payload, with the keys :data:`PAYLOAD_KEYS`.

    Raises
    ------
    CacheEntryError
        With a message saying what is wrong (truncated, corrupted, another format or version, another device,
        content not matching its hash, or a schema violation).
    """
    header_bytes, sep, body = raw.partition(b"\n")
    try:
        header = json.loads(header_bytes.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise CacheEntryError("the header is not JSON (corrupted, or an entry of an older format)") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise CacheEntryError(f"not a {FORMAT} entry (an older format, or another file)")
    expected = {"format_version": FORMAT_VERSION, "derivation_version": DERIVATION_VERSION, "device": device.name,
                "fingerprint": device.fingerprint()}
    for k, v in expected.items():
        if header.get(k) != v:
            raise CacheEntryError(f"header {k} is {header.get(k)!r}, expected {v!r}")
    if not sep or header.get("size") != len(body):
        raise CacheEntryError(f"payload is {len(body)} bytes, the header says {header.get('size')!r} (truncated or "
                              "edited)")
    if hashlib.sha256(body).hexdigest() != header.get("sha256"):
        raise CacheEntryError("the payload does not match its content hash (sha256): the entry was edited or "
                              "corrupted")
    try:
        data = json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        raise CacheEntryError(f"the payload is not JSON ({e})") from None
    if not isinstance(data, dict) or set(data) != PAYLOAD_KEYS:
        found = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise CacheEntryError(f"payload keys are {found}, expected {sorted(PAYLOAD_KEYS)}")
    theta, nominal = data["theta"], data["nominal"]
    if not (isinstance(theta, list) and all(isinstance(s, str) and s.isidentifier() for s in theta)
            and len(set(theta)) == len(theta)):
        raise CacheEntryError("theta is not a list of distinct parameter names")
    if not (isinstance(nominal, list) and len(nominal) == len(theta)
            and all(type(v) in (int, float) and math.isfinite(v) for v in nominal)):
        raise CacheEntryError(f"nominal is not a list of {len(theta)} finite numbers")
    if not (isinstance(data["timings"], dict)
            and all(type(v) in (int, float) and math.isfinite(v) for v in data["timings"].values())):
        raise CacheEntryError("timings is not a mapping of stage names to seconds")
    if not _nested_ok(data["delta"], (), ngens):
        raise CacheEntryError(f"delta is not a polynomial in {ngens} variables")
    problem = _shapes_problem(data, len(device.independent), ngens)
    if problem:
        raise CacheEntryError(problem)
    return data


def store_dynamics(dyn: Dynamics) -> None:
    """Write the derived polynomials of ``dyn`` to the cache (atomically).

    An unusable cache location is reported once (:class:`CacheWarning`) and the entry is not written.
    """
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
    body = json.dumps(data, separators=(",", ":")).encode()
    header = {"format": FORMAT, "format_version": FORMAT_VERSION, "derivation_version": DERIVATION_VERSION,
              "device": dyn.device.name, "fingerprint": dyn.device.fingerprint(),
              "sha256": hashlib.sha256(body).hexdigest(), "size": len(body)}
    directory = cache_dir()
    path = os.path.join(directory, _key(dyn.device, "dynamics"))
    tmp = None
    try:
        os.makedirs(directory, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".entry-", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(json.dumps(header).encode() + b"\n" + body)
        os.replace(tmp, path)
        tmp = None
    except OSError as err:  # a read-only or full cache directory must never break a derivation
        _report_location(directory, err)
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


def load_dynamics(device: Device) -> Dynamics | None:
    """The cached Dynamics of ``device``, or None (no entry, or a rejected one: see :func:`validate_entry`).

    A rejected entry is reported with a :class:`CacheWarning` naming the file and the problem; the caller
    derives again and :func:`store_dynamics` rewrites the entry.
    """
    if not enabled():
        return None
    directory = cache_dir()
    path = os.path.join(directory, _key(device, "dynamics"))
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as err:
        _report_location(directory, err)
        return None
    kin = derive_kinematics(device)
    R = kin.ring.R
    try:
        data = validate_entry(raw, device, R.ngens)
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
    except (CacheEntryError, ValueError, TypeError, KeyError, IndexError, ArithmeticError) as err:
        _warn(f"hapticgen cache: rejected the entry {path}: {err}; deriving again and rewriting it")
        return None
