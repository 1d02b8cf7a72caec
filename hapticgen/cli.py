"""Command-line interface: ``hapticgen verify | devices``."""

from __future__ import annotations

import argparse
import sys
import time


def _progress_printer(stream=sys.stderr):
    start = time.perf_counter()

    def progress(stage: str, seconds: float) -> None:
        print(f"  [{time.perf_counter() - start:6.2f} s] {stage} ({seconds:.2f} s)", file=stream, flush=True)

    return progress


def cmd_devices(args) -> int:
    from .device import builtin_devices

    for name, desc in builtin_devices().items():
        print(f"{name:12s} {desc}")
    return 0


def cmd_verify(args) -> int:
    from .device import load_device
    from .dynamics import derive
    from .properties import verify

    t0 = time.perf_counter()
    progress = None if args.quiet else _progress_printer()
    dev = load_device(args.device)
    if progress:
        print(f"verifying {dev.name} ({dev.source})", file=sys.stderr)
    dyn = derive(dev, progress=progress, cache=not args.no_cache)
    t_derive = time.perf_counter() - t0
    report = verify(dyn, samples=args.samples, seed=args.seed, progress=progress)
    ok = report.ok
    text = report.format().split("\n")
    # Property III (parameterization stage), inserted before the timing lines
    from .parameterization import format_property_iii, parameterize, property_iii_residual

    t3 = time.perf_counter()
    extra = []
    variants = [dict(space="joint", hand=False, friction=False, model="device"), dict()]
    for kw in variants:
        par = parameterize(dyn, **kw)
        res = property_iii_residual(par)
        ok = ok and res < 1e-9 and not par.verification.startswith("EXACT CHECK FAILED")
        extra.append(format_property_iii(par, res))
    if progress:
        progress("property III", time.perf_counter() - t3)
    text = text[:-2] + extra + text[-2:-1] + ["result: " + ("all properties hold" if ok else "PROPERTY FAILURE")]
    print("\n".join(text))
    print(f"derivation {t_derive:.2f} s" + (" (from cache)" if dyn.timings.get("cached") else "")
          + f", total {time.perf_counter() - t0:.2f} s")
    return 0 if ok else 1


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="hapticgen", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("devices", help="list the built-in device library")
    d.set_defaults(func=cmd_devices)
    v = sub.add_parser("verify", help="derive the dynamics and print the property report")
    v.add_argument("device", help="a .urdf or .yaml file, or a built-in device name")
    v.add_argument("--samples", type=int, default=800, help="workspace configurations for the bounds")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--no-cache", action="store_true", help="derive again even if a cached model exists")
    v.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    v.set_defaults(func=cmd_verify)
    return p


def main(argv=None) -> int:
    from .errors import HapticgenError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except HapticgenError as exc:
        print(f"hapticgen: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"hapticgen: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
