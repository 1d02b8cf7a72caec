"""The cache validates what it reads (header, content hash, schema): a bad entry is re-derived with a warning and
rewritten; an unusable cache location is reported once; no case reaches the user as a traceback (issue 16)."""

import hashlib
import json
import os
import re
import warnings

import pytest

import hapticgen
from hapticgen import cache

DEVICE = "planar2r"


@pytest.fixture
def cdir(tmp_path, monkeypatch):
    """A fresh cache directory and a fresh 'already reported' memory."""
    d = tmp_path / "cache"
    monkeypatch.setenv("HAPTICGEN_CACHE_DIR", str(d))
    monkeypatch.delenv("HAPTICGEN_NO_CACHE", raising=False)
    monkeypatch.setattr(cache, "_reported_locations", set())
    return d


def derive_recorded(device=DEVICE):
    """derive(device) -> (Dynamics, [CacheWarning messages])."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        dyn = hapticgen.derive(device)
    assert all(issubclass(x.category, cache.CacheWarning) for x in w), [str(x.message) for x in w]
    return dyn, [str(x.message) for x in w]


def entry_path(cdir):
    (p,) = [p for p in cdir.iterdir() if p.name.endswith(".entry")]
    return p


def split(raw):
    header, _, body = raw.partition(b"\n")
    return json.loads(header), body


def rehash(header, body):
    """An entry with ``body`` and a header whose size and hash match it (a self-consistent entry)."""
    header = dict(header, sha256=hashlib.sha256(body).hexdigest(), size=len(body))
    return json.dumps(header).encode() + b"\n" + body


def without_timings(raw):
    header, body = split(raw)
    assert header["sha256"] == hashlib.sha256(body).hexdigest()
    data = json.loads(body)
    data.pop("timings")
    return {k: v for k, v in header.items() if k not in ("sha256", "size")}, data


def same_model(a, b):
    assert a.theta == b.theta and a.theta_nominal == b.theta_nominal and a.delta == b.delta
    for x, y in [(a.M, b.M), (a.G, b.G), (a.F, b.F), (a.J, b.J), (a.x, b.x), (a.tree_M, b.tree_M)]:
        assert x.power == y.power and x.terms == y.terms
    assert all(x.terms == y.terms for x, y in zip(a.dM, b.dM))


def test_entry_is_written_and_read_back_without_warning(cdir):
    fresh, w = derive_recorded()
    assert w == [] and not fresh.timings.get("cached")
    header, body = split(entry_path(cdir).read_bytes())
    assert header["format"] == cache.FORMAT and header["sha256"] == hashlib.sha256(body).hexdigest()
    again, w = derive_recorded()
    assert w == [] and again.timings.get("cached")
    same_model(again, fresh)


def _drop_last_theta(raw):
    """A friction parameter dropped (the payload gets shorter: caught by the size in the header)."""
    header, body = split(raw)
    data = json.loads(body)
    data["theta"], data["nominal"] = data["theta"][:-1], data["nominal"][:-1]
    return json.dumps(header).encode() + b"\n" + json.dumps(data, separators=(",", ":")).encode()


def _same_size_edit(raw):
    """A parameter renamed and a nominal value changed, the payload's size unchanged: only the hash sees it."""
    header, body = split(raw)
    assert b'"fv_q2"' in body and b"\"nominal\":[1.0," in body
    edited = body.replace(b'"fv_q2"', b'"fv_q7"').replace(b"\"nominal\":[1.0,", b"\"nominal\":[2.0,")
    assert len(edited) == len(body) and edited != body
    return json.dumps(header).encode() + b"\n" + edited


def _header(**changes):
    def edit(raw):
        header, body = split(raw)
        return json.dumps(dict(header, **changes)).encode() + b"\n" + body
    return edit


