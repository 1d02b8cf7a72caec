"""The command line of ``hapticgen show`` and of ``hapticgen verify --plots``: :mod:`hapticgen.show` draws the
figures, this module writes them.

Kept out of :mod:`hapticgen.cli` (at its size limit); like it, it imports the pipeline and matplotlib only inside
the commands, so that ``hapticgen --help`` stays fast.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time

from . import cli_args as ca


def write_bytes(files: dict, out_dir: str) -> list:
    """Write ``files`` (name -> bytes) into ``out_dir`` atomically per file, every file written first.

    Everything is written into a temporary sibling directory, then moved into place with ``os.replace``
    (as :func:`hapticgen.build.write_files` does for text), so that an error while drawing or writing leaves
    no partial file in ``out_dir``.

    Returns
    -------
    list of str
        The paths written, in the order of ``files``.
    """
    out_dir = os.path.abspath(out_dir)
    parent = os.path.dirname(out_dir) or "."
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".hapticgen-", dir=parent)
    try:
        for name, data in files.items():
            with open(os.path.join(tmp, name), "wb") as fh:
                fh.write(data)
        os.makedirs(out_dir, exist_ok=True)
        out = []
        for name in files:
            os.replace(os.path.join(tmp, name), os.path.join(out_dir, name))
            out.append(os.path.join(out_dir, name))
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_figures(dyn: object, out_dir: str, axes: tuple | None = None, grid: int | None = None) -> list:
    """Draw the figures of :func:`hapticgen.show.figures` for a derived device and write them into ``out_dir``."""
    from .show import GRID, figures

    return write_bytes(figures(dyn, axes=axes, grid=GRID if grid is None else grid), out_dir)


def verify_plots(dyn: object, args: argparse.Namespace) -> None:
    """``verify --plots DIR``: the figures of ``show`` (default options) into DIR, if it is given."""
    if getattr(args, "plots", None):
        for path in write_figures(dyn, args.plots):
            print(f"wrote {path}")


def cmd_show(args: argparse.Namespace) -> int:
    """``hapticgen show``: the pictures of a device (PNG files)."""
    from .pipeline import derive

    t0 = time.perf_counter()
    dyn = derive(args.device, progress=ca.progress_printer(args, ca.VERIFY), cache=not args.no_cache,
                 limits=ca.limits(args))
    for path in write_figures(dyn, args.output, axes=args.axes, grid=args.grid):
        print(f"wrote       {path}")
    print(f"time        {time.perf_counter() - t0:.2f} s")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    """The ``show`` subcommand's arguments (``--max-joints``, ``--max-terms`` come with :data:`ca.DERIVING`)."""
    p = sub.add_parser("show", help="pictures of a device: the mechanism at its assembly configuration, maps of "
                                    "m1, m2, cond J, eta and gravity over its workspace, a closed chain's assembly "
                                    "branch (PNG)")
    p.add_argument("device", help="a .urdf or .yaml file, or a built-in device name")
    p.add_argument("-o", "--output", type=ca.atomic_output_dir, required=True, help="output directory (PNG files)")
    p.add_argument("--axes", type=ca.show_axes, metavar="A,B",
                   help="the maps' coordinates: two task axes (x,y) or two independent joints (q1,q3); default: "
                        "the task axes, or the first two joints M or G depend on")
    p.add_argument("--grid", type=ca.show_grid, metavar="N", help="points per map axis (default 21)")
    p.add_argument("--no-cache", action="store_true", help="derive again even if a cached model exists")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_show)


__all__ = ["add_parser", "cmd_show", "verify_plots", "write_figures", "write_bytes"]
