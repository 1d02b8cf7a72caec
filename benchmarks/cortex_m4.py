"""The generated step cross-compiled for a Cortex-M4F: code size and stack use.

Usage: python benchmarks/cortex_m4.py [--json benchmarks/results_cortex_m4.json] [--install] [devices...]

Each device's admittance controller is generated with ``--scalar float`` and compiled with Debian's
``arm-none-eabi-gcc`` (``-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -O2``; packages
``gcc-arm-none-eabi`` and ``libnewlib-arm-none-eabi``, installed with ``--install`` when missing and
run as root; otherwise the benchmark says so and skips).  Reported: the object's text/data/bss
(``arm-none-eabi-size``), the size of a linked image that calls ``<prefix>_step`` (newlib-nano,
``nosys.specs``: the controller plus the libm functions it uses and the C runtime), and the
worst-case stack of ``<prefix>_step`` from GCC's call graph (``-fcallgraph-info=su``: the
deepest path of static frame sizes; the generated code has no recursion and no dynamic stack).
Instructions per step under QEMU are not measured (no Cortex-M harness yet).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
GCC = "arm-none-eabi-gcc"
FLAGS = ["-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-O2", "-std=c99",
         "-ffunction-sections", "-fdata-sections"]
MAIN = r"""
#include "%(prefix)s.h"
volatile float sink;
int main(void) {
    static %(prefix)s_params p; static %(prefix)s_state s;
    hg_real q[%(PREFIX)s_NQ] = { %(q0)s }, qd[%(PREFIX)s_NQ] = { 0 }, fh[%(PREFIX)s_NX] = { 0 }, tau[%(PREFIX)s_NQ];
    %(prefix)s_default_params(&p);
    %(prefix)s_init(&s, &p);
    for (int k = 0; k < 10; ++k) { %(prefix)s_step(&s, &p, q, qd, fh, tau); sink = tau[0]; }
    return 0;
}
"""


def toolchain(install: bool) -> str | None:
    if shutil.which(GCC):
        return shutil.which(GCC)
    if install and hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("apt-get"):
        subprocess.run(["apt-get", "install", "-y", "-q", "gcc-arm-none-eabi", "libnewlib-arm-none-eabi"],
                       capture_output=True)
    return shutil.which(GCC)


def worst_stack(ci_files: list, root: str) -> int | None:
    """Deepest path of static frame sizes from ``root`` in GCC's -fcallgraph-info=su output."""
    size, edges = {}, {}
    for path in ci_files:
        text = open(path).read()
        for m in re.finditer(r'node: \{ title: "([^"]+)" label: "([^"]*)"', text):
            su = re.search(r"(\d+) bytes \((static|dynamic)", m.group(2))
            size[m.group(1)] = int(su.group(1)) if su else 0
        for m in re.finditer(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', text):
            edges.setdefault(m.group(1), []).append(m.group(2))
    start = next((t for t in size if t.endswith(":" + root) or t == root), None)
    if start is None:
        return None

    def depth(node, seen):
        if node in seen:
            raise RuntimeError(f"recursion through {node}")
        return size.get(node, 0) + max((depth(c, seen | {node}) for c in edges.get(node, [])), default=0)

    return depth(start, frozenset())


def measure(device: str) -> dict:
    sys.path.insert(0, ROOT)
    from hapticgen import codegen
    from hapticgen.build import write_files

    files, ctx, par = codegen.generate(device, "admittance", scalar="float")
    prefix = ctx["prefix"]
    with tempfile.TemporaryDirectory() as tmp:
        write_files(files, tmp)
        src = os.path.join(tmp, f"{prefix}.c")
        obj = os.path.join(tmp, f"{prefix}.o")
        subprocess.run([GCC, *FLAGS, "-Wall", "-Wextra", "-Werror", "-fcallgraph-info=su", "-c", src, "-o", obj],
                       check=True, cwd=tmp)
        text, data, bss = subprocess.run(["arm-none-eabi-size", obj], capture_output=True, text=True,
                                         check=True).stdout.splitlines()[1].split()[:3]
        main = os.path.join(tmp, "main.c")
        with open(main, "w") as fh:
            fh.write(MAIN % {"prefix": prefix, "PREFIX": prefix.upper(), "q0": ", ".join(f"{v}f" for v in ctx["start"])})
        elf = os.path.join(tmp, "image.elf")
        link = subprocess.run([GCC, *FLAGS, "-fcallgraph-info=su", "-I", tmp, main, src, "-o", elf,
                               "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections", "-lm"],
                              capture_output=True, text=True, cwd=tmp)
        image = None
        if link.returncode == 0:
            image = int(subprocess.run(["arm-none-eabi-size", elf], capture_output=True, text=True,
                                       check=True).stdout.splitlines()[1].split()[0])
        cis = [os.path.join(tmp, f) for f in os.listdir(tmp) if f.endswith(".ci")]
        stack = worst_stack(cis, f"{prefix}_step")
    return {"device": device, "p": par.p, "text": int(text), "data": int(data), "bss": int(bss),
            "image_text": image, "step_stack_bytes": stack, "link_error": None if image else link.stderr[-500:]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    ap.add_argument("--install", action="store_true", help="apt-get install the toolchain if missing (root)")
    ap.add_argument("devices", nargs="*", default=["pantograph", "planar2r", "phantom3", "hapkit", "puma560"])
    args = ap.parse_args()
    if toolchain(args.install) is None:
        print(f"skipped: {GCC} not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi, or --install)")
        return
    version = subprocess.run([GCC, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    print(f"{version}; {' '.join(FLAGS)}")
    print(f"{'device':12s} {'p':>3s} {'.text':>7s} {'.data':>6s} {'.bss':>5s} {'image':>7s} {'stack of step':>14s}")
    rows = {}
    for d in args.devices:
        r = measure(d)
        rows[d] = r
        img = "-" if r["image_text"] is None else f"{r['image_text']:7d}"
        stk = "-" if r["step_stack_bytes"] is None else f"{r['step_stack_bytes']:10d} B"
        print(f"{d:12s} {r['p']:3d} {r['text']:7d} {r['data']:6d} {r['bss']:5d} {img:>7s} {stk:>14s}", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"toolchain": version, "flags": FLAGS, "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
