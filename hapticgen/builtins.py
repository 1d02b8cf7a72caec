"""The checked-in ``generated/`` tree: which built-in variants, rendered without disk I/O."""

from __future__ import annotations

import json
from collections.abc import Iterable

import sympy

from ._version import __version__
from .codegen.render import render_example
from .pipeline import derive, generate

#: (directory, device, controller, model, scalar)
VARIANTS = (
    ("pantograph_admittance", "pantograph", "admittance", "full", "double"),
    ("pantograph_impedance", "pantograph", "impedance", "full", "double"),
    ("pantograph_coupler", "pantograph", "coupler", "full", "double"),
    ("pantograph_lumped", "pantograph", "admittance", "lumped", "double"),
    ("pantograph_float", "pantograph", "admittance", "full", "float"),
    ("planar2r_admittance", "planar2r", "admittance", "full", "double"),
    ("phantom3_admittance", "phantom3", "admittance", "full", "double"),
    ("hapkit_admittance", "hapkit", "admittance", "full", "double"),
    ("puma560_admittance", "puma560", "admittance", "full", "double"),
    ("delta3_admittance", "delta3", "admittance", "full", "double"),
    ("phantom_premium_admittance", "phantom_premium", "admittance", "full", "double"),
)


def render_all(variants: Iterable[tuple] = VARIANTS) -> dict:
    """Relative path -> text for every variant, plus ``MANIFEST.json``."""
    files, manifest = {}, []
    dyns = {}
    for dirname, device, controller, model, scalar in variants:
        if device not in dyns:
            dyns[device] = derive(device)
        out, ctx, par = generate(dyns[device], controller=controller, model=model, scalar=scalar)
        out["example_main.c"] = render_example(ctx)
        for name, text in out.items():
            files[f"{dirname}/{name}"] = text
        manifest.append({
            "directory": dirname, "device": device, "controller": controller, "model": model, "scalar": scalar,
            "p": ctx["np"], "operations": ctx["ops_total"], "step_operations": ctx["ops_step"],
            "fingerprint": ctx["fingerprint"],
            "command": f"hapticgen generate {device} --controller {controller} --model {model} --scalar {scalar} "
                       f"--example -o generated/{dirname}",
        })
    files["MANIFEST.json"] = json.dumps({"generator": f"hapticgen {__version__}", "sympy": sympy.__version__,
                                         "regenerate": "hapticgen regenerate -o generated",
                                         "variants": manifest}, indent=2) + "\n"
    return files
