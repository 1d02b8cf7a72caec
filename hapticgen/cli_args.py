"""The command line's argument types (every value is checked when it is parsed, with a message) and helpers.

Each function here is an ``argparse`` ``type=``: it returns the converted value or raises
:class:`argparse.ArgumentTypeError` with the valid range, its unit and the reason, so that a bad value
stops the command before any derivation, compilation or simulation, with exit code 2 and no traceback.
The output directories are checked the same way: ``-o`` naming an existing file, or a directory that
cannot be written, is reported before any work is done.

The documented limits (docs/simulation.md):

- ``simulate --duration``: :data:`DURATION_MIN` to :data:`DURATION_MAX` seconds;
- ``zwidth --n``: 2 to :data:`ZWIDTH_N_MAX` grid points per axis;
- ``verify --samples``: at least 1;
- ``--max-joints``, ``--max-terms`` (the commands that derive a device): integers >= 1, the derivation's size
  limits (:class:`hapticgen.progress.DerivationLimits`, docs/derivation.md#size-limits).
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Sequence

from .progress import DEFAULT_MAX_JOINTS, GENERATE, TERMS_MARGIN, VERIFY, DerivationLimits, Progress

#: Printed by :func:`hapticgen.cli.main` under an unexpected error (one that is not a usage or an input error).
BUG_HINT = ("hapticgen: this is a bug, not a problem with your input: run the command again with --debug for the "
            "traceback, and report both to the hapticgen maintainers (the project's issue tracker)")

#: Shortest ``simulate --duration`` [s]: every force profile starts after a 0.5 s rest (the push ramps up
#: until 1 s), and the metrics are fitted on the data after 0.5 s and taken over the last second.
DURATION_MIN = 1.0
#: Longest ``simulate --duration`` [s]: the whole run is kept in memory, one row per control sample
#: (600 s at 2048 Hz: about 1.2 million rows, a few hundred MB).
DURATION_MAX = 600.0
#: Most grid points per axis of ``zwidth --n``: one operating-point run per stiffness, one eigenvalue
#: problem per grid point (the default 40 takes about a minute; 200 about 25 times as long).
ZWIDTH_N_MAX = 200


def _number(text: str, cast: type) -> float | int:
    """``text`` as a finite ``cast`` (``int`` or ``float``), or an :class:`argparse.ArgumentTypeError`."""
    kind = "an integer" if cast is int else "a number"
    try:
        value = cast(text)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"expected {kind}, found {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, found {text!r}")
    return value


def bounded(cast: type, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
            unit: str = "", why: str = "") -> Callable[[str], float | int]:
    """An argument type: a finite number in a range.

    Parameters
    ----------
    cast : type
        ``int`` or ``float``.
    lo, hi : float, optional
        The bounds (``None``: unbounded on that side); ``hi`` is inclusive.
    lo_open : bool
        Whether ``lo`` itself is excluded (``> lo`` rather than ``>= lo``).
    unit : str
        The unit, printed after the bounds (``"s"``, ``"kg"``).
    why : str
        The reason for the range, printed after it.

    Returns
    -------
    callable
        ``str -> cast``, raising :class:`argparse.ArgumentTypeError` with the range, the unit, the reason
        and the value found.
    """
    u = f" {unit}" if unit else ""

    def convert(text: str) -> float | int:
        value = _number(text, cast)
        low = lo is not None and (value <= lo if lo_open else value < lo)
        if low or (hi is not None and value > hi):
            if lo is not None and hi is not None:
                rng = f"in ({lo:g}, {hi:g}]" if lo_open else f"in [{lo:g}, {hi:g}]"
            elif lo is not None:
                rng = f"> {lo:g}" if lo_open else f">= {lo:g}"
            else:
                rng = f"<= {hi:g}"
            reason = f" ({why})" if why else ""
            raise argparse.ArgumentTypeError(f"must be {rng}{u}{reason}, found {text}")
        return value

    convert.__name__ = cast.__name__
    return convert


#: ``simulate --duration`` [s].
duration = bounded(float, DURATION_MIN, DURATION_MAX, unit="s",
                   why=f"the scenarios' run-up: the force profiles start after a 0.5 s rest and the metrics use the "
                       f"last second; {DURATION_MAX:g} s is the documented limit of one run, kept in memory")
#: ``simulate --hand-mass`` [kg per axis].
hand_mass = bounded(float, 0.0, unit="kg per axis", why="a mass")
#: ``zwidth --n``.
grid_points = bounded(int, 2, ZWIDTH_N_MAX, why=f"a grid needs at least 2 points per axis; {ZWIDTH_N_MAX} is the "
                                                "documented limit: one simulated run per stiffness")
#: ``verify --samples``.
samples = bounded(int, 1, why="workspace configurations")
#: Counts of things (``--points``, ``--hands``).
count = bounded(int, 1)
#: Non-negative quantities (stiffness, damping, noise, time constants, ``--jobs``, ``--confirm``).
nonnegative = bounded(float, 0.0)
nonnegative_int = bounded(int, 0)
#: Strictly positive quantities (``--plant-mass-scale``, ``--k-min``).
positive = bounded(float, 0.0, lo_open=True)
#: ``--max-joints``, ``--max-terms``.
max_joints = bounded(int, 1, why="movable joints, the derivation's size limit: docs/derivation.md#size-limits")
max_terms = bounded(int, 1, why="terms of the mass matrix, the derivation's size limit: docs/derivation.md#size-limits")

#: ``show --grid``: points per map axis.
show_grid = bounded(int, 5, 101, why="a map needs 5 points per axis; 101 (10 201 evaluations) is the limit")
#: The subcommands that derive a device, and so take ``--max-joints`` and ``--max-terms``.
DERIVING = ("verify", "generate", "simulate", "zwidth", "certify", "show")


def show_axes(text: str) -> tuple:
    """An argument type: ``"A,B"`` (or one name) -> one or two distinct coordinate names (checked on the device)."""
    names = tuple(t.strip() for t in text.split(","))
    if len(names) > 2 or not all(names) or len(set(names)) < len(names):
        raise argparse.ArgumentTypeError(f"expected A,B: two distinct names of task axes (x,y) or joints (q1,q3), "
                                         f"found {text!r}")
    return names


def add_limit_options(sub: argparse._SubParsersAction) -> None:
    """Add ``--max-joints`` and ``--max-terms`` to the subcommands of :data:`DERIVING`.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subcommands.
    """
    for name in DERIVING:
        p = sub.choices[name]
        p.add_argument("--max-joints", type=max_joints, metavar="N",
                       help=f"derive devices of at most N movable joints (default {DEFAULT_MAX_JOINTS}; larger ones "
                            "stop at once with the estimated time: docs/derivation.md#size-limits)")
        p.add_argument("--max-terms", type=max_terms, metavar="N",
                       help=f"stop when the mass matrix has more than N terms (default {TERMS_MARGIN:g} x that of a "
                            "spatial chain of --max-joints joints)")


def limits(args: argparse.Namespace) -> DerivationLimits:
    """The :class:`~hapticgen.progress.DerivationLimits` of ``--max-joints`` and ``--max-terms`` (defaults if absent).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments.

    Returns
    -------
    DerivationLimits
    """
    joints = getattr(args, "max_joints", None)
    return DerivationLimits(max_joints=DEFAULT_MAX_JOINTS if joints is None else joints,
                            max_terms=getattr(args, "max_terms", None))


def derivation(args: argparse.Namespace) -> dict:
    """Keyword arguments for :func:`hapticgen.sim.experiments.simulator` (hence :func:`hapticgen.pipeline.generate`).

    ``limits`` where ``--max-joints`` or ``--max-terms`` is given, ``progress=False`` with ``--quiet``; empty
    otherwise, so that the default run is unchanged.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments.

    Returns
    -------
    dict
    """
    out: dict = {}
    if getattr(args, "max_joints", None) is not None or getattr(args, "max_terms", None) is not None:
        out["limits"] = limits(args)
    if getattr(args, "quiet", False):
        out["progress"] = False
    return out


def progress_printer(args: argparse.Namespace, groups: Sequence[str], after: float | None = None) -> Progress | bool:
    """The progress reporter of a command: a :class:`~hapticgen.progress.Progress` on stderr, ``False`` with ``-q``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (``quiet``, where the command has ``-q``).
    groups : sequence of str
        The stages the command runs (:data:`hapticgen.progress.VERIFY`, :data:`~hapticgen.progress.GENERATE`, or
        none for the command's own stages only).
    after : float, optional
        Print from this many seconds of estimated or elapsed time (default
        :data:`hapticgen.progress.PROGRESS_AFTER`; 0: every stage).

    Returns
    -------
    Progress or bool
    """
    if getattr(args, "quiet", False):
        return False
    return Progress(groups=groups) if after is None else Progress(groups=groups, after=after)


def value_range(cast: type = float, lo: float = 0.0, unit: str = "") -> Callable[[str], tuple]:
    """An argument type: ``"LO:HI"`` (or one value) -> ``(lo, hi)`` with ``lo <= hi``, both finite and ``>= lo``.

    Parameters
    ----------
    cast : type
        ``int`` or ``float``.
    lo : float
        The least value either bound may take.
    unit : str
        The unit, for the message.

    Returns
    -------
    callable
        ``str -> (cast, cast)``, raising :class:`argparse.ArgumentTypeError`.
    """
    one = bounded(cast, lo, unit=unit)

    def convert(text: str) -> tuple:
        parts = text.split(":")
        if len(parts) not in (1, 2):
            raise argparse.ArgumentTypeError(f"expected LO:HI or one value, found {text!r}")
        a, b = one(parts[0]), one(parts[-1])
        if not a <= b:
            raise argparse.ArgumentTypeError(f"expected LO <= HI, found {text!r}")
        return a, b

    convert.__name__ = "range"
    return convert


def prefix(text: str) -> str:
    """An argument type: the C prefix, checked by :func:`hapticgen.codegen.ctext.check_prefix`.

    The rules do not depend on the device (an ASCII C identifier, not starting with ``_``, not a C
    keyword, its exported names none of the generated code's internal names), so ``--prefix dev`` fails
    here, before any derivation.

    Parameters
    ----------
    text : str
        The prefix.

    Returns
    -------
    str
        ``text``.
    """
    from .codegen.ctext import check_prefix

    try:
        return check_prefix(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _writable(path: str) -> bool:
    """Whether files can be created in the directory ``path``."""
    return os.access(path, os.W_OK | os.X_OK)


def _check_output(text: str, sibling: bool) -> str:
    """``text`` if it can become the output directory, else an :class:`argparse.ArgumentTypeError`.

    ``sibling``: the directory is written atomically through a temporary sibling directory
    (:func:`hapticgen.build.write_files`), so its parent must be writable too.
    """
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a directory, found an empty path")
    path = os.path.abspath(text)
    if os.path.exists(path) and not os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory (the output is a directory of "
                                         "files; name a new or an existing directory)")
    existing = path
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise argparse.ArgumentTypeError(f"cannot create the directory {text!r}: {existing!r} is a file")
    need = [existing]
    if sibling and existing == path and os.path.dirname(path) != path:
        need.append(os.path.dirname(path))
    for d in need:
        if not _writable(d):
            what = "" if d == os.path.abspath(text) else f" (needed for {text!r})"
            raise argparse.ArgumentTypeError(f"cannot write to the directory {d!r}{what}: permission denied or a "
                                             "read-only file system")
    return text


def output_dir(text: str) -> str:
    """An argument type: an output directory that is created if missing (``simulate``, ``zwidth``, ``certify``).

    Parameters
    ----------
    text : str
        The path.

    Returns
    -------
    str
        ``text``, unchanged, if it is an existing writable directory or can be created (its nearest
        existing ancestor is a writable directory).
    """
    return _check_output(text, sibling=False)


def atomic_output_dir(text: str) -> str:
    """An argument type: an output directory written atomically (``generate``, ``regenerate``).

    As :func:`output_dir`, and an existing directory's parent must be writable too: the files are written
    into a temporary sibling first and moved into place when all are written.

    Parameters
    ----------
    text : str
        The path.

    Returns
    -------
    str
        ``text``, unchanged.
    """
    return _check_output(text, sibling=True)


def check_combinations(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """The checks that involve two arguments (``zwidth --k-min <= --k-max``); ``parser.error`` (exit 2) if one fails.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser, for the message.
    args : argparse.Namespace
        The parsed arguments.
    """
    if args.command == "zwidth" and args.k_min > args.k_max:
        parser.error(f"zwidth: --k-min ({args.k_min:g} N/m) must be <= --k-max ({args.k_max:g} N/m)")


def parse(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> argparse.Namespace | int:
    """Parse ``argv`` and run :func:`check_combinations`: the arguments, or the exit code argparse chose.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command line's parser.
    argv : sequence of str, optional
        The arguments (``None``: ``sys.argv[1:]``).

    Returns
    -------
    argparse.Namespace or int
        The parsed arguments; or 0 after ``--help``, 2 after a usage error (its message already printed on
        stderr), instead of argparse's ``SystemExit``, so that :func:`hapticgen.cli.main` returns a code.
    """
    try:
        args = parser.parse_args(argv)
        check_combinations(parser, args)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 2
    return args


def save_figure(fig: object, path: str, dpi: int) -> None:
    """Save a matplotlib figure to ``path`` and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str
        The file.
    dpi : int
        Its resolution.
    """
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=dpi)
    plt.close(fig)


__all__ = ["BUG_HINT", "check_combinations", "parse", "save_figure", "DURATION_MIN", "DURATION_MAX", "ZWIDTH_N_MAX",
           "bounded", "duration", "hand_mass", "grid_points", "samples", "count", "nonnegative", "nonnegative_int",
           "positive", "value_range", "prefix", "output_dir", "atomic_output_dir", "max_joints", "max_terms",
           "DERIVING", "add_limit_options", "limits", "derivation", "progress_printer", "GENERATE", "VERIFY"]
