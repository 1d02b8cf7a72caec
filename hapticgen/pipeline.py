"""The pipeline end to end: a device to its derived dynamics (cached on disk) and to generated C files.

``derive`` is the only place that reads and writes the derivation cache (:mod:`hapticgen.cache`);
``generate`` runs device -> dynamics -> parameterization -> template context -> rendered files, with
no other disk I/O.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from . import cache as _cache
from .codegen.context import context
from .codegen.render import render
from .control.options import MODELS, ControllerOptions
from .device import load_device
from .errors import SingularWorkspaceError
from .identification.parameterization import parameterize
from .identification.verify import format_property_iii, property_iii_residual
from .model.dynamics import Dynamics, derive_dynamics

if TYPE_CHECKING:
    import os
    from collections.abc import Callable, Sequence

    from .device.model import Device


def derive(device: Device | str | os.PathLike, progress: Callable[[str, float], None] | None = None,
           cache: bool = True) -> Dynamics:
    """Derive the exact dynamics of a device, through the on-disk cache.

    Parameters
    ----------
    device : Device or str or os.PathLike
        A device, or anything :func:`hapticgen.load_device` accepts.
    progress : callable, optional
        ``progress(stage: str, seconds: float)`` called after each stage.
    cache : bool
        Read and write the on-disk cache (see :mod:`hapticgen.cache`).

    Returns
    -------
    Dynamics
    """
    device = load_device(device)
    if cache:
        hit = _cache.load_dynamics(device)
        if hit is not None:
            if progress:
                progress("loaded from cache", 0.0)
            return hit
    dyn = derive_dynamics(device, progress)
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
             options: ControllerOptions | None = None, notes: Sequence[str] = (), **par_kwargs) -> tuple:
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
    dyn = device if isinstance(device, Dynamics) else derive(device)
    par = parameterize(dyn, model=model, **par_kwargs)
    ctx = context(dyn, par, controller, scalar, prefix, closed_form, options)
    ctx["notes"] = [str(n) for n in notes]
    return render(ctx), ctx, par
