"""hapticgen: provably stable adaptive haptic controllers in plain C from a device description.

The pipeline, one module per stage: :mod:`hapticgen.device` (load and
validate) -> :mod:`hapticgen.kinematics` -> :mod:`hapticgen.dynamics` ->
:mod:`hapticgen.properties`, with :mod:`hapticgen.cli` on top.

Importing the package is cheap: sympy work starts only when a function is
called.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import DerivationError, DeviceError, HapticgenError, PropertyError

__all__ = [
    "load_device", "derive", "verify", "parameterize", "builtin_devices",
    "DeviceError", "DerivationError", "HapticgenError", "PropertyError", "__version__",
]


def load_device(spec):
    """Load a device from a URDF or YAML file or a built-in name (see :func:`hapticgen.device.load_device`)."""
    from .device import load_device as _load

    return _load(spec)


def builtin_devices() -> dict:
    """Built-in device names and descriptions."""
    from .device import builtin_devices as _b

    return _b()


def derive(device, progress=None, cache: bool = True):
    """Derive exact dynamics (see :func:`hapticgen.dynamics.derive`)."""
    from .dynamics import derive as _derive

    return _derive(device, progress=progress, cache=cache)


def verify(dyn, **kwargs):
    """Prove and bound the controller's properties (see :func:`hapticgen.properties.verify`)."""
    from .properties import verify as _verify

    return _verify(dyn, **kwargs)


def parameterize(dyn, **kwargs):
    """Linear parameterization ``Y_r theta`` and base parameters.

    See :func:`hapticgen.parameterization.parameterize`.
    """
    from .parameterization import parameterize as _p

    return _p(dyn, **kwargs)