BAD_ENTRIES = {
    "truncated": (lambda raw: raw[: len(raw) // 2], "(truncated or edited)"),
    "truncated header": (lambda raw: raw[:40], "header is not JSON"),
    "empty": (lambda raw: b"", "header is not JSON"),
    "garbage bytes": (lambda raw: bytes(range(256)) * 8, "header is not JSON"),
    "json object {}": (lambda raw: b"{}", "not a hapticgen-dynamics-cache entry"),
    "json list []": (lambda raw: b"[]", "not a hapticgen-dynamics-cache entry"),
    "old single-JSON format": (lambda raw: split(raw)[1], "not a hapticgen-dynamics-cache entry"),
    "other format version": (_header(format_version=1), "format_version is 1"),
    "other derivation version": (_header(derivation_version="3"), "derivation_version is '3'"),
    "other device": (_header(fingerprint="0" * 64), "fingerprint is '000"),
    "dropped parameter": (_drop_last_theta, "(truncated or edited)"),
    "edited content, same size": (_same_size_edit, "does not match its content hash"),
    "payload {} with a matching hash": (lambda raw: rehash(split(raw)[0], b"{}"), "payload keys are []"),
    "payload [] with a matching hash": (lambda raw: rehash(split(raw)[0], b"[]"), "payload keys are list"),
    "payload not JSON with a matching hash": (lambda raw: rehash(split(raw)[0], b"\xff{"), "payload is not JSON"),
}


@pytest.mark.parametrize("case", list(BAD_ENTRIES))
def test_bad_entry_is_reported_rederived_and_rewritten(cdir, case):
    fresh, _ = derive_recorded()
    path = entry_path(cdir)
    good = path.read_bytes()
    spoil, reason = BAD_ENTRIES[case]
    path.write_bytes(spoil(good))
    dyn, w = derive_recorded()
    assert len(w) == 1 and str(path) in w[0] and reason in w[0], w
    assert not dyn.timings.get("cached")
    same_model(dyn, fresh)
    assert without_timings(path.read_bytes()) == without_timings(good)  # rewritten
    again, w = derive_recorded()
    assert w == [] and again.timings.get("cached")


def test_edited_content_is_caught_by_the_hash_alone(cdir):
    """The edited entry is otherwise valid: with its hash recomputed, validate_entry accepts it."""
    derive_recorded()
    path = entry_path(cdir)
    edited = _same_size_edit(path.read_bytes())
    dev = hapticgen.load_device(DEVICE)
    ngens = cache.derive_kinematics(dev).ring.R.ngens
    header, body = split(edited)
    assert "fv_q7" in cache.validate_entry(rehash(header, body), dev, ngens)["theta"]
    with pytest.raises(cache.CacheEntryError, match="content hash"):
        cache.validate_entry(edited, dev, ngens)


def _payload_edit(fn):
    def edit(raw):
        header, body = split(raw)
        data = json.loads(body)
        fn(data)
        return rehash(header, json.dumps(data).encode())
    return edit


SCHEMA_VIOLATIONS = {
    "missing key": (lambda d: d.pop("F"), "payload keys are"),
    "extra key": (lambda d: d.update(extra=1), "payload keys are"),
    "nominal shorter than theta": (lambda d: d["nominal"].pop(), "nominal is not a list of 9 finite numbers"),
    "nominal not a number": (lambda d: d["nominal"].__setitem__(0, "1e3"), "nominal is not a list"),
    "theta not identifiers": (lambda d: d["theta"].__setitem__(0, "m link1"), "theta is not a list"),
    "M row missing": (lambda d: d["M"]["terms"][0][1].pop(), "M: term 'm_link1' is not a 2x2 array"),
    "wrong exponent count": (lambda d: d["M"]["terms"][0][1][0][0]["t"][0][0].append(0), "M: term 'm_link1'"),
    "coefficient not an integer": (lambda d: d["M"]["terms"][0][1][0][0]["t"][0].__setitem__(1, "1/2"), "M: term"),
    "zero denominator": (lambda d: d["M"]["terms"][0][1][0][0]["t"][0].__setitem__(2, "0"), "M: term"),
    "negative power": (lambda d: d["M"].__setitem__("power", -1), "M: power -1"),
    "dM count": (lambda d: d["dM"].pop(), "dM is not a list of 2 quantities"),
    "duplicate term": (lambda d: d["F"]["terms"].append(d["F"]["terms"][0]), "F: a term name appears twice"),
}


@pytest.mark.parametrize("case", list(SCHEMA_VIOLATIONS))
def test_schema_violations_with_a_matching_hash_are_rejected(cdir, case):
    fresh, _ = derive_recorded()
    path = entry_path(cdir)
    fn, reason = SCHEMA_VIOLATIONS[case]
    path.write_bytes(_payload_edit(fn)(path.read_bytes()))
    dyn, w = derive_recorded()
    assert len(w) == 1 and str(path) in w[0] and reason in w[0], w
    assert not dyn.timings.get("cached")
    same_model(dyn, fresh)


def test_location_that_is_a_file_is_reported_once(tmp_path, monkeypatch):
    loc = tmp_path / "not-a-dir"
    loc.write_text("x")
    monkeypatch.setenv("HAPTICGEN_CACHE_DIR", str(loc))
    monkeypatch.setattr(cache, "_reported_locations", set())
    messages = []
    for device in [DEVICE, "hapkit", DEVICE]:
        dyn, w = derive_recorded(device)
        assert not dyn.timings.get("cached")
        messages += w
    assert len(messages) == 1 and str(loc) in messages[0] and "not a directory" in messages[0]
    assert loc.read_text() == "x"


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes into read-only directories")
def test_read_only_location_is_reported_once(cdir):
    cdir.mkdir()
    cdir.chmod(0o555)
    try:
        messages = derive_recorded()[1] + derive_recorded("hapkit")[1]
    finally:
        cdir.chmod(0o755)
    assert len(messages) == 1 and str(cdir) in messages[0]
    assert list(cdir.iterdir()) == []


def test_failing_write_is_reported_once_and_leaves_no_temporary_file(cdir, monkeypatch):
    def full(*args):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(cache.os, "replace", full)
    messages = derive_recorded()[1] + derive_recorded("hapkit")[1]
    assert len(messages) == 1 and "No space left on device" in messages[0] and str(cdir) in messages[0]
    assert list(cdir.iterdir()) == []


def test_missing_location_is_created(cdir):
    nested = cdir / "a" / "b"
    os.environ["HAPTICGEN_CACHE_DIR"] = str(nested)  # restored by the fixture's monkeypatch
    assert derive_recorded()[1] == []
    assert derive_recorded()[0].timings.get("cached")


@pytest.mark.parametrize("name", ["a/b", "../up", "x" * 300, ".hidden"])
def test_awkward_device_names_give_one_safe_entry(cdir, tmp_path, name):
    spec = (open(hapticgen.__path__[0] + f"/devices/{DEVICE}.yaml").read())
    spec = re.sub(r"(?m)^name:.*$", f"name: {json.dumps(name)}", spec)
    (tmp_path / "dev.yaml").write_text(spec)
    assert hapticgen.load_device(tmp_path / "dev.yaml").name == name
    assert derive_recorded(tmp_path / "dev.yaml")[1] == []
    (entry,) = os.listdir(cdir)
    assert entry.endswith(".entry") and len(entry.encode()) < 255 and not entry.startswith(".")
    assert derive_recorded(tmp_path / "dev.yaml")[0].timings.get("cached")
