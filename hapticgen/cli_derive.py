"""The command line's derivation: :func:`hapticgen.pipeline.derive`, and a line on stdout where the coordinates
of a closed chain were chosen for it (:func:`~hapticgen.model.coordinates.choose_coordinates`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import os

    from .device import Device
    from .model.dynamics import Dynamics


def derive(device: Device | str | os.PathLike, **kwargs: object) -> Dynamics:
    """``pipeline.derive(device, **kwargs)``; prints the coordinates note, if any."""
    from .device import load_device
    from .model.coordinates import coordinates_note
    from .pipeline import derive as _derive

    declared = load_device(device)
    dyn = _derive(declared, **kwargs)
    note = coordinates_note(declared, dyn.device)
    if note:
        print(note)
    return dyn
