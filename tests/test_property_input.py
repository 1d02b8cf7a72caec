"""Issue 16, Checks: random mutations of the built-in device files never crash the loader.

Property-based (hypothesis): each built-in YAML file (``hapticgen/devices/*.yaml``) is read with
``yaml.safe_load`` and mutated at random (keys deleted, renamed with a typo or added, values replaced by
another type, numbers replaced by expression text, lists truncated, shuffled or duplicated, values nested
deeper), dumped back with ``yaml.safe_dump`` and loaded by the CLI's entry point
(:func:`hapticgen.device.load_device` on a file path); the raw text is mutated too (bytes flipped,
truncated, YAML tags and other syntax inserted), and random bytes, latin-1 text and mutated URDFs are fed
the same way.  The property, for every input:

- the loader returns a :class:`~hapticgen.device.model.Device` or raises
  :class:`~hapticgen.errors.DeviceError` whose message names the file and lists at least one problem;
  any other exception fails;
- one load takes less than :data:`SOFT_LIMIT` seconds (a load still running after :data:`HARD_LIMIT`
  seconds is interrupted and fails);
- the load writes no file (inside the test's directory or anywhere else), starts no process and compiles no
  text (an audit hook records every write, removal, rename, process start and ``eval`` of a string while the
  loader runs).

The safe expression parser and the value conversions behind every key (``exact``, ``real``) get properties of
their own, cheaper per example.  The dynamics are never derived here (too slow): the loader only.  The default
run keeps its examples (``max_examples``) within about 16 s of test time; the ``slow`` variants run ten times
as many (about 2 minutes).  Runs are reproducible
(``derandomize=True``) and keep no example database (``database=None``).

Loader bugs found by these tests that live in files owned elsewhere are listed in :data:`KNOWN_BUGS`: each has
a minimal reproducer, run below as a strict ``xfail`` (it starts failing, and must be removed from the list,
the day the bug is fixed), and a signature (exception type and innermost frame) with which the property tests
accept it meanwhile, so that they keep looking for other bugs.  A fixed bug moves to :data:`FIXED_BUGS`, where
its reproducer is a regression test of the DeviceError's message.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import itertools
import math
import os
import pathlib
import random
import re
import shutil
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable

import pytest
import sympy as sp
import yaml
from hypothesis import HealthCheck, currently_in_test_context, event, given, settings
from hypothesis import strategies as st

import hapticgen
from hapticgen.device import Device, load_device
from hapticgen.device.expression import MAX_POWER_BITS, ExpressionError, parse_expression
from hapticgen.device.values import exact, real
from hapticgen.errors import DeviceError

DEVICES = pathlib.Path(hapticgen.__path__[0]) / "devices"
#: The built-in device files: name -> text.
BUILTIN = {p.stem: p.read_text(encoding="utf-8") for p in sorted(DEVICES.glob("*.yaml"))}
#: The same, read with ``yaml.safe_load``: name -> tree (never modified: mutations work on deep copies).
TREES = {name: yaml.safe_load(text) for name, text in BUILTIN.items()}
NAMES = sorted(BUILTIN)

#: Longest accepted load, in seconds (a load takes 10 to 50 ms).
SOFT_LIMIT = 5.0
#: A load still running after this many seconds is interrupted (SIGALRM) and fails.
HARD_LIMIT = 20.0

#: Examples per property in the default run (the whole file: about 16 s) and, times SLOW_FACTOR, in the ``slow`` run.
EXAMPLES = {"tree": 150, "text": 150, "bytes": 60, "urdf": 100, "expression": 200, "values": 200}
SLOW_FACTOR = 10


def _settings(max_examples: int) -> settings:
    """The hypothesis settings of every property here.

    Parameters
    ----------
    max_examples : int
        Examples to run.

    Returns
    -------
    hypothesis.settings
        Reproducible (``derandomize``), without an example database and without hypothesis's deadline (each
        load is timed by :func:`check_load` instead).
    """
    return settings(max_examples=max_examples, derandomize=True, database=None, deadline=None, print_blob=False,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def budget(kind: str, slow: bool = False) -> settings:
    """The settings of property ``kind`` (a key of :data:`EXAMPLES`), ten times longer when ``slow``."""
    return _settings(EXAMPLES[kind] * (SLOW_FACTOR if slow else 1))


# --- the known loader bugs ----------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class KnownBug:
    """A loader bug found by these tests, not fixed yet, with its reproducer and signature.

    Attributes
    ----------
    name : str
        Short identifier (the reproducer's test id).
    reason : str
        What goes wrong and where (the ``xfail`` reason).
    files : dict
        The reproducer: file name -> bytes, written into an empty directory; ``device.yaml`` (or
        ``device.urdf``) is loaded.
    exc_types : tuple of type
        Exception types of the signature (empty: no signature, the property tests do not meet the bug).
    frame : str
        ``"<file fragment>:<function>"`` of the innermost frame of hapticgen or PyYAML in the traceback.
    setup : callable, optional
        Called with the directory after the files are written (e.g. to create a FIFO).
    limit : float
        Time limit of the reproducer's load, in seconds.
    slow : bool
        The reproducer takes seconds: it runs in the ``slow`` set only.
    """

    name: str
    reason: str
    files: dict
    exc_types: tuple = ()
    frame: str = ""
    setup: Callable | None = None
    limit: float = SOFT_LIMIT
    slow: bool = False

    def matches(self, exc: BaseException) -> bool:
        """Whether ``exc`` (raised by the loader) is this bug."""
        if not self.exc_types or not isinstance(exc, self.exc_types):
            return False
        fragment, _, function = self.frame.partition(":")
        frame = innermost_frame(exc)
        return frame is not None and fragment in frame.filename.replace(os.sep, "/") and \
            (not function or frame.name == function)


def innermost_frame(exc: BaseException) -> traceback.FrameSummary | None:
    """The innermost frame of ``exc``'s traceback in hapticgen or PyYAML (``None`` if there is none).

    Parameters
    ----------
    exc : BaseException
        An exception raised by the loader.

    Returns
    -------
    traceback.FrameSummary or None
    """
    frames = [f for f in traceback.extract_tb(exc.__traceback__)
              if re.search(r"[/\\](hapticgen|yaml)[/\\]", f.filename)]
    return frames[-1] if frames else None


def _make_fifo(directory: pathlib.Path) -> None:
    """A FIFO ``pipe.urdf`` in ``directory`` that nobody writes to (opening it for reading blocks)."""
    os.mkfifo(directory / "pipe.urdf")


def _fixed_chain(n: int) -> bytes:
    """A YAML device of ``n`` fixed joints in a chain (``links`` and ``joints``)."""
    links = "".join(f"  - {{name: l{i}}}\n" for i in range(n + 1))
    joints = "".join(f"  - {{name: j{i}, type: fixed, parent: l{i - 1}, child: l{i}}}\n" for i in range(1, n + 1))
    return f"links:\n{links}joints:\n{joints}".encode()


def _laughs(levels: int) -> bytes:
    """A "billion laughs" YAML file: ``name:`` an alias of 9**levels strings, in 9 * levels aliases."""
    lines = ['l0: &l0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, levels)]
    return ("\n".join(lines) + f"\nname: *l{levels - 1}\n").encode()


_URDF_1R = (b'<robot name="r"><link name="base"/><link name="l1"><inertial><mass value="1"/>'
            b'<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
            b'<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
            b"</joint></robot>")
_HAPKIT = BUILTIN["hapkit"].encode()
_PANTOGRAPH = BUILTIN["pantograph"].encode()

KNOWN_BUGS: list = []      # none open: every bug found so far is fixed (FIXED_BUGS)


def known_bug(exc: BaseException) -> KnownBug | None:
    """The entry of :data:`KNOWN_BUGS` that ``exc`` is, or ``None``."""
    return next((bug for bug in KNOWN_BUGS if bug.matches(exc)), None)


@dataclasses.dataclass(frozen=True)
class FixedBug:
    """A loader bug these tests found, fixed since: its reproducer, now a regression test.

    Attributes
    ----------
    name : str
        Short identifier (the test id).
    reason : str
        What went wrong, and where, before the fix.
    files : dict
        The reproducer: file name -> bytes, written into an empty directory; ``device.yaml`` (or
        ``device.urdf``) is loaded.
    message : tuple of str
        Fragments of the DeviceError's message (the element or key, what was expected and found).
    setup : callable, optional
        Called with the directory after the files are written (e.g. to create a FIFO).
    limit : float
        Time limit of the load, in seconds.
    slow : bool
        The reproducer takes a second or more: it runs in the ``slow`` set only.
    """

    name: str
    reason: str
    files: dict
    message: tuple
    setup: Callable | None = None
    limit: float = SOFT_LIMIT
    slow: bool = False


FIXED_BUGS = [
    FixedBug("huge-int-message",
             "values.exact formats an integer beyond 1e300 with f'{value:.3g}', which converts it to a float: "
             "an integer literal of 309 digits or more (`mass: 1000...0`) raises OverflowError instead of the "
             "message",
             {"device.yaml": _HAPKIT.replace(b"mass: 0.08", b"mass: 1" + b"0" * 400)},
             message=("links.paddle.mass: expected a number of magnitude at most 1e300, found 1.000e+400",)),
    FixedBug("unhashable-axis",
             "yamlfile._axes tests `a not in AXIS_NAMES` for each entry of task.axes / loops[i].axes: a list or "
             "mapping entry raises TypeError: unhashable type",
             {"device.yaml": _HAPKIT.replace(b"axes: [x]", b"axes: [[x]]")},
             message=("task.axes: unknown axis list ['x'] (expected x, y or z)",)),
    FixedBug("billion-laughs",
             "a 500-byte YAML file with nested aliases (9**7 strings) costs 1.7 s and 9**8 about 7 s: schema.kind_of "
             "and values._shown build the full repr() of a found value before shortening it (9**9: minutes and "
             "gigabytes); use a bounded repr (reprlib) or refuse aliases",
             {"device.yaml": _laughs(7)}, limit=0.5,
             message=("not valid YAML: more than 100000 values (each alias counted as the values it stands for)",
                      "line 6, column 5")),
    FixedBug("yaml-constructor-value-error",
             "yamlfile.parse_yaml catches only yaml.YAMLError around yaml.safe_load, but PyYAML's SafeConstructor "
             "raises ValueError for a date that does not exist (a plain `2001-02-30`, no tag needed), an integer "
             "literal of more than 4300 digits (Python's int/str limit) and `!!int abc`, `!!float abc`, "
             "`!!timestamp 2001-99-99`: the ValueError escapes without the file",
             {"device.yaml": _HAPKIT.replace(b"name: hapkit", b"name: hapkit\nrevision: 2001-02-30")},
             message=("unknown top-level key 'revision'",)),
    FixedBug("yaml-constructor-other-errors",
             "as yaml-constructor-value-error: `!!bool abc` raises KeyError, `!!timestamp abc` AttributeError, "
             "`!!int ''` and `!!float _` IndexError in PyYAML's SafeConstructor, outside yaml.YAMLError",
             {"device.yaml": _HAPKIT.replace(b"name: hapkit", b"name: !!bool abc")},
             message=("not valid YAML: cannot read 'abc' as a boolean (true or false) (tag '!!bool')",
                      "line 1, column 7")),
    FixedBug("yaml-recursion",
             "yaml.safe_load raises RecursionError on deeply nested flow collections (about 500 `[`); "
             "parse_yaml does not catch it",
             {"device.yaml": _HAPKIT.replace(b"name: hapkit", b"name: " + b"[" * 600 + b"]" * 600)},
             message=("not valid YAML: lists and mappings nested more than 50 deep", "line 1, column 56")),
    FixedBug("undecodable-yaml",
             "yamlfile.load_yaml opens the file as UTF-8 without handling UnicodeDecodeError: a latin-1 or "
             "binary file gives a traceback without the file name (issue 16, point 9)",
             {"device.yaml": _HAPKIT.replace(b"Illustrative values.", b"Valeurs illustratives \xe9t\xe9.")},
             message=("cannot read the file: not UTF-8 text (byte 0xe9 at offset 175, line 4)",)),
    FixedBug("undecodable-wrapped-urdf",
             "yamlfile.parse_yaml reads the wrapped URDF as UTF-8 and catches only OSError: a latin-1 URDF "
             "gives UnicodeDecodeError",
             {"device.yaml": b"name: arm\nurdf: arm.urdf\n", "arm.urdf": _URDF_1R.replace(b'"r"', b'"r\xe9"')},
             message=("urdf: cannot read '", "arm.urdf': not UTF-8 text (byte 0xe9 at offset 14, line 1)")),
    FixedBug("undecodable-urdf",
             "urdf.load_urdf opens the file as UTF-8 without handling UnicodeDecodeError",
             {"device.urdf": _URDF_1R.replace(b'"r"', b'"r\xe9"')},
             message=("cannot read the file: not UTF-8 text (byte 0xe9 at offset 14, line 1)",)),
    FixedBug("urdf-path-null-byte",
             "yamlfile.parse_yaml passes the `urdf:` text to open(), which raises ValueError('embedded null byte') "
             "for a name with NUL; only OSError is caught",
             {"device.yaml": b'name: arm\nurdf: "arm\\0.urdf"\n'},
             message=("urdf: cannot read '", "arm\\x00.urdf': the file name contains a NUL character")),
    FixedBug("urdf-fifo-blocks",
             "yamlfile.parse_yaml opens whatever `urdf:` names and reads it to the end: a FIFO blocks forever, "
             "`/dev/zero` or `/dev/urandom` exhausts the memory (no regular-file check, no size bound)",
             {"device.yaml": b"name: arm\nurdf: pipe.urdf\n"}, setup=_make_fifo, limit=0.5,
             message=("urdf: cannot read '", "pipe.urdf': not a regular file (a FIFO (named pipe))")),
    FixedBug("complex-at-nominal",
             "an expression that is not real at the parameters' nominal values (`sqrt(a - 1)`, `1/(a - 0.15)` with "
             "a = 0.15) is accepted by values.exact; for a closed chain check_loops_close then fails in "
             "numeric._T / TreeFK._vec with TypeError: Cannot convert complex to float (an open chain loads "
             "with the complex geometry); the loader should evaluate every expression at the nominal values "
             "(and report where it is not finite and real)",
             {"device.yaml": _PANTOGRAPH.replace(b"xyz: [a, 0, 0]", b'xyz: ["sqrt(a - 1)", 0, 0]', 1)},
             message=("joint 'q2'.xyz[0]: expected a finite real number at the parameters' nominal values (a = 0.15), "
                      "found 'sqrt(a - 1)', which is 0.921954445729289*I there (not real)",)),
    FixedBug("overflow-at-nominal",
             "as complex-at-nominal, for a value beyond the range of a double at the nominal values: "
             "`xyz: [\"a*1e300*1e300\", 0, 0]` in the pantograph makes check_loops_close's Newton iteration "
             "(numeric.solve_passive) fail with numpy.linalg.LinAlgError: SVD did not converge (an open chain, or a "
             "mass `a*1e300*1e300`, loads with the value)",
             {"device.yaml": _PANTOGRAPH.replace(b"xyz: [a, 0, 0]", b'xyz: ["a*1e300*1e300", 0, 0]', 1)},
             message=("joint 'q2'.xyz[0]: expected a finite real number at the parameters' nominal values (a = 0.15), "
                      "found 'a*1e300*1e300', which is 1.50000000000000e+599 there (beyond the range of a double",)),
    FixedBug("long-chain-recursion",
             "assemble.tree_order visits the tree recursively: a chain of about 1000 joints (URDF or YAML) raises "
             "RecursionError instead of a DeviceError (or a load); loading also costs 3 to 6 ms per joint, so such a "
             "file takes seconds",
             {"device.yaml": _fixed_chain(1000)},
             limit=60.0, slow=True,
             message=("the device has no movable joint",)),
]


# --- the property ---------------------------------------------------------------------------------------------

class LoadTimeout(BaseException):
    """Raised by SIGALRM in a load that runs past its hard limit (a BaseException, so no handler swallows it)."""


@contextlib.contextmanager
def time_limit(seconds: float):
    """Interrupt the block with :class:`LoadTimeout` after ``seconds`` (where SIGALRM exists, on the main thread).

    Parameters
    ----------
    seconds : float
        The limit.
    """
    usable = hasattr(signal, "setitimer") and threading_is_main()
    if not usable:
        yield
        return

    def _raise(signum, frame):
        raise LoadTimeout(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, _raise)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def threading_is_main() -> bool:
    """Whether this is the main thread (the only one that receives signals)."""
    return threading.current_thread() is threading.main_thread()


#: Audit events that change the file system, start a process or open a connection (any of them is a failure).
_FORBIDDEN = frozenset({
    "os.remove", "os.rename", "os.rmdir", "os.mkdir", "os.symlink", "os.link", "os.truncate", "os.chmod",
    "os.chown", "os.utime", "shutil.rmtree", "shutil.copyfile", "shutil.move", "os.mkfifo", "os.mknod",
    "os.system", "subprocess.Popen", "os.exec", "os.posix_spawn", "os.spawn", "os.fork", "os.forkpty",
    "pty.spawn", "os.startfile", "socket.connect", "urllib.Request",
})
_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC


class AuditTrail:
    """Records what the code under :meth:`watch` writes or starts, through a process-wide audit hook.

    The hook (:func:`sys.addaudithook`, which cannot be removed) is installed on first use and does nothing
    outside :meth:`watch`.  It records every file opened for writing (Python's bytecode cache, ``__pycache__``,
    excepted), every change of the file system, process start and connection, and every compilation of
    text that is not a module's source (``eval``/``exec`` of a string, as ``sympy.sympify`` does).
    """

    _installed = False
    _current: list | None = None

    @classmethod
    def _hook(cls, name: str, args: tuple) -> None:
        actions = cls._current
        if actions is None:
            return
        if name == "open":
            path, mode, flags = (tuple(args) + (None, None, None))[:3]
            writing = (any(c in mode for c in "wax+") if isinstance(mode, str)
                       else isinstance(flags, int) and bool(flags & _WRITE_FLAGS))
            if writing and isinstance(path, (str, bytes, os.PathLike)) and "__pycache__" not in os.fsdecode(path):
                actions.append(f"open({os.fsdecode(path)!r}, {mode or flags!r})")
        elif name == "compile" and len(args) > 1 and not str(args[1]).endswith(".py"):
            # eval/exec of text (sympify does that), as opposed to importing a module's source
            actions.append(f"compile({str(args[0])[:80]!r}, {args[1]!r})")
        elif name in _FORBIDDEN:
            actions.append(f"{name}{args!r}")

    @classmethod
    @contextlib.contextmanager
    def watch(cls):
        """Collect the actions of the block in the yielded list."""
        if not cls._installed:
            sys.addaudithook(cls._hook)
            cls._installed = True
        actions: list = []
        cls._current = actions
        try:
            yield actions
        finally:
            cls._current = None


def check_load(path: pathlib.Path, tolerate: bool = True, limit: float = SOFT_LIMIT, also: tuple = ()) -> str:
    """Load ``path`` as the CLI does and assert the loader's contract.

    Parameters
    ----------
    path : pathlib.Path
        A ``.yaml`` or ``.urdf`` file.
    tolerate : bool
        Accept the exceptions of :data:`KNOWN_BUGS` (reported as a hypothesis event) instead of failing.
    limit : float
        Longest accepted load, in seconds.
    also : tuple of pathlib.Path
        Other files a DeviceError may be raised for: a URDF wrapped by ``path``, whose XML errors are reported
        against the URDF alone (``docs/device-format.md``: problems found in a wrapped URDF name the URDF).

    Returns
    -------
    str
        ``"loaded"``, ``"DeviceError"`` or ``"known bug <name>"``.

    Raises
    ------
    AssertionError
        The contract is broken: another exception (chained), a DeviceError that does not name the file or
        lists no problem, a slow load, a write or a process start.
    """
    result: object = None
    start = time.perf_counter()
    with AuditTrail.watch() as actions:
        try:
            with time_limit(2 * limit if limit < SOFT_LIMIT else max(HARD_LIMIT, 2 * limit)):
                result = load_device(str(path))
        except DeviceError as exc:
            result = exc
        except LoadTimeout as exc:
            raise AssertionError(f"loading {path.name} did not end: {exc}") from None
        except Exception as exc:
            bug = known_bug(exc) if tolerate else None
            if bug is None:
                frame = innermost_frame(exc)
                where = f" at {frame.filename}:{frame.lineno} in {frame.name}" if frame else ""
                # a RecursionError's thousand frames are left out (pytest takes seconds to print them)
                raise AssertionError(f"the loader raised {type(exc).__name__} (not a DeviceError) for "
                                     f"{path.name}{where}: {exc}") from (None if isinstance(exc, RecursionError)
                                                                        else exc)
            result = bug
    elapsed = time.perf_counter() - start
    assert not actions, f"loading {path.name} wrote or started: {actions}"
    assert elapsed < limit, f"loading {path.name} took {elapsed:.2f} s (at most {limit} s)"
    if isinstance(result, KnownBug):
        return f"known bug {result.name}"
    if isinstance(result, DeviceError):
        msg = str(result)
        assert result.problems and all(isinstance(p, str) and p.strip() for p in result.problems), msg
        sources = [str(p) for p in (path, *also)]
        assert result.source in sources and msg.startswith(f"{result.source}: "), msg
        return "DeviceError"
    assert isinstance(result, Device), f"the loader returned {type(result).__name__}"
    return "loaded"


_SCRATCH = itertools.count()


@contextlib.contextmanager
def scratch(root: pathlib.Path, files: dict):
    """A fresh directory under ``root`` holding ``files`` (name -> bytes), removed afterwards.

    Parameters
    ----------
    root : pathlib.Path
        The test's temporary directory.
    files : dict
        File name -> content.

    Yields
    ------
    pathlib.Path
        The directory.
    """
    directory = root / f"case{next(_SCRATCH)}"
    directory.mkdir()
    try:
        for name, data in files.items():
            (directory / name).write_bytes(data)
        yield directory
    finally:
        shutil.rmtree(directory, ignore_errors=True)


def check_files(root: pathlib.Path, files: dict, load: str = "device.yaml", tolerate: bool = True) -> str:
    """Write ``files`` into a fresh directory and check the load of ``load`` (see :func:`check_load`).

    Parameters
    ----------
    root : pathlib.Path
        Where the fresh directory is made.
    files : dict
        File name -> bytes; a ``.urdf`` among them may be named by a DeviceError of the YAML file that wraps it.
    load : str
        The file loaded.
    tolerate : bool
        Accept :data:`KNOWN_BUGS`.

    Returns
    -------
    str
        The outcome, also recorded as a hypothesis event (``--hypothesis-show-statistics`` shows them).
    """
    with scratch(root, files) as directory:
        wrapped = tuple(directory / name for name in files if name.endswith(".urdf") and name != load)
        outcome = check_load(directory / load, tolerate=tolerate, also=wrapped)
    if currently_in_test_context():
        event(outcome)
    return outcome


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """One temporary directory for every example of the module (each example works in a fresh subdirectory)."""
    for name in NAMES:          # warm up: imports and sympy's caches, so that the first example is not slower
        load_device(name)
    return tmp_path_factory.mktemp("property_input")


# --- strategies: values ----------------------------------------------------------------------------------------

SPECIAL_FLOATS = [math.nan, math.inf, -math.inf, -0.0, 0.0, 5e-324, -5e-324, 1.7976931348623157e308, 1e300,
                  -1e-300, 2.0**53 + 1]
SPECIAL_INTS = [0, -1, 1, 2**31, 2**63, -(2**64), 10**300, 10**300 + 1, 10**301, -(10**400), 10**4000]
SPECIAL_STRINGS = ["1e400", "-1e400", "1e-400", "1e-99999999", "nan", "NaN", ".nan", "-nan", "inf", "-inf", ".inf",
                   "Infinity", "oo", "-oo", "zoo", "I", "E", "e", "-0.0", "0.0", "", " ", "\t", "0x10", "1_000",
                   "1,5", "pi", "-pi/2", "a", "b", "q1", "x", "base", "link1", "revolute", "fixed", "prismatic",
                   "continuous", "__import__('os').system('true')", "open('x','w')", "lambda: 1", "10**10**10",
                   "9^9^9^9", "(10**100)**100", "2**(10**6)", "1/0", "0**-1", "sqrt(-1)", "atan2(0, 0)", "tan(pi/2)",
                   "exp(1)", "a.b", "a[0]", "~", "null", "true", "yes", "!!python/object", "*/", "\u00e9", "\x00",
                   "\u202e", "\ufeff", "\U0001F600", "\u0663", "\uff13"]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.sampled_from(SPECIAL_INTS),
    st.floats(), st.sampled_from(SPECIAL_FLOATS),
    st.text(max_size=20), st.sampled_from(SPECIAL_STRINGS),
)

#: Every key of the format (to add valid keys with wrong values) and some names of the built-in files.
SCHEMA_KEYS = sorted({
    "name", "description", "gravity", "parameters", "urdf", "dh", "mdh", "base", "links", "joints", "loops",
    "actuated", "assembly", "task", "workspace", "hand", "mass", "com", "com_rpy", "inertia", "type", "parent",
    "child", "xyz", "rpy", "axis", "damping", "friction", "limits", "joint", "a", "alpha", "d", "theta", "link",
    "b", "point", "axes", "stiffness", "mass_min", "mass_max", "nominal", "min", "max", "x", "y", "z", "q1", "q2",
    "q3", "q4", "q5", "q6", "mimic", "multiplier", "offset",
})
keys = st.one_of(st.sampled_from(SCHEMA_KEYS), st.text(max_size=10), st.integers(-5, 5), st.none(), st.booleans(),
                 st.floats(allow_nan=False))


def _containers(children: st.SearchStrategy) -> st.SearchStrategy:
    """Lists and mappings of ``children`` (for :func:`st.recursive`)."""
    return st.lists(children, max_size=5) | st.dictionaries(keys, children, max_size=4)


#: A replacement value: a scalar of any type, or small lists and mappings of them.
values = st.recursive(scalars, _containers, max_leaves=8)

# --- strategies: expression text ------------------------------------------------------------------------------

#: Tokens of random expression text: digits, letters, names, operators, parentheses, ``__``, quotes, ``**``.
SOUP = (list("0123456789") + [".", "e", "E", "e-", "a", "b", "x", "q", "pi", "sin", "cos", "tan", "sqrt", "abs",
                              "atan2", "exp", "nan", "oo", "inf", "I", "j", "_", "__", "'", '"', "+", "-", "*", "/",
                              "**", "^", "(", ")", "((", "))", ",", " ", "\t", "[", "]", "{", "}", ":", "=", "!",
                              "#", "%", "&", "|", "~", "<", ">", "@", "\\", "$", ";", "\n", "lambda", "import",
                              "os", "1e400", "10**10**10", "\u0663", "\u00e9"])
soup = st.lists(st.sampled_from(SOUP), max_size=40).map("".join)
char_soup = st.text(alphabet="0123456789.eE+-*/^() ,ab_'\"pi", max_size=250)

NUMERALS = st.one_of(
    st.integers(0, 10**6).map(str),
    st.sampled_from(["0", "0.0", ".5", "5.", "1e-6", "2.5E+3", "1e300", "1e-300", "1e301", "1e-301", "1e400", "0.15",
                     "9.81", "00", "1e0", "0e0", "2", "10", "100", "1000"]),
    st.floats(0, 1e10, allow_nan=False).map(repr),
)
ATOMS = st.one_of(NUMERALS, st.sampled_from(["pi", "a", "b", "x", "q1", "e", "E", "nan", "oo", "inf", "I",
                                             "__import__", "sin"]))


def _operations(inner: st.SearchStrategy) -> st.SearchStrategy:
    """Expressions built of ``inner`` with the operators, signs, parentheses and (some unknown) functions."""
    return st.one_of(
        st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**", "^", " ** ", "*-"]), inner).map("".join),
        st.tuples(st.sampled_from(["-", "+", "--"]), inner).map("".join),
        inner.map(lambda s: f"({s})"),
        st.tuples(st.sampled_from(["sqrt", "sin", "cos", "tan", "abs", "exp", "log"]), inner)
        .map(lambda t: f"{t[0]}({t[1]})"),
        st.tuples(inner, inner).map(lambda t: f"atan2({t[0]}, {t[1]})"),
    )


#: Well-formed (mostly) expressions over numbers, pi, the pantograph's parameters a and b and a few other names.
grammar = st.recursive(ATOMS, _operations, max_leaves=12)
#: Numerals near the limits: their products and quotients reach thousands of digits within the node limit.
BIG = st.sampled_from(["1e300", "9e299", "1e299", "5e300", "2**99", "1e-300", "1e150"])
#: Long flat chains (``1e300*1e300*...``, ``a-1e-300/...``) within the 200 characters: large intermediate
#: numbers, the node limit.
chains = st.tuples(ATOMS, st.lists(st.tuples(st.sampled_from(["*", "*", "*", "*", "/", "+", "-"]),
                                             st.one_of(BIG, BIG, BIG, ATOMS)), max_size=33)) \
    .map(lambda t: t[0] + "".join(op + atom for op, atom in t[1]))
#: Products of numerals near the limit: up to 10**9900 within the 200 characters.
products = st.lists(st.sampled_from(["*1e300", "*9e299", "/1e-300", "*1e299", "*1e300", "*a"]),
                    max_size=33).map(lambda xs: "1" + "".join(xs))
#: Any expression text.
expressions = st.one_of(grammar, chains, products, soup, char_soup)

# --- strategies: tree mutations --------------------------------------------------------------------------------


def paths(node: object, prefix: tuple = ()) -> list:
    """Every path (tuple of keys and indices) of a YAML tree, the root's ``()`` first.

    Parameters
    ----------
    node : object
        The tree (mappings, lists and scalars).
    prefix : tuple
        The path of ``node``.

    Returns
    -------
    list of tuple
    """
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += paths(v, prefix + (i,))
    return out


def get(tree: object, path: tuple) -> object:
    """The node of ``tree`` at ``path``."""
    for k in path:
        tree = tree[k]
    return tree


def put(tree: object, path: tuple, value: object) -> object:
    """Set the node at ``path`` to ``value``; returns the tree (``value`` itself for the root)."""
    if not path:
        return value
    get(tree, path[:-1])[path[-1]] = value
    return tree


TYPO_CHARS = "abcdefghijklmnopqrstuvwxyz_0123456789 -.\u00e9"


@st.composite
def typos(draw, word: str) -> str:
    """``word`` with one typing error: a character dropped, doubled, swapped, inserted, replaced or re-cased.

    Parameters
    ----------
    draw : callable
        Hypothesis's draw.
    word : str
        The correct spelling.

    Returns
    -------
    str
    """
    kinds = ["insert", "case"] + (["drop", "double", "replace"] if word else []) + (["swap"] if len(word) > 1 else [])
    kind = draw(st.sampled_from(kinds))
    if kind == "case":
        return word.swapcase() if word.lower() != word.upper() else word + "_"
    i = draw(st.integers(0, max(len(word) - 1, 0)))
    if kind == "drop":
        return word[:i] + word[i + 1:]
    if kind == "double":
        return word[:i] + word[i] + word[i:]
    if kind == "swap":
        i = min(i, len(word) - 2)
        return word[:i] + word[i + 1] + word[i] + word[i + 2:]
    c = draw(st.sampled_from(TYPO_CHARS))
    if kind == "insert":
        i = draw(st.integers(0, len(word)))
        return word[:i] + c + word[i:]
    return word[:i] + c + word[i + 1:]


def _is_number(node: object) -> bool:
    """A number, or a string the format reads as one (a literal or an expression)."""
    if isinstance(node, bool):
        return False
    return isinstance(node, (int, float)) or (isinstance(node, str) and bool(re.fullmatch(r"[-+*/^().\w ]+", node)))


@st.composite
def mutate_once(draw, tree: object) -> tuple:
    """One random mutation of ``tree`` (modified in place where possible).

    Parameters
    ----------
    draw : callable
        Hypothesis's draw.
    tree : object
        The (already copied) tree.

    Returns
    -------
    tuple
        ``(tree, description)``: the mutated tree (a new object when the root was replaced) and what was done.
    """
    every = paths(tree)
    path = every[draw(st.integers(0, len(every) - 1))]
    node = get(tree, path)
    parent = get(tree, path[:-1]) if path else None
    kinds = ["replace", "nest"]
    if path:
        kinds.append("delete")
    if isinstance(parent, dict):
        kinds.append("rename")
    if _is_number(node):
        kinds += ["expression", "expression"]
    if isinstance(node, str):
        kinds.append("typo")
    if isinstance(node, list):
        kinds.append("append")
        if node:
            kinds += ["truncate", "swap", "duplicate", "shuffle"]
            if len(node) <= 8:
                kinds.append("double")
    if isinstance(node, dict):
        kinds.append("add_key")
    kind = kinds[draw(st.integers(0, len(kinds) - 1))]
    what = f"{kind} at {list(path)}"
    if kind == "replace":
        tree = put(tree, path, draw(values))
    elif kind == "nest":
        shape = draw(st.sampled_from(["list", "dict", "list2", "same"]))
        inner = {"list": [node], "dict": {draw(keys): node}, "list2": [[node]],
                 "same": {path[-1] if path else "x": node}}[shape]
        tree = put(tree, path, inner)
    elif kind == "delete":
        del parent[path[-1]]
    elif kind == "rename":
        old = path[-1]
        new = draw(typos(old)) if isinstance(old, str) and draw(st.booleans()) else draw(keys)
        renamed = {(new if k == old else k): v for k, v in parent.items()}
        parent.clear()
        parent.update(renamed)
        what += f" -> {new!r}"
    elif kind == "expression":
        tree = put(tree, path, draw(expressions))
    elif kind == "typo":
        tree = put(tree, path, draw(typos(node)))
    elif kind == "append":
        node.append(node[draw(st.integers(0, len(node) - 1))] if node and draw(st.booleans()) else draw(values))
    elif kind == "truncate":
        del node[draw(st.integers(0, len(node) - 1)):]
    elif kind == "swap":
        i, j = draw(st.integers(0, len(node) - 1)), draw(st.integers(0, len(node) - 1))
        node[i], node[j] = node[j], node[i]
    elif kind == "duplicate":
        i = draw(st.integers(0, len(node) - 1))
        node.insert(i, copy.deepcopy(node[i]) if draw(st.booleans()) else node[i])   # a copy, or an alias
    elif kind == "shuffle":
        random.Random(draw(st.integers(0, 2**32))).shuffle(node)
    elif kind == "double":
        node.extend(copy.deepcopy(node))
    elif kind == "add_key":
        node[draw(keys)] = draw(values)
    return tree, what


@st.composite
def tree_mutations(draw) -> tuple:
    """A built-in device tree after one to four random mutations.

    Returns
    -------
    tuple
        ``(device name, mutated tree, descriptions of the mutations)``.
    """
    name = draw(st.sampled_from(NAMES))
    tree = copy.deepcopy(TREES[name])
    done = []
    for _ in range(draw(st.integers(1, 4))):
        tree, what = draw(mutate_once(tree))
        done.append(what)
    return name, tree, done


# --- strategies: raw text ---------------------------------------------------------------------------------------

#: YAML syntax inserted into the text: tags (Python ones among them), anchors and aliases, merge keys,
#: directives, indicators, dates, other numerals, control and non-ASCII characters, code.
SNIPPETS = ["!!python/object:os.system ", "!!python/object/apply:os.system ['true'] ", "!!python/name:os.system ",
            "!!python/module:os ", "!!python/tuple ", "!!binary ", "!!set ", "!!omap ", "!!pairs ", "!!timestamp ",
            "!!float ", "!!int ", "!!bool ", "!!str ", "!!map ", "!!seq ", "!!null ", "!!merge ", "!custom ",
            "!<tag:yaml.org,2002:python/object:os.system> ", "&a ", "*a ", "*undefined ", "<<: *a\n", "<<: ",
            "---\n", "...\n", "%YAML 1.1\n---\n", "%TAG ! tag:x,2000:\n---\n", "? ", "- ", ": ", "{", "}", "[", "]",
            ", ", '"', "'", "# ", "|\n", ">\n", "\t", "\n", "    ", "\r", "\x00", "\x07", "\x85", "\u2028", "\ufeff",
            "2001-02-30", "2001-12-14", "2001-12-14t21:59:43.10-05:00", "12:30:45", "0o17", "0x1F", "0b101", "1_000",
            ".NaN", "-.inf", "~", "yes", "off", "=", "1e400", "nan", "__import__('os').system('true')", "\u00e9",
            "\U0001F600"]


def _value_positions(data: bytes) -> list:
    """Offsets just before a value in the text (after ``: ``, ``[``, ``, `` or ``- ``)."""
    return [m.end() for m in re.finditer(rb": |\[|, |- ", data)] or [0]


@st.composite
def text_mutations(draw) -> bytes:
    """A built-in device file's text after one to four raw edits (bytes, lines, inserted YAML syntax)."""
    data = bytearray(BUILTIN[draw(st.sampled_from(NAMES))].encode())
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "set", "truncate", "insert", "tag", "tag", "cut", "line", "indent"]))
        n = len(data)
        if kind in ("flip", "set") and n:
            i = draw(st.integers(0, n - 1))
            data[i] = data[i] ^ (1 << draw(st.integers(0, 7))) if kind == "flip" else draw(st.integers(0, 127))
        elif kind == "truncate":
            del data[draw(st.integers(0, n)):]
        elif kind in ("insert", "tag"):
            i = draw(st.sampled_from(_value_positions(bytes(data)))) if kind == "tag" else draw(st.integers(0, n))
            data[i:i] = draw(st.sampled_from(SNIPPETS)).encode()
        elif kind == "cut" and n:
            i = draw(st.integers(0, n - 1))
            del data[i:i + draw(st.integers(1, 40))]
        elif kind in ("line", "indent"):
            lines = bytes(data).split(b"\n")
            i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            if kind == "indent":
                lines[i] = draw(st.sampled_from([b" ", b"  ", b"\t"])) + lines[i]
            else:
                op = draw(st.sampled_from(["duplicate", "swap", "delete"]))
                if op == "duplicate":
                    lines.insert(i, lines[j])
                elif op == "swap":
                    lines[i], lines[j] = lines[j], lines[i]
                else:
                    del lines[i]
            data = bytearray(b"\n".join(lines))
    return bytes(data)


