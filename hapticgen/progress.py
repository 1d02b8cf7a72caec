"""Size limits and progress of long derivations.

The exact derivation grows faster than exponentially with the number of joints of a serial chain: on this
project's 2-core machine a random spatial chain of 6 movable joints goes from its URDF to generated C in
about 15 s, 8 joints in about 1.5 min, 9 joints in about 4 min, and a 30-joint URDF would run for longer
than anyone waits (``benchmarks/derive_scaling.py``, ``benchmarks/results_derive_scaling.json``;
docs/derivation.md#size-limits).  Two things keep such a run from going silently past the user:

- :class:`DerivationLimits`, checked by :func:`hapticgen.pipeline.derive` before any work starts (the number
  of movable joints) and between stages (the terms of the mass matrix); above a limit,
  :class:`~hapticgen.errors.DerivationLimitError` names the device, what was found, the limit, the estimated
  time and memory, and the option that raises it (``--max-joints``, ``--max-terms``);
- :class:`Progress`, a stage callback that prints each stage, the elapsed time and an estimate of the time
  left to stderr once the run is estimated (or found) to take longer than :data:`PROGRESS_AFTER` seconds,
  so that short runs stay quiet.

The estimate is the growth measured on random spatial chains (:data:`STAGE_MODEL`: seconds
``exp(a + b n)`` per stage, ``n`` the movable joints), the expensive kind; as stages finish it is rescaled
by the ratio of the measured to the predicted time of the stages done so far, which corrects for a
sparser device (parallel axes, DH frames) and for the machine.  Importing this module is cheap (no sympy).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .errors import DerivationLimitError

if TYPE_CHECKING:
    from .device.model import Device

#: Default of :attr:`DerivationLimits.max_joints`: a random spatial chain of 10 joints takes 4 min to C, 2.2 GB.
DEFAULT_MAX_JOINTS = 9
#: :attr:`DerivationLimits.max_terms` by default: this many times the mass-matrix terms of a random spatial
#: chain with ``max_joints`` joints (so that raising ``max_joints`` raises it too).
TERMS_MARGIN = 4.0
#: Default of :attr:`Progress.after` [s]: progress is printed once the run is estimated, or found, to take longer.
PROGRESS_AFTER = 20.0
#: Predicted seconds of the stages done from which :meth:`Progress.ratio` rescales the estimate.
CALIBRATE_AFTER = 1.0

#: The measured growth (``benchmarks/derive_scaling.py --fit``, random spatial chains, n = 5 to 9, cache off, 2-core
#: VM): ``(group, stage, a, b)``, the stage taking ``exp(a + b n)`` seconds for ``n`` movable joints, in the
#: order the stages run.  ``group`` is the pipeline call the stage belongs to.  Stages below 0.05 s at 9 joints
#: have ``a = -inf``.
STAGE_MODEL = (
    ("derive", "kinematics", -6.916, 0.498),
    ("derive", "tree inertia and gravity", -12.261, 1.841),
    ("derive", "loop closure", -math.inf, 0.0),
    ("derive", "reduced M", -math.inf, 0.0),
    ("derive", "dM/dq", -7.762, 1.189),
    ("derive", "task Jacobian", -math.inf, 0.0),
    ("verify", "proofs", -7.075, 0.862),
    ("verify", "workspace samples", -7.875, 0.985),
    ("verify", "joint bounds", -4.591, 0.563),
    ("verify", "task bounds", -math.inf, 0.0),
    ("property III", "property III", -4.601, 1.036),
    ("parameterize", "physical columns", -math.inf, 0.0),
    ("parameterize", "independent columns", -7.553, 1.036),
    ("parameterize", "regrouping", -5.648, 0.944),
    ("parameterize", "base parameters", -math.inf, 0.0),
    ("parameterize", "adaptation gains", -6.953, 1.096),
    ("parameterize", "rendered mass bounds", -math.inf, 0.0),
    ("parameterize", "grouping check", -6.836, 0.989),
    ("codegen", "codegen (CSE)", -0.981, 0.554),
)
#: Peak memory [MB] of the whole run: ``base + exp(a + b n)``, ``(base, a, b)``, measured as :data:`STAGE_MODEL`.
MEMORY_MODEL = (80.0, -1.607, 0.864)
#: Terms of the mass matrix (all parameters and entries) of a random spatial chain: ``exp(a + b n)``, ``(a, b)``.
TERMS_MODEL = (2.526, 1.006)

#: The groups of a run from a device to generated C (``hapticgen generate``).
GENERATE = ("derive", "parameterize", "codegen")
#: The groups of ``hapticgen verify``.
VERIFY = ("derive", "verify", "property III")


def stage_estimates(joints: int, groups: Sequence[str] = GENERATE) -> dict:
    """The estimated seconds of every stage of ``groups`` for a random spatial chain of ``joints`` joints.

    Parameters
    ----------
    joints : int
        Movable joints.
    groups : sequence of str
        Groups of :data:`STAGE_MODEL` (``"derive"``, ``"verify"``, ``"property III"``, ``"parameterize"``,
        ``"codegen"``).

    Returns
    -------
    dict
        Stage name -> seconds, in the order the stages run (0 for the negligible ones).
    """
    out = {}
    for group, stage, a, b in STAGE_MODEL:
        if group in groups:
            out[stage] = math.exp(min(a + b * joints, 700.0)) if a > -math.inf else 0.0
    return out


def estimate(joints: int, groups: Sequence[str] = GENERATE) -> tuple[float, float]:
    """``(seconds, peak MB)`` estimated for a random spatial chain of ``joints`` movable joints through ``groups``.

    Parameters
    ----------
    joints : int
        Movable joints.
    groups : sequence of str
        As :func:`stage_estimates`.

    Returns
    -------
    tuple of float
    """
    base, a, b = MEMORY_MODEL
    return sum(stage_estimates(joints, groups).values()), base + math.exp(min(a + b * joints, 700.0))


def format_duration(seconds: float) -> str:
    """A duration for a person: ``"12 s"``, ``"4 min"``, ``"2.5 h"``, ``"3 days"``, ``"about 10^12 years"``.

    Parameters
    ----------
    seconds : float

    Returns
    -------
    str
    """
    if seconds < 60:
        return f"{seconds:.0f} s" if seconds >= 1 else f"{seconds:.1f} s"
    if seconds < 3600:
        return f"{seconds / 60:.0f} min" if seconds >= 600 else f"{seconds / 60:.1f} min"
    if seconds < 86400:
        return f"{seconds / 3600:.1f} h"
    years = seconds / (365.25 * 86400)
    if years < 1:
        return f"{seconds / 86400:.0f} days"
    return f"{years:.0f} years" if years < 1000 else f"10^{math.floor(math.log10(years))} years"


def format_memory(mb: float) -> str:
    """A memory size for a person: ``"300 MB"``, ``"12 GB"``, ``"10^9 GB"``."""
    if mb < 1024:
        return f"{mb:.0f} MB"
    gb = mb / 1024
    return f"{gb:.0f} GB" if gb < 1e6 else f"10^{math.floor(math.log10(gb))} GB"


def _describe(device: Device) -> str:
    return device.name if device.source in (device.name, f"builtin:{device.name}") else \
        f"{device.name} ({device.source})"


def chain_depth(device: Device) -> int:
    """The most movable joints on one path from the root to a link (a serial chain's joints; a delta's 3)."""
    if not hasattr(device, "joints"):   # anything with movable_joints only: a chain
        return len(device.movable_joints)
    depth = {device.root: 0}
    for j in device.joints:   # tree order: every parent before its children
        depth[j.child] = depth.get(j.parent, 0) + (1 if j.movable else 0)
    return max(depth.values(), default=0)


@dataclass(frozen=True)
class DerivationLimits:
    """The derivation's size limits, checked by :func:`hapticgen.pipeline.derive` (docs/derivation.md#size-limits).

    Attributes
    ----------
    max_joints : int
        Most movable joints on one path from the root (:func:`chain_depth`; passive joints of closed chains
        included), checked before any work; command line ``--max-joints``.  Default :data:`DEFAULT_MAX_JOINTS`.
    max_terms : int or None
        Most terms of the mass matrix (over every parameter and entry, before ``dM/dq``, the parameterization
        and the code generation, which grow with it), checked after the tree's inertia is derived; command
        line ``--max-terms``.  ``None``: :data:`TERMS_MARGIN` times that of a random spatial chain of
        ``max_joints`` joints.
    """

    max_joints: int = DEFAULT_MAX_JOINTS
    max_terms: int | None = None

    def __post_init__(self) -> None:
        for name in ("max_joints", "max_terms"):
            v = getattr(self, name)
            if v is None and name == "max_terms":
                continue
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"DerivationLimits.{name} must be an integer >= 1, found {v!r}")

    @property
    def terms_limit(self) -> int:
        """The mass-matrix terms allowed: :attr:`max_terms`, or its default from :attr:`max_joints`."""
        if self.max_terms is not None:
            return self.max_terms
        a, b = TERMS_MODEL
        return int(TERMS_MARGIN * math.exp(min(a + b * self.max_joints, 700.0)))

    def check_device(self, device: Device) -> None:
        """Raise :class:`~hapticgen.errors.DerivationLimitError` if ``device`` has more than :attr:`max_joints`
        movable joints on one path from the root (:func:`chain_depth`: a chain's joints, a delta's 3).

        Parameters
        ----------
        device : Device
        """
        n, total = chain_depth(device), len(device.movable_joints)
        if n <= self.max_joints:
            return
        seconds, mb = estimate(n)
        at_limit, _ = estimate(self.max_joints)
        found = f"{n} movable joints" + (f" on its longest branch ({total} in all)" if total != n else "")
        raise DerivationLimitError(
            _describe(device), found, f"{self.max_joints} (DerivationLimits.max_joints)",
            f"From its URDF to generated C, a random spatial chain of {n} joints is estimated to take "
            f"{format_duration(seconds)} and {format_memory(mb)} on the 2-core reference machine ({self.max_joints} "
            f"joints: {format_duration(at_limit)}; docs/derivation.md#size-limits).",
            f"to derive it anyway, raise the limit: --max-joints {n} on the command line, "
            f"limits=DerivationLimits(max_joints={n}) to hapticgen.pipeline.derive or generate in Python")

    def check_terms(self, device: Device, terms: int) -> None:
        """Raise :class:`~hapticgen.errors.DerivationLimitError` if the mass matrix has more than :attr:`terms_limit`.

        Parameters
        ----------
        device : Device
        terms : int
            Terms of the mass matrix, over every parameter and entry.
        """
        limit = self.terms_limit
        if terms <= limit:
            return
        a, b = TERMS_MODEL
        like = max(1, round((math.log(terms) - a) / b))   # the random spatial chain of this size
        seconds, mb = estimate(like)
        how = "DerivationLimits.max_terms" if self.max_terms is not None else \
            f"DerivationLimits.max_terms, by default {TERMS_MARGIN:g} x that of a spatial chain of max_joints = " \
            f"{self.max_joints} joints"
        raise DerivationLimitError(
            _describe(device), f"a mass matrix of {terms} terms ({len(device.movable_joints)} movable joints)",
            f"{limit} terms ({how})",
            f"Its size is that of a random spatial chain of about {like} joints, estimated to take "
            f"{format_duration(seconds)} and {format_memory(mb)} from its URDF to generated C "
            "(docs/derivation.md#size-limits).",
            f"to derive it anyway, raise the limit: --max-terms {terms} on the command line, "
            f"limits=DerivationLimits(max_terms={terms}) to hapticgen.pipeline.derive or generate in Python")


_DERIVE_STAGES = tuple(stage for group, stage, _, _ in STAGE_MODEL if group == "derive")


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class Progress:
    """A stage callback ``progress(stage, seconds)`` that prints progress and an estimate of the time left.

    Quiet for short runs: nothing is printed until the run is estimated to take, or has taken, ``after``
    seconds.  Then a first line names the device, its joints and the estimate, and every stage that ends
    prints the elapsed time, its own time, the next stage and the estimated time left.  The estimate is
    :data:`STAGE_MODEL` for the device's movable joints, rescaled by the measured-to-predicted ratio of the
    stages done.  The pipeline (:func:`hapticgen.pipeline.derive`, :func:`hapticgen.pipeline.generate`)
    calls :meth:`begin`; one object can follow a whole command (derive, then parameterize and codegen).

    Parameters
    ----------
    sink : callable, optional
        Receives each line (default: printed to ``sys.stderr``).
    after : float
        Seconds of estimated or elapsed run time from which lines are printed (0: always).
    groups : sequence of str, optional
        The groups of :data:`STAGE_MODEL` the run goes through (default: those of the first :meth:`begin`).

    Attributes
    ----------
    lines : list of str
        Every line printed.
    """

    def __init__(self, sink: Callable[[str], None] | None = None, after: float = PROGRESS_AFTER,
                 groups: Sequence[str] | None = None) -> None:
        self.sink = sink
        self.after = float(after)
        self.groups = tuple(groups) if groups is not None else None
        self.lines: list = []
        self.device: str | None = None
        self.joints = 0
        self._predicted: dict = {}
        self._done: dict = {}
        self._next = 0
        self._start = time.perf_counter()
        self._loud = False

    def begin(self, device: Device, groups: Sequence[str]) -> None:
        """Start following ``device`` through ``groups`` (a no-op when already following it).

        Parameters
        ----------
        device : Device
        groups : sequence of str
            The groups of the calling pipeline function, used unless the object was given its own.
        """
        name = _describe(device)
        if self.device == name:
            return
        self.device, self.joints = name, len(device.movable_joints)
        self.groups = self.groups or tuple(groups)
        self._size = chain_depth(device)   # the model is a serial chain's: a tree by its longest branch
        self._predicted = stage_estimates(self._size, self.groups)
        self._done, self._next, self._loud = {}, 0, False
        self._start = time.perf_counter()
        if self.after <= 0 or self.remaining() >= self.after:
            self._announce()

    def elapsed(self) -> float:
        """Seconds since :meth:`begin`."""
        return time.perf_counter() - self._start if self.device is not None else 0.0

    def ratio(self) -> float:
        """Measured over predicted seconds of the stages done, within [0.05, 20].

        1 until the stages done were predicted to take :data:`CALIBRATE_AFTER` s: the first, short stages
        (kinematics) say little about the later ones.
        """
        pred = sum(self._predicted[s] for s in self._done if self._predicted.get(s))
        spent = sum(t for s, t in self._done.items() if self._predicted.get(s))
        return min(max(spent / pred, 0.05), 20.0) if pred >= CALIBRATE_AFTER else 1.0

    def remaining(self) -> float:
        """Estimated seconds left: the predicted stages not yet run, times :meth:`ratio`."""
        stages = list(self._predicted)
        return self.ratio() * sum(self._predicted[s] for s in stages[self._next:])

    def _emit(self, line: str) -> None:
        self.lines.append(line)
        (self.sink or _stderr)(line)

    def _announce(self) -> None:
        self._loud = True
        left = self.remaining()
        groups = ", ".join(self.groups)
        if self._done:   # found long on the way (after the last predicted stage: nothing is left to estimate)
            rest = f": about {format_duration(left)} left" if left >= 0.05 else ""
            self._emit(f"hapticgen: {self.device}: {self.joints} movable joints, longer than {self.after:g} s"
                       f"{rest} ({groups})")
        else:
            _, mb = estimate(self._size, self.groups)
            self._emit(f"hapticgen: {self.device}: {self.joints} movable joints, estimated "
                       f"{format_duration(left)} and {format_memory(mb)} ({groups}; docs/derivation.md#size-limits)")

    def __call__(self, stage: str, seconds: float) -> None:
        """A stage ended after ``seconds``: record it and, for a long run, print it with the time left."""
        if self.device is None:   # not begun (called outside the pipeline): report the stages alone
            self.device = ""
        stages = list(self._predicted)
        if stage == "loaded from cache":   # the derivation's stages are skipped, not measured
            self._next = max([self._next] + [i + 1 for i, s in enumerate(stages) if s in _DERIVE_STAGES])
        elif stage in self._predicted:
            self._done[stage] = float(seconds)
            self._next = max(self._next, stages.index(stage) + 1)
        elapsed = self.elapsed()
        if not self._loud and (self.after <= 0 or elapsed >= self.after or elapsed + self.remaining() >= self.after):
            if self.device:
                self._announce()
            self._loud = True
        if not self._loud:
            return
        line = f"  [{elapsed:7.1f} s] {stage} ({seconds:.2f} s)"
        if self._predicted:
            later = [s for s in stages[self._next:] if self._predicted[s] > 0]
            if later:
                nxt = later[0]
                line += (f"; next: {nxt} (~{format_duration(self.ratio() * self._predicted[nxt])}), "
                         f"~{format_duration(self.remaining())} left")
        self._emit(line)


def reporter(progress: Callable[[str, float], None] | bool | None) -> Callable[[str, float], None] | None:
    """The stage callback the pipeline uses for its ``progress`` argument.

    Parameters
    ----------
    progress : callable or bool or None
        ``None`` or ``True``: a new :class:`Progress` (printed to stderr for long runs only); ``False``: none;
        a callable (a :class:`Progress`, or any ``progress(stage, seconds)``): itself.

    Returns
    -------
    callable or None
    """
    if progress is None or progress is True:
        return Progress()
    return progress or None
