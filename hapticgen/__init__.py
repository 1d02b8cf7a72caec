"""hapticgen: provably stable adaptive haptic controllers in plain C from a device description.

The pipeline, one package or module per stage, data flowing one way::

    device/           load and validate a URDF, YAML or built-in description -> Device
    model/            exact ring (symbolic), kinematics, dynamics, Newton-Euler, numeric views, workspace
    properties.py     proofs and bounds of Properties I, II, IV
    identification/   the linear parameterization Y_r theta and the base parameters (Property III)
    control/          controller options and defaults, the symbolic law, the Python reference controller
    codegen/          printer -> device functions -> template context -> rendered C (+ runtime/ fixed C)
    build.py          compile and load (the only stage besides the CLI that touches the disk)
    sim/              closed-loop simulation, the paper's experiments, the linearized sampled loop
    pipeline.py       derive (with the on-disk cache) and generate; cli.py on top

Importing the package is cheap: sympy work starts only when a function is
called.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._version import __version__
from .errors import DerivationError, DeviceError, HapticgenError, PropertyError

if TYPE_CHECKING:
    import os
    from collections.abc import Callable

    from .device.model import Device
    from .identification.regressor import Parameterization
    from .model.dynamics import Dynamics
    from .properties import PropertyReport

__all__ = [
    "load_device", "derive", "verify", "parameterize", "generate", "builtin_devices",
    "DeviceError", "DerivationError", "HapticgenError", "PropertyError", "__version__",
]


def load_device(spec: str | os.PathLike | Device) -> Device:
    """Load a device from a URDF or YAML file or a built-in name (see :func:`hapticgen.device.load_device`)."""
    from .device import load_device as _load

    return _load(spec)


def builtin_devices() -> dict:
    """Built-in device names and descriptions."""
    from .device import builtin_devices as _b

    return _b()


def derive(device: Device | str | os.PathLike, progress: Callable[[str, float], None] | None = None,
           cache: bool = True, **kwargs) -> Dynamics:
    """Derive exact dynamics (see :func:`hapticgen.pipeline.derive`; ``limits=`` and the rest are passed on)."""
    from .pipeline import derive as _derive

    return _derive(device, progress=progress, cache=cache, **kwargs)


def verify(dyn: Dynamics, **kwargs) -> PropertyReport:
    """Prove and bound the controller's properties (see :func:`hapticgen.properties.verify`)."""
    from .properties import verify as _verify

    return _verify(dyn, **kwargs)


def parameterize(dyn: Dynamics, **kwargs) -> Parameterization:
    """Linear parameterization ``Y_r theta`` and base parameters.

    See :func:`hapticgen.identification.parameterization.parameterize`.
    """
    from .identification.parameterization import parameterize as _p

    return _p(dyn, **kwargs)


def generate(device: Dynamics | Device | str | os.PathLike, **kwargs) -> tuple:
    """Generated C files of a device: ``(files, ctx, par)`` (see :func:`hapticgen.pipeline.generate`)."""
    from .pipeline import generate as _g

    return _g(device, **kwargs)
