"""Rendering: the template context (:mod:`hapticgen.codegen.context`) through the Jinja2 templates.

Reads the templates and the runtime C files, writes nothing.  The fixed C that is the same for every device
lives in real C files, ``runtime/hg_*.h`` next to this module (see ``runtime/README.md``):
:func:`runtime_sources` reads them and :func:`render` passes their bodies to the templates as ``runtime``, a
dict file name -> text that ``source.c.j2`` inserts verbatim with ``{{ runtime["hg_linalg.h"] }}``, so the
generated source stays one self-contained file.
"""

from __future__ import annotations

import os

import jinja2

from .ctext import c_comment


def template_dir() -> str:
    """The Jinja2 templates: ``templates/`` of a source checkout, else ``hapticgen/templates`` of a wheel."""
    pkg = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))   # hapticgen/
    for d in (os.path.join(os.path.dirname(pkg), "templates"), os.path.join(pkg, "templates")):
        if os.path.isfile(os.path.join(d, "source.c.j2")):
            return d
    raise FileNotFoundError(f"hapticgen templates not found next to {pkg} (broken installation?)")


#: the line that ends a runtime file's documentation: the lines after it are what the generated source receives
RUNTIME_BODY = "/* HG_RUNTIME_BODY: the lines below are copied verbatim into the generated <prefix>.c */"


def runtime_dir() -> str:
    """The runtime C files: ``hapticgen/codegen/runtime`` (the same in a source checkout and a wheel)."""
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "runtime")


def runtime_sources() -> dict:
    """File name -> the C the templates insert for every ``runtime/*.h``.

    That is the text after the file's ``RUNTIME_BODY`` line (its header comment stays out of the generated
    source), without the last newline: the template's line that inserts it supplies that.
    """
    d = runtime_dir()
    out = {}
    for name in sorted(n for n in os.listdir(d) if n.endswith(".h")):
        with open(os.path.join(d, name), encoding="utf-8") as fh:
            lines = fh.read().split("\n")
        if lines.count(RUNTIME_BODY) != 1 or lines[-1] != "":
            raise ValueError(f"{os.path.join(d, name)}: needs exactly one line {RUNTIME_BODY!r} and a final newline")
        out[name] = "\n".join(lines[lines.index(RUNTIME_BODY) + 1:-1])
    if not out:
        raise FileNotFoundError(f"hapticgen runtime C files not found in {d} (broken installation?)")
    return out


def _env() -> jinja2.Environment:
    """The templates' environment, with the filter ``c_comment`` (:func:`~hapticgen.codegen.ctext.c_comment`) that
    every text from the device file or the options goes through before it is printed into a comment."""
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(template_dir()), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)
    env.filters["c_comment"] = c_comment
    return env


def render_example(ctx: dict) -> str:
    """``example_main.c``: the controller in a fixed-rate loop against the generated plant."""
    return _env().get_template("example_main.c.j2").render(**ctx)


def render_sim(ctx: dict) -> dict:
    """``<prefix>_sim.c``: the closed-loop simulator driver (not part of the embeddable output)."""
    return {f"{ctx['prefix']}_sim.c": _env().get_template("sim.c.j2").render(**ctx)}


def render(ctx: dict) -> dict:
    """Render the templates: file name -> text (nothing is written)."""
    env = _env()
    p = ctx["prefix"]
    return {
        f"{p}.h": env.get_template("header.h.j2").render(**ctx),
        f"{p}.c": env.get_template("source.c.j2").render(**ctx, runtime=runtime_sources()),
        "CMakeLists.txt": env.get_template("CMakeLists.txt.j2").render(**ctx),
        "README.md": env.get_template("README.md.j2").render(**ctx),
    }
