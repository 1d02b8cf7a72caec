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

Instructions per step: if ``qemu-system-arm`` is present (package ``qemu-system-arm``, also installed
by ``--install``), the same float step runs bare-metal on QEMU's ``mps2-an386`` machine (a Cortex-M4
with FPU; vector table, FPU enable and semihosting output in the harness below, no C runtime) with
``-icount shift=0``, where every guest instruction advances virtual time by the same amount.
SysTick, read around 2,000 calls of ``<prefix>_step`` (a slow joint ramp, as a real loop sees), is
calibrated in the same run against a loop of known length (200,000 instructions), and the empty
loop is subtracted.  These are *instructions*, not cycles: QEMU does not model the M4's pipeline
(divisions and square roots take 14 cycles on the real core, loads 2, most FPU operations 1).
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


QEMU_LD = """
MEMORY { CODE (rx) : ORIGIN = 0x00000000, LENGTH = 4M
         RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M }
ENTRY(reset_handler)
SECTIONS {
  .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) . = ALIGN(4); } > CODE
  .ARM.exidx : { *(.ARM.exidx*) } > CODE
  .data : { *(.data*) . = ALIGN(4); } > RAM
  .bss (NOLOAD) : { __bss_start = .; *(.bss*) *(COMMON) . = ALIGN(4); __bss_end = .; } > RAM
  end = .;
  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
"""
QEMU_MAIN = r"""
#include "%(prefix)s.h"
#define SYST_CSR (*(volatile unsigned *)0xE000E010)
#define SYST_RVR (*(volatile unsigned *)0xE000E014)
#define SYST_CVR (*(volatile unsigned *)0xE000E018)
#define CPACR (*(volatile unsigned *)0xE000ED88)
extern unsigned __bss_start, __bss_end, __stack_top;
int main(void);
void reset_handler(void);
__attribute__((section(".vectors"), used)) static const void *vectors[2] = { &__stack_top, reset_handler };
static int semihost(int op, const void *arg)
{
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}
static void put(const char *s) { semihost(0x04, s); }
static void putu(unsigned long v)
{
    char b[24]; int i = 22; b[23] = 0;
    do { b[i--] = (char)('0' + v %% 10); v /= 10; } while (v);
    put(b + i + 1);
}
void reset_handler(void)
{
    for (unsigned *p = &__bss_start; p < &__bss_end; ++p) *p = 0;
    CPACR |= 0xFu << 20;   /* FPU on */
    __asm__ volatile("dsb\n isb");
    main();
    static const unsigned args[2] = { 0x20026, 0 };   /* SYS_EXIT, ADP_Stopped_ApplicationExit */
    semihost(0x18, args);
    for (;;) {}
}
__attribute__((noinline)) static void spin(unsigned n) { __asm__ volatile("1: subs %%0, %%0, #1\n bne 1b" : "+r"(n)); }
static unsigned elapsed(unsigned t0) { return (t0 - SYST_CVR) & 0xFFFFFFu; }   /* SysTick counts down */
static %(prefix)s_params p;
static %(prefix)s_state s;
int main(void)
{
    SYST_RVR = 0xFFFFFF; SYST_CVR = 0; SYST_CSR = 5;
    unsigned t = SYST_CVR;
    spin(100000);                       /* 2 instructions per turn: 200,000 */
    const unsigned cal = elapsed(t);
    %(prefix)s_default_params(&p);
    %(prefix)s_init(&s, &p);
    hg_real q[%(PREFIX)s_NQ] = { %(q0)s }, qd[%(PREFIX)s_NQ] = { 0 }, fh[%(PREFIX)s_NX] = { 0 }, tau[%(PREFIX)s_NQ];
    for (int i = 0; i < %(PREFIX)s_NQ; ++i) qd[i] = 0.02f;
    unsigned faults = 0;
    t = SYST_CVR;
    for (unsigned k = 0; k < 2000; ++k) {
        for (int i = 0; i < %(PREFIX)s_NQ; ++i) q[i] += 1e-5f;
        faults += %(prefix)s_step(&s, &p, q, qd, fh, tau) != 0;
    }
    const unsigned st = elapsed(t);
    t = SYST_CVR;
    for (unsigned k = 0; k < 2000; ++k) {
        for (int i = 0; i < %(PREFIX)s_NQ; ++i) q[i] += 1e-5f;
        __asm__ volatile("" : : "r"(q[0]) : "memory");
    }
    const unsigned ov = elapsed(t);
    put("cal "); putu(cal); put(" step "); putu(st); put(" loop "); putu(ov); put(" faults "); putu(faults); put("\n");
    return 0;
}
"""