LATIN1 = "\u00e9\u00e8\u00fc\u00df\u00b5\u00b0\u00b2\u00a0\u00ff\u00c0"


@st.composite
def latin1_files(draw) -> bytes:
    """A built-in file with accented letters (description, a comment or a name) written in latin-1."""
    text = BUILTIN[draw(st.sampled_from(NAMES))]
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(text)))
        text = text[:i] + draw(st.text(alphabet=LATIN1, min_size=1, max_size=3)) + text[i:]
    return text.encode("latin-1")


#: Bytes: random, random latin-1 text, latin-1 built-ins, built-ins in other encodings.
raw_files = st.one_of(
    st.binary(max_size=600),
    st.text(st.characters(max_codepoint=255), max_size=400).map(lambda s: s.encode("latin-1")),
    latin1_files(),
    st.tuples(st.sampled_from(NAMES), st.sampled_from(["utf-16", "utf-32", "utf-8-sig", "utf-16-be", "cp1252"]))
    .map(lambda t: BUILTIN[t[0]].encode(t[1])),
)

# --- strategies: URDF -------------------------------------------------------------------------------------------

URDF_2R = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="upper">
    <inertial><origin xyz="0.1 0 0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
  </link>
  <link name="fore">
    <inertial><origin xyz="0.08 0 0" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><dynamics damping="0.01" friction="0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="j2" type="continuous"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
