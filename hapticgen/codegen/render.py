"""Rendering: the template context (:mod:`hapticgen.codegen.context`) through the Jinja2 templates, no disk I/O."""

from __future__ import annotations

import os

import jinja2


def template_dir() -> str:
    """The Jinja2 templates: ``templates/`` of a source checkout, else ``hapticgen/templates`` of a wheel."""
    pkg = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))   # hapticgen/
    for d in (os.path.join(os.path.dirname(pkg), "templates"), os.path.join(pkg, "templates")):
        if os.path.isfile(os.path.join(d, "source.c.j2")):
            return d
    raise FileNotFoundError(f"hapticgen templates not found next to {pkg} (broken installation?)")


def _env() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(template_dir()), undefined=jinja2.StrictUndefined,
                              keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)


def render_example(ctx: dict) -> str:
    """``example_main.c``: the controller in a fixed-rate loop against the generated plant."""
    return _env().get_template("example_main.c.j2").render(**ctx)


def render_sim(ctx: dict) -> dict:
    """``<prefix>_sim.c``: the closed-loop simulator driver (not part of the embeddable output)."""
    return {f"{ctx['prefix']}_sim.c": _env().get_template("sim.c.j2").render(**ctx)}


def render(ctx: dict) -> dict:
    """Render the templates: file name -> text (no disk I/O)."""
    env = _env()
    p = ctx["prefix"]
    return {
        f"{p}.h": env.get_template("header.h.j2").render(**ctx),
        f"{p}.c": env.get_template("source.c.j2").render(**ctx),
        "CMakeLists.txt": env.get_template("CMakeLists.txt.j2").render(**ctx),
        "README.md": env.get_template("README.md.j2").render(**ctx),
    }
