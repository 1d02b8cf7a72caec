"""Device stage: load a device description (URDF, YAML or built-in name)."""

from __future__ import annotations

import os
from importlib import resources

from ..errors import DeviceError
from .model import Body, Device, HandModel, Inertial, Joint, LoopClosure, Parameter, TaskSpace, Transform, Workspace
from .numeric import TreeFK, check_loops_close
from .urdf import load_urdf, parse_urdf
from .yamlfile import load_yaml, parse_yaml

__all__ = [
    "Body", "Device", "HandModel", "Inertial", "Joint", "LoopClosure", "Parameter", "TaskSpace",
    "Transform", "Workspace", "TreeFK", "load_device", "builtin_devices", "parse_yaml", "parse_urdf",
]


def builtin_devices() -> dict:
    """Names of the built-in device library mapped to their one-line descriptions."""
    out = {}
    for entry in sorted(resources.files("hapticgen.devices").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".yaml"):
            dev = parse_yaml(entry.read_text(encoding="utf-8"), f"builtin:{entry.name[:-5]}")
            text = " ".join(dev.description.split())
            out[entry.name[:-5]] = text.split(". ")[0].rstrip(".") + "." if text else ""
    return out


def load_device(spec: str | os.PathLike | Device) -> Device:
    """Load a device.

    Parameters
    ----------
    spec : str or os.PathLike or Device
        A ``.urdf`` file, a ``.yaml``/``.yml`` file, or the name of a
        built-in device (see :func:`builtin_devices`).

    Returns
    -------
    Device

    Raises
    ------
    DeviceError
        The description is malformed or inconsistent; the message names the
        file and lists every problem found.
    FileNotFoundError
        ``spec`` is neither an existing file nor a built-in name.
    """
    if isinstance(spec, Device):
        return spec
    text = os.fspath(spec)
    lower = text.lower()
    # a device file that exists but is no regular file (a FIFO, a directory) is refused by the loaders
    if os.path.isfile(text) or (lower.endswith((".urdf", ".xml", ".yaml", ".yml")) and os.path.exists(text)):
        if lower.endswith(".urdf") or lower.endswith(".xml"):
            dev = load_urdf(text)
        elif lower.endswith((".yaml", ".yml")):
            dev = load_yaml(text)
        else:
            raise DeviceError(text, ["unknown file type: expected .urdf, .yaml or .yml"])
    else:
        res = resources.files("hapticgen.devices").joinpath(f"{text}.yaml")
        if not res.is_file():
            names = ", ".join(builtin_devices())
            raise FileNotFoundError(f"'{text}' is neither a device file nor a built-in device ({names})")
        with resources.as_file(res) as path:
            dev = parse_yaml(res.read_text(encoding="utf-8"), f"builtin:{text}", os.path.dirname(path))
    check_loops_close(dev)
    return dev