</robot>
"""
#: The YAML file that wraps ``arm.urdf`` (a 2R arm with a task point in x-y).
WRAPPER = ("name: arm\nurdf: arm.urdf\ntask: {link: fore, point: [0.16, 0, 0], axes: [x, y]}\n"
           "workspace: {j1: [-1, 1], j2: [0.4, 2.6]}\nhand: {mass: [0.1, 0.1], damping: [2, 2], stiffness: [0, 0]}\n")
URDF_SNIPPETS = ['<mimic joint="j1"/>', '<link name="base"/>', '<joint name="j1" type="revolute"/>', "<robot>",
                 "</robot>", "<!-- ", " -->", '<!DOCTYPE r [<!ENTITY e "1e400">]>', "&e;", "&amp;", "&#0;", "<![CDATA[",
                 '<inertial><mass value="1"/></inertial>', '<origin xyz="1 2"/>', '<axis xyz="0 0 0"/>', "\x00",
                 '<xi:include href="/etc/passwd"/>']


@st.composite
def urdf_mutations(draw) -> tuple:
    """The 2R URDF after one to four edits: attribute values, elements, raw bytes; loaded directly or wrapped.

    Returns
    -------
    tuple
        ``(urdf bytes, wrapped)``: with ``wrapped``, the loader reads :data:`WRAPPER` that names the URDF.
    """
    text = URDF_2R
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["attribute", "attribute", "element", "snippet", "raw"]))
        if kind == "attribute":
            spans = [m.span(1) for m in re.finditer(r'="([^"]*)"', text)]
            a, b = draw(st.sampled_from(spans or [(0, 0)]))
            new = draw(st.one_of(expressions, st.sampled_from(SPECIAL_STRINGS), st.text(max_size=12)))
            if draw(st.booleans()):       # usually an attribute value that XML can carry
                new = new.replace("&", "&amp;").replace("<", "&lt;").replace('"', "&quot;")
            text = text[:a] + new + text[b:]
        elif kind == "element":
            spans = [m.span() for m in re.finditer(r"<(\w+)[^<>]*/>|<(\w+)[^<>]*>.*?</\2>", text, re.S)]
            a, b = draw(st.sampled_from(spans or [(0, 0)]))
            text = text[:a] + (text[a:b] * draw(st.integers(0, 2))) + text[b:]
        elif kind == "snippet":
            i = draw(st.integers(0, len(text)))
            text = text[:i] + draw(st.sampled_from(URDF_SNIPPETS)) + text[i:]
        else:
            i = draw(st.integers(0, len(text) - 1)) if text else 0
            text = text[:i] + draw(st.text(max_size=3)) + text[i + 1:]
    return text.encode("utf-8", "surrogatepass"), draw(st.booleans())


# --- the properties ---------------------------------------------------------------------------------------------

def _dump(tree: object) -> bytes:
    """``yaml.safe_dump`` of a mutated tree (key order kept: mixed key types cannot be sorted)."""
    return yaml.safe_dump(tree, sort_keys=False, allow_unicode=True).encode("utf-8", "surrogatepass")


def tree_property(workdir: pathlib.Path, case: tuple) -> None:
    """A mutated tree, dumped, loads or raises a DeviceError naming the file, quickly and without writing."""
    _, tree, _ = case
    check_files(workdir, {"device.yaml": _dump(tree)})


@budget("tree")
@given(case=tree_mutations())
def test_tree_mutations_load_or_raise_a_device_error(workdir, case):
    tree_property(workdir, case)


@pytest.mark.slow
@budget("tree", slow=True)
@given(case=tree_mutations())
def test_tree_mutations_load_or_raise_a_device_error_slow(workdir, case):
    tree_property(workdir, case)


@budget("text")
@given(data=text_mutations())
def test_text_mutations_load_or_raise_a_device_error(workdir, data):
    check_files(workdir, {"device.yaml": data})


@pytest.mark.slow
@budget("text", slow=True)
@given(data=text_mutations())
def test_text_mutations_load_or_raise_a_device_error_slow(workdir, data):
    check_files(workdir, {"device.yaml": data})


@budget("bytes")
@given(data=raw_files)
def test_bytes_and_latin1_load_or_raise_a_device_error(workdir, data):
    check_files(workdir, {"device.yaml": data})


@pytest.mark.slow
@budget("bytes", slow=True)
@given(data=raw_files)
def test_bytes_and_latin1_load_or_raise_a_device_error_slow(workdir, data):
    check_files(workdir, {"device.yaml": data})


def urdf_property(workdir: pathlib.Path, case: tuple) -> None:
    """A mutated URDF, read directly or through a wrapping YAML file, loads or raises a DeviceError."""
    data, wrapped = case
    if wrapped:
        check_files(workdir, {"device.yaml": WRAPPER.encode(), "arm.urdf": data})
    else:
        check_files(workdir, {"device.urdf": data}, load="device.urdf")


@budget("urdf")
@given(case=urdf_mutations())
def test_urdf_mutations_load_or_raise_a_device_error(workdir, case):
    urdf_property(workdir, case)


@pytest.mark.slow
@budget("urdf", slow=True)
@given(case=urdf_mutations())
def test_urdf_mutations_load_or_raise_a_device_error_slow(workdir, case):
    urdf_property(workdir, case)


def test_the_unmutated_inputs_load(workdir):
    """The starting points of the strategies are valid devices (so that mutations start from a load)."""
    for name in NAMES:
        assert check_files(workdir, {"device.yaml": BUILTIN[name].encode()}, tolerate=False) == "loaded"
    assert check_files(workdir, {"device.urdf": URDF_2R.encode()}, "device.urdf", tolerate=False) == "loaded"
    assert check_files(workdir, {"device.yaml": WRAPPER.encode(), "arm.urdf": URDF_2R.encode()},
                       tolerate=False) == "loaded"
    for name in NAMES:                    # the dump of an unmutated tree reads as the file does
        assert check_files(workdir, {"device.yaml": _dump(copy.deepcopy(TREES[name]))}, tolerate=False) == "loaded"


SYMBOLS = {"a": sp.Symbol("a", real=True), "b": sp.Symbol("b", real=True)}


def expression_property(text: str) -> None:
    """The safe parser returns a finite real expression in the declared names, or an ExpressionError."""
    start = time.perf_counter()
    with time_limit(HARD_LIMIT):
        try:
            expr = parse_expression(text, SYMBOLS)
        except ExpressionError as exc:
            assert str(exc)
            event("ExpressionError")
            return
        finally:
            elapsed = time.perf_counter() - start
            assert elapsed < 1.0, f"parsing {text!r} took {elapsed:.2f} s"
    event("parsed")
    assert isinstance(expr, sp.Expr) and expr.free_symbols <= set(SYMBOLS.values()), (text, expr)
    assert not expr.has(sp.nan, sp.zoo, sp.oo, sp.I), (text, expr)
    bits = max((max(abs(r.p).bit_length(), r.q.bit_length()) for r in expr.atoms(sp.Rational)), default=0)
    assert bits <= MAX_POWER_BITS, (text, bits)
    assert str(expr)                     # printable (messages and the generated C print expressions)
    if not expr.free_symbols:
        value = complex(expr)
        assert value.imag == 0 and math.isfinite(value.real), (text, expr, value)


@budget("expression")
@given(text=expressions)
def test_the_expression_parser_returns_a_finite_value_or_an_expression_error(text):
    expression_property(text)


@pytest.mark.slow
@budget("expression", slow=True)
@given(text=expressions)
def test_the_expression_parser_returns_a_finite_value_or_an_expression_error_slow(text):
    expression_property(text)


def values_property(value: object) -> None:
    """``exact`` and ``real``, which read every value of a device file, report a problem or convert; never raise.

    Exceptions of :data:`KNOWN_BUGS` are accepted (and recorded as an event), as in :func:`check_load`.
    """
    with time_limit(HARD_LIMIT):
        try:
            problems: list = []
            expr = exact(value, SYMBOLS, "key", problems)
            more: list = []
            number = real(value, "key", more)
        except Exception as exc:
            bug = known_bug(exc)
            if bug is None:
                raise
            event(f"known bug {bug.name}")
            return
    assert isinstance(expr, sp.Expr)
    assert all(p.startswith("key") for p in problems + more), problems + more
    if not problems and not expr.free_symbols:
        assert math.isfinite(float(expr)), (value, expr)
    assert isinstance(number, float) and math.isfinite(number), (value, number)
    event("problem" if problems else "number")


@budget("values")
@given(value=st.one_of(values, expressions))
def test_value_conversions_report_or_convert(value):
    values_property(value)


@pytest.mark.slow
@budget("values", slow=True)
@given(value=st.one_of(values, expressions))
def test_value_conversions_report_or_convert_slow(value):
    values_property(value)


# --- the known bugs' reproducers, and hostile inputs that are handled ------------------------------------------

LONG_PRODUCT = "*".join(["1e300"] * 15)      # 10**4500: str() of it raises ValueError (over 4300 digits)


@pytest.mark.parametrize("text,reason", [
    (LONG_PRODUCT, "more than 2048 bits"),
    ("a*" + LONG_PRODUCT, "more than 2048 bits"),
    (f"2**({LONG_PRODUCT}*a)", "more than 2048 bits"),
    ("1/1e-300/1e-300/1e-300", "more than 2048 bits"),
    ("atan2(1e300*1e300, 1e-300*1e-300)", "more than 2048 bits"),
    ("1e300*1e300", "beyond the range of a double"),
    ("((2**20)**20)**5", "beyond the range of a double"),
])
def test_the_parser_refuses_numbers_too_large_to_print(text, reason):
    """Found by the expression property: a product of literals of more than 4300 digits made the parser's own
    message raise ValueError (Python's limit on str of an int) instead of an ExpressionError."""
    with pytest.raises(ExpressionError) as exc:
        parse_expression(text, SYMBOLS)
    assert reason in str(exc.value) and len(str(exc.value)) < 300


def test_the_parser_keeps_large_intermediate_numbers_that_cancel():
    assert parse_expression("1e300*1e300*1e-300", SYMBOLS) == sp.Integer(10)**300
    assert parse_expression("a*1e300*1e300", SYMBOLS) == SYMBOLS["a"] * sp.Integer(10)**600


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")      # overflow-at-nominal
@pytest.mark.parametrize("bug", [
    pytest.param(b, id=b.name, marks=[pytest.mark.xfail(strict=True, reason=b.reason)] + [pytest.mark.slow] * b.slow)
    for b in KNOWN_BUGS])
def test_known_loader_bug(tmp_path, bug):
    """Each known bug's reproducer, without tolerance: fails until the bug is fixed (then drop its entry)."""
    if bug.setup is _make_fifo and not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    for name, data in bug.files.items():
        (tmp_path / name).write_bytes(data)
    if bug.setup is not None:
        bug.setup(tmp_path)
    load = "device.urdf" if "device.urdf" in bug.files else "device.yaml"
    check_load(tmp_path / load, tolerate=False, limit=bug.limit)


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_each_known_bug_signature_matches_its_reproducer(tmp_path):
    """The signature with which the property tests accept a known bug is the reproducer's exception."""
    for bug in KNOWN_BUGS:
        if not bug.exc_types or bug.slow:
            continue
        directory = tmp_path / bug.name
        directory.mkdir()
        for name, data in bug.files.items():
            (directory / name).write_bytes(data)
        load = "device.urdf" if "device.urdf" in bug.files else "device.yaml"
        try:
            load_device(str(directory / load))
        except DeviceError:
            continue                 # fixed: test_known_loader_bug reports it (XPASS, strict)
        except Exception as exc:
            assert known_bug(exc) is bug, (bug.name, type(exc).__name__, innermost_frame(exc))
            continue
        # loaded: fixed as well


@pytest.mark.parametrize("bug", [pytest.param(b, id=b.name, marks=[pytest.mark.slow] * b.slow) for b in FIXED_BUGS])
def test_fixed_loader_bug(tmp_path, bug):
    """Each fixed bug's reproducer gives a DeviceError naming the file, the element or key and what was found."""
    if bug.setup is _make_fifo and not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    for name, data in bug.files.items():
        (tmp_path / name).write_bytes(data)
    if bug.setup is not None:
        bug.setup(tmp_path)
    load = tmp_path / ("device.urdf" if "device.urdf" in bug.files else "device.yaml")
    assert check_load(load, tolerate=False, limit=bug.limit) == "DeviceError"
    with pytest.raises(DeviceError) as exc:
        load_device(str(load))
    missing = [m for m in bug.message if m not in str(exc.value)]
    assert not missing, f"{missing} not in the message: {exc.value}"


HANDLED = [  # hostile inputs the loader handles (they must keep giving a DeviceError or a load)
    ("python-tag", _HAPKIT.replace(b"mass: 0.08", b"mass: !!python/object/apply:os.system ['true']")),
    ("python-name", _HAPKIT.replace(b"name: hapkit", b"name: !!python/name:os.system")),
    ("recursive-alias", _HAPKIT.replace(b"name: hapkit", b"name: &n [*n]")),
    ("nested-200", _HAPKIT.replace(b"name: hapkit", b"name: " + b"[" * 200 + b"]" * 200)),
    ("small-laughs", _laughs(4)),
    ("aliased-rows", b"dh:\n  - &r {joint: q1, a: 0.3, link: l1, mass: 1, inertia: [1, 0, 0, 1, 0, 1]}\n  - *r\n"),
    ("merge-key", _HAPKIT.replace(b"  - {name: base}", b"  - &b {name: base}\n  - {<<: *b, name: base2}")),
    ("code-in-value", _HAPKIT.replace(b"mass: 0.08", b"mass: \"__import__('os').system('true') or 1\"")),
    ("huge-power", _HAPKIT.replace(b"mass: 0.08", b'mass: "10**10**10"')),
    ("urdf-directory", b"name: arm\nurdf: .\n"),
    ("urdf-itself", b"name: arm\nurdf: device.yaml\n"),
    ("empty", b""),
    ("null", b"~\n"),
    ("list", b"- 1\n- 2\n"),
    ("bom", b"\xef\xbb\xbf" + _HAPKIT),
    ("nul", b"name: x\x00\n"),
    ("nan-everywhere", _HAPKIT.replace(b"0.08", b".nan").replace(b"0.09", b".inf").replace(b"0.0003", b"-.inf")),
]


@pytest.mark.parametrize("data", [d for _, d in HANDLED], ids=[n for n, _ in HANDLED])
def test_hostile_inputs_that_are_handled(tmp_path, data):
    (tmp_path / "device.yaml").write_bytes(data)
    check_load(tmp_path / "device.yaml", tolerate=False)