def qemu_instructions(tmp: str, prefix: str, ctx: dict, src: str) -> dict | None:
    """Instructions per ``<prefix>_step`` on QEMU's mps2-an386 (Cortex-M4F), or None without QEMU."""
    if not shutil.which("qemu-system-arm"):
        return None
    with open(os.path.join(tmp, "qemu.ld"), "w") as fh:
        fh.write(QEMU_LD)
    main = os.path.join(tmp, "qemu_main.c")
    with open(main, "w") as fh:
        fh.write(QEMU_MAIN % {"prefix": prefix, "PREFIX": prefix.upper(),
                              "q0": ", ".join(f"{v}f" for v in ctx["start"])})
    elf = os.path.join(tmp, "qemu.elf")
    subprocess.run([GCC, *FLAGS, "-I", tmp, main, src, "-T", os.path.join(tmp, "qemu.ld"), "-nostartfiles",
                    "--specs=nano.specs", "--specs=nosys.specs", "-Wl,--gc-sections", "-lm", "-o", elf],
                   check=True, capture_output=True, cwd=tmp)
    out = subprocess.run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting", "-icount", "shift=0",
                          "-kernel", elf], capture_output=True, text=True, timeout=120)
    out = out.stdout + out.stderr   # semihosting output goes to either, by QEMU version
    m = re.search(r"cal (\d+) step (\d+) loop (\d+) faults (\d+)", out)
    if m is None:
        raise RuntimeError(f"unexpected QEMU output: {out[-300:]!r}")
    cal, st, ov, faults = (int(g) for g in m.groups())
    return {"instructions_per_step": round((st - ov) * 200000 / cal / 2000), "faults": faults,
            "machine": "mps2-an386", "icount": "shift=0", "calls": 2000}


def toolchain(install: bool) -> str | None:
    if shutil.which(GCC):
        return shutil.which(GCC)
    if install and hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("apt-get"):
        subprocess.run(["apt-get", "install", "-y", "-q", "gcc-arm-none-eabi", "libnewlib-arm-none-eabi",
                        "qemu-system-arm"], capture_output=True)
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
    from hapticgen import pipeline
    from hapticgen.build import write_files

    files, ctx, par = pipeline.generate(device, "admittance", scalar="float")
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
        qemu = qemu_instructions(tmp, prefix, ctx, src)
    return {"device": device, "p": par.p, "text": int(text), "data": int(data), "bss": int(bss),
            "image_text": image, "step_stack_bytes": stack, "link_error": None if image else link.stderr[-500:],
            "qemu": qemu}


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
    if not shutil.which("qemu-system-arm"):
        print("instructions per step: skipped (qemu-system-arm not found; apt-get install qemu-system-arm, or --install)")
    print(f"{'device':12s} {'p':>3s} {'.text':>7s} {'.data':>6s} {'.bss':>5s} {'image':>7s} {'stack of step':>14s}"
          f" {'instr/step (QEMU)':>18s}")
    rows = {}
    for d in args.devices:
        r = measure(d)
        rows[d] = r
        img = "-" if r["image_text"] is None else f"{r['image_text']:7d}"
        stk = "-" if r["step_stack_bytes"] is None else f"{r['step_stack_bytes']:10d} B"
        ins = "-" if r["qemu"] is None else f"{r['qemu']['instructions_per_step']:d}"
        if r["qemu"] is not None and r["qemu"]["faults"]:
            ins += f" ({r['qemu']['faults']} faults)"
        print(f"{d:12s} {r['p']:3d} {r['text']:7d} {r['data']:6d} {r['bss']:5d} {img:>7s} {stk:>14s} {ins:>18s}",
              flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"toolchain": version, "flags": FLAGS, "rows": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
