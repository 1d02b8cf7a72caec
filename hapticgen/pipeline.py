"""The pipeline end to end: a device to its derived dynamics (cached on disk) and to generated C files.

``derive`` is the only place that reads and writes the derivation cache (:mod:`hapticgen.cache`);
``generate`` runs device -> dynamics -> parameterization -> template context -> rendered files, with
no other disk I/O.  Both check the derivation's size limits (:class:`~hapticgen.progress.DerivationLimits`)
before the work starts and report long runs (:class:`~hapticgen.progress.Progress`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from . import cache as _cache
from .codegen.context import context
from .codegen.render import render
from .control.options import MODELS, ControllerOptions
from .device import load_device
from .errors import SingularWorkspaceError
from .identification.parameterization import parameterize
from .identification.verify import format_property_iii, property_iii_residual
from .model.coordinates import choose_coordinates
from .model.dynamics import Dynamics, derive_dynamics
from .progress import GENERATE, DerivationLimits, Progress, reporter

if TYPE_CHECKING:
    import os
    from collections.abc import Callable, Sequence

    from .device.model import Device


def derive(device: Device | str | os.PathLike, progress: Callable[[str, float], None] | bool | None = None,
           cache: bool = True, limits: DerivationLimits | None = None) -> Dynamics:
    """Derive the exact dynamics of a device, through the on-disk cache.

    Parameters
    ----------
    device : Device or str or os.PathLike
        A device, or anything :func:`hapticgen.load_device` accepts.
    progress : callable or bool, optional
        ``progress(stage: str, seconds: float)`` called after each stage.  Default (``None``): a
        :class:`~hapticgen.progress.Progress` that prints the stages and an estimate of the time left to
        stderr when the run is long (over :data:`~hapticgen.progress.PROGRESS_AFTER` s); ``False``: nothing.
    cache : bool
        Read and write the on-disk cache (see :mod:`hapticgen.cache`).
    limits : DerivationLimits, optional
        The size limits (default ``DerivationLimits()``): the movable joints are checked before anything
        else (the cache too), the mass matrix's terms once the tree's inertia is derived.

    Returns
    -------
    Dynamics
        Of the device as derived: a closed chain without ``coordinates:`` may be derived in the joints to its
        task link, its actuated joints its motors (:func:`~hapticgen.model.coordinates.choose_coordinates`).

    Raises
    ------
    DerivationLimitError
        If the device exceeds ``limits``; nothing is derived further or cached.
    """
    device = choose_coordinates(load_device(device))   # a closed chain without coordinates: (model.coordinates)
    limits = DerivationLimits() if limits is None else limits
    limits.check_device(device)
    progress = reporter(progress)
    if isinstance(progress, Progress):
        progress.begin(device, ("derive",))
    if cache:
        hit = _cache.load_dynamics(device)
        if hit is not None:
            if progress:
                progress("loaded from cache", 0.0)
            return hit
    dyn = derive_dynamics(device, progress, limits)
    if cache:
        _cache.store_dynamics(dyn)
    return dyn


#: The parameterizations whose Property III ``hapticgen verify`` checks: the device alone in joint space
#: (no friction, no hand), and the default model (task space with hand and friction, where declared).
VERIFY_PARAMETERIZATIONS = ({"space": "joint", "hand": False, "friction": False, "model": "device"}, {})


def property_iii_sections(dyn: Dynamics) -> tuple:
    """Property III for :data:`VERIFY_PARAMETERIZATIONS`: ``(report lines, all hold)``.

    A workspace holding singular configurations (:class:`~hapticgen.errors.SingularWorkspaceError`, raised
    by the parameterization's workspace samples) makes a ``[FAIL]`` line: the check could not run there.
    """
    lines, ok = [], True
    for kw in VERIFY_PARAMETERIZATIONS:
        try:
            par = parameterize(dyn, **kw)
        except SingularWorkspaceError as exc:
            ok = False
            space = kw.get("space", "default")
            lines.append(f"  [FAIL] Y_r theta = M a_r + C v_r + F v_r + G: not checked ({space} parameterization): "
                         f"the workspace holds {len(exc.singularities)} singular configuration(s), "
                         f"first {exc.singularities[0]}")
            continue
        res = property_iii_residual(par)
        ok = ok and res < 1e-9 and not par.verification.startswith("EXACT CHECK FAILED")
        lines.append(format_property_iii(par, res))
    return tuple(lines), ok


def generate(device: Dynamics | Device | str | os.PathLike, controller: str = "admittance", model: str = "full",
             scalar: str = "double", prefix: str | None = None, closed_form: bool = True,
             options: ControllerOptions | None = None, notes: Sequence[str] = (),
             limits: DerivationLimits | None = None, progress: Callable[[str, float], None] | bool | None = None,
             **par_kwargs) -> tuple:
    """Device (or Dynamics) -> generated files.

    Parameters
    ----------
    device : Dynamics or Device or str
        Derived dynamics, or anything :func:`derive` accepts.
    controller, scalar, prefix, closed_form, options
        See :func:`hapticgen.codegen.context.context` (``options``: the run-time parameters' defaults,
        :class:`~hapticgen.control.options.ControllerOptions`).
    model : {"full", "lumped", "device"}
        The parameter model (:data:`hapticgen.control.options.MODELS`).
    notes : sequence of str
        Lines printed in the header's top comment (e.g. the certificate's choice of ``m_tool``).
    limits : DerivationLimits, optional
        The size limits of the derivation (:func:`derive`), when ``device`` is not yet derived.
    progress : callable or bool, optional
        As in :func:`derive`; the stages of the derivation, the parameterization and the code generation.
    **par_kwargs
        Passed to :func:`hapticgen.identification.parameterization.parameterize`.

    Returns
    -------
    files : dict
        File name -> text (the header, the source, ``CMakeLists.txt``, ``README.md``).
    ctx : dict
        The template context.
    par : Parameterization
    """
    if model not in MODELS:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, found {model!r}")
    progress = reporter(progress)
    if isinstance(device, Dynamics):
        dyn = device
    else:
        device = load_device(device)
        (DerivationLimits() if limits is None else limits).check_device(device)
        if isinstance(progress, Progress):
            progress.begin(device, GENERATE)
        dyn = derive(device, progress=progress or False, limits=limits)
    if isinstance(progress, Progress):
        progress.begin(dyn.device, GENERATE[1:])
    par = parameterize(dyn, model=model, progress=progress, **par_kwargs)
    t0 = time.perf_counter()
    ctx = context(dyn, par, controller, scalar, prefix, closed_form, options)
    ctx["notes"] = [str(n) for n in notes]
    files = render(ctx)
    if progress:
        progress("codegen (CSE)", time.perf_counter() - t0)
    return files, ctx, par
