"""Command-line interface: ``hapticgen devices | verify | generate | simulate | zwidth | certify | show | regenerate``.

A thin layer over the pipeline: it parses, calls one stage, prints and writes files.  The stages are
imported inside the commands so that ``hapticgen --help`` does not load sympy, the compiler or matplotlib.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from . import cli_args as ca
from . import cli_show
from .control.options import CONTROLLERS, MODELS, SCALARS, SIMULATED_MODELS


def cmd_devices(args: argparse.Namespace) -> int:
    """``hapticgen devices``: the built-in library, one line each."""
    from .device import builtin_devices

    for name, desc in builtin_devices().items():
        print(f"{name:12s} {desc}")
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    """``hapticgen verify``: the property report; exit 1 if a property fails."""
    from .cli_derive import derive
    from .device import load_device
    from .pipeline import property_iii_sections
    from .properties import verify

    t0 = time.perf_counter()
    progress = ca.progress_printer(args, ca.VERIFY, after=0.0)
    dev = load_device(args.device)
    if progress:
        print(f"verifying {dev.name} ({dev.source})", file=sys.stderr)
    dyn = derive(dev, progress=progress, cache=not args.no_cache, limits=ca.limits(args))
    t_derive = time.perf_counter() - t0
    report = verify(dyn, samples=args.samples, seed=args.seed, progress=progress)
    t3 = time.perf_counter()
    sections, sections_ok = property_iii_sections(dyn)
    if progress:
        progress("property III", time.perf_counter() - t3)
    print(report.format(sections, sections_ok))
    cli_show.verify_plots(dyn, args)
    print(f"derivation {t_derive:.2f} s" + (" (from cache)" if dyn.timings.get("cached") else "")
          + f", total {time.perf_counter() - t0:.2f} s")
    return 0 if report.ok and sections_ok else 1


def cmd_generate(args: argparse.Namespace) -> int:
    """``hapticgen generate``: the C files (compiled first with ``--compile``, so a failure writes nothing)."""
    from .build import compile_shared, write_files
    from .cli_derive import derive
    from .control.options import options_for, parse_assignments
    from .pipeline import generate

    t0 = time.perf_counter()
    options = options_for(args.controller, **parse_assignments(args.set, args.controller))
    dyn = derive(args.device, progress=(progress := ca.progress_printer(args, ca.GENERATE)), limits=ca.limits(args))
    options, notes, report, ok = _certify_for_generate(args, dyn, options)
    if not ok:
        return 1
    files, ctx, par = generate(dyn, controller=args.controller, model=args.model, scalar=args.scalar,
                               prefix=args.prefix, closed_form=not args.newton_loops, options=options, notes=notes,
                               progress=progress)
    if report:
        files["CERTIFICATE.txt"] = "\n".join(report) + "\n"
    if args.example:
        files["example_main.c"] = example_program(ctx)
    if args.compile:
        # compile before touching the output directory: on a failure it stays as it was
        import os
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            write_files(files, tmp)
            compile_shared([os.path.join(tmp, f"{ctx['prefix']}.c")], os.path.join(tmp, "lib.so"), include=tmp)
    written = write_files(files, args.output)
    print(f"device      {ctx['device']} ({ctx['source']})")
    print(f"controller  {ctx['controller']}, model {ctx['model']} in {ctx['space']} space, scalar {ctx['scalar']}")
    print(f"parameters  p = {ctx['np']} ({', '.join(ctx['theta_names'])})")
    print(f"operations  {ctx['ops_total']} after CSE (" + ", ".join(f"{k} {v}" for k, v in ctx["ops"].items()) + ")")
    if ctx["closed"]:
        print(f"loops       {ctx['loop_solver']}")
    for w in written:
        print(f"wrote       {w}")
    if args.compile:
        print("compiled    ok (cc -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Werror)")
    print(f"time        {time.perf_counter() - t0:.2f} s")
    return 0


def _certify_for_generate(args: argparse.Namespace, dyn, options) -> tuple:
    """The quick certificate of ``generate``: (options, header notes, report lines, go on?)."""
    import dataclasses

    from .sim.tool_mass import certifiable, choose_tool_mass

    if args.no_certify:
        return options, [], [], True
    why = certifiable(dyn, args.controller, args.model)
    if why:
        print(f"certificate skipped: {why}")
        return options, [], [], True
    choice = choose_tool_mass(dyn, dyn, args.controller, args.model, options, keep=args.keep_tool_mass)
    report = choice.format()
    print("\n".join(report))
    notes = []
    if choice.chosen is None:
        msg = choice.rejection()
        if not args.force:
            print(f"error: {msg}; nothing written (--force writes it anyway, --no-certify skips the check)",
                  file=sys.stderr)
            return options, [], report, False
        notes.append(f"generated with --force although {msg}")
    elif choice.raised:
        notes.append(f"m_tool raised from {choice.requested:g} kg to {choice.chosen:g} kg by the certificate for the "
                     "declared hand range (CERTIFICATE.txt; --keep-tool-mass keeps the request)")
        options = dataclasses.replace(options, m_tool=choice.chosen)
    return options, notes, report, True


def cmd_regenerate(args: argparse.Namespace) -> int:
    """``hapticgen regenerate``: the checked-in ``generated/`` tree."""
    import os

    from .build import write_files
    from .builtins import render_all

    files = render_all()
    by_dir: dict = {}
    for rel, text in files.items():
        d, _, name = rel.rpartition("/")
        by_dir.setdefault(d, {})[name] = text
    for d, group in sorted(by_dir.items()):
        write_files(group, os.path.join(args.output, d) if d else args.output)
    print(f"wrote {len(files)} files under {args.output}")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    """``hapticgen simulate``: one closed-loop experiment, its metrics, CSV and PNG."""
    import os

    import numpy as np

    from .sim import experiments as ex
    from .sim import plots
    from .sim.simulate import Hand, PlantEffects, Sensors

    if args.scenario not in ex.SCENARIOS:
        raise ValueError(f"unknown scenario {args.scenario!r}: expected one of {', '.join(ex.SCENARIOS)}")
    sc = ex.SCENARIOS[args.scenario]
    t0 = time.perf_counter()
    progress = ca.progress_printer(args, (), after=0.0)
    sim = ex.simulator(args.device, sc.controller, args.model, **ca.derivation(args))
    t1 = time.perf_counter()
    if progress:
        progress(f"generated and compiled the {sc.controller} controller and the simulator", t1 - t0)
    overrides = {k: v for k, v in (("k_wall", args.k_wall), ("b_wall", args.b_wall)) if v is not None}
    hand = sc.hand if args.hand_mass is None else Hand((args.hand_mass,) * sim.ctx["nx"], sc.hand.damping,
                                                        sc.hand.stiffness)
    sensors = Sensors(counts_per_rev=args.counts, exact_velocity=args.exact_velocity, delay=args.delay,
                      force_noise=args.force_noise, motor_encoders=not args.joint_encoders)
    theta = None
    if args.plant_mass_scale != 1.0:
        names = sim.ctx["plant_theta_names_flat"]
        friction = ("fv_", "bm_")   # joint and motor viscous friction: not masses
        theta = [v if n.startswith(friction) else v * args.plant_mass_scale for n, v in zip(names, sim.nominal_theta)]
    res, m = ex.run(sc, sim, overrides=overrides, hand=hand, sensors=sensors, plant_theta=theta,
                    duration=args.duration, effects=PlantEffects(amplifier_tau=args.amplifier_tau))
    if progress:
        progress(f"simulated {res.t[-1] + res.t[1]:g} s at {1.0 / res.t[1]:g} Hz", time.perf_counter() - t1)
    header, data = plots.run_table(res)
    fig = plots.run_figure(res, sim, sc)   # table and figure first: an error in them writes nothing
    os.makedirs(args.output, exist_ok=True)
    csv, png = (os.path.join(args.output, f"{sc.name}.{ext}") for ext in ("csv", "png"))
    np.savetxt(csv, data, delimiter=",", header=header, comments="", fmt="%.9g")
    ca.save_figure(fig, png, dpi=90)
    print(f"scenario    {sc.name}: {sc.description}")
    print(f"controller  {sc.controller}, model {sim.ctx['model']}, device {sim.ctx['device']}")
    for k, v in m.items():
        print(f"  {k:20s} {v:.6g}" if isinstance(v, float) else f"  {k:20s} {v}")
    print(f"wrote       {csv}\nwrote       {png}")
    print(f"time        {time.perf_counter() - t0:.2f} s")
    return 0


def cmd_zwidth(args: argparse.Namespace) -> int:
    """``hapticgen zwidth``: the Z-width map of the linearized sampled loop (CSV, PNG)."""
    import os

    import numpy as np

    from .sim import analysis as an
    from .sim import experiments as ex
    from .sim import plots
    from .sim.simulate import PlantEffects, Sensors

    scenario = {"coupler": "coupler", "admittance": "wall", "impedance": "impedance"}[args.controller]
    t0 = time.perf_counter()
    sim = ex.simulator(args.device, args.controller, args.model, **ca.derivation(args))
    c = sim.controller
    c.default_params()
    b_hi = args.b_max if args.b_max is not None else 3.0 * max(float(c.params.b_wall), 10.0)
    ks = np.geomspace(args.k_min, args.k_max, args.n)
    bs = np.linspace(0.0, b_hi, args.n)
    sensors = Sensors(counts_per_rev=0, delay=args.delay, exact_velocity=args.exact_velocity)
    effects = PlantEffects(amplifier_tau=args.amplifier_tau)
    t1 = time.perf_counter()
    rho, _ = an.zwidth_map(sim, ks, bs, scenario=scenario, sensors=sensors, effects=effects, jobs=args.jobs or None,
                           scheduler=args.scheduler)
    t2 = time.perf_counter()
    stem = os.path.join(args.output, f"zwidth_{args.device if os.path.sep not in args.device else 'device'}"
                                     f"_{args.controller}")
    header, data = plots.zwidth_table(ks, bs, rho)
    title = f"{args.device}, {args.controller} ({sim.ctx['model']}): stable (green), linearized loop"
    fig = plots.zwidth_figure(ks, bs, rho, title)   # table and figure first: an error in them writes nothing
    os.makedirs(args.output, exist_ok=True)
    np.savetxt(stem + ".csv", data, delimiter=",", header=header, comments="", fmt="%.9g")
    ca.save_figure(fig, stem + ".png", dpi=120)
    print(f"device      {args.device}, controller {args.controller}, model {sim.ctx['model']}")
    print(f"grid        {args.n} x {args.n}: k {args.k_min:g} .. {args.k_max:g} N/m (log), b 0 .. {b_hi:g} N s/m")
    print(f"loop        delay {args.delay}, velocity {'exact' if args.exact_velocity else 'estimate'}, "
          f"amplifier {args.amplifier_tau:g} s")
    print(f"stable      {100.0 * np.mean(rho < 1.0):.1f} % of the grid")
    print(f"wrote       {stem}.csv\nwrote       {stem}.png")
    print(f"time        compile {t1 - t0:.1f} s, map {t2 - t1:.1f} s")
    return 0


def cmd_certify(args: argparse.Namespace) -> int:
    """``hapticgen certify``: the linearized loop over workspace points x hands x delays x walls; exit 1 on FAIL."""
    import os

    import numpy as np

    from .pipeline import derive
    from .sim import experiments as ex
    from .sim import plots
    from .sim.certificate import certify

    sim = ex.simulator(args.device, args.controller, args.model, **ca.derivation(args))
    dyn = derive(args.device, limits=ca.limits(args))
    cert = certify(sim, dyn, n_points=args.points, hand_masses=args.hand_mass, n_hands=args.hands,
                   delays=tuple(range(args.delay[0], args.delay[1] + 1)), stiffnesses=tuple(args.k), b_wall=args.b_wall,
                   confirm=args.confirm, jobs=args.jobs or None, scheduler=args.scheduler)
    stem = os.path.join(args.output, f"certificate_{sim.ctx['device']}_{args.controller}_{args.model}")
    header, data = cert.table()
    title = f"{sim.ctx['device']}, {args.controller} ({args.model}): {'PASS' if cert.passed else 'FAIL'}"
    fig = plots.certificate_figure(cert, title)   # table and figure first: an error in them writes nothing
    os.makedirs(args.output, exist_ok=True)
    np.savetxt(stem + ".csv", data, delimiter=",", header=header, comments="", fmt="%.9g")
    ca.save_figure(fig, stem + ".png", dpi=120)
    print(cert.format())
    print(f"wrote       {stem}.csv\nwrote       {stem}.png")
    return 0 if cert.passed else 1


def example_program(ctx: dict) -> str:
    """A small fixed-rate embedding example: the controller against the generated plant model."""
    from .codegen.render import render_example

    return render_example(ctx)


def _certify_parser(sub: argparse._SubParsersAction) -> None:
    """The ``certify`` subcommand's arguments."""
    c = sub.add_parser("certify", help="stability certificate of the linearized sampled loop over workspace points, "
                                       "hand masses, delays and walls (CSV, PNG; exit 1 on FAIL)")
    c.add_argument("device", help="a .urdf or .yaml file, or a built-in device name")
    c.add_argument("--controller", choices=CONTROLLERS, default="admittance")
    c.add_argument("--model", choices=SIMULATED_MODELS, default="full")
    c.add_argument("-o", "--output", type=ca.output_dir, default="certificate", help="output directory (CSV, PNG)")
    c.add_argument("--points", type=ca.count, default=10, help="workspace points")
    c.add_argument("--hand-mass", type=ca.value_range(float, 0.0, "kg"), default="0.05:0.5",
                   help="hand-mass range LO:HI [kg per axis]")
    c.add_argument("--hands", type=ca.count, default=5, help="hand masses in the range (geometric)")
    c.add_argument("--delay", type=ca.value_range(int, 0, "samples"), default="1",
                   help="computation delays LO:HI [samples]")
    c.add_argument("--k", type=ca.positive, nargs="+", default=[10000.0, 16000.0], help="wall stiffnesses [N/m]")
    c.add_argument("--b-wall", type=ca.nonnegative, default=300.0, help="wall damping [N s/m]")
    c.add_argument("--confirm", type=ca.nonnegative_int, default=4, help="points re-run in the nonlinear simulation")
    c.add_argument("--jobs", type=ca.nonnegative_int, default=1, help="local worker processes (0: one per core)")
    c.add_argument("--scheduler", help="address of a Dask distributed scheduler (needs hapticgen[dask])")
    c.set_defaults(func=cmd_certify)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = argparse.ArgumentParser(prog="hapticgen", description=__doc__)
    p.add_argument("--debug", action="store_true", help="show the traceback of an unexpected error")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("devices", help="list the built-in device library")
    d.set_defaults(func=cmd_devices)
    v = sub.add_parser("verify", help="derive the dynamics and print the property report")
    v.add_argument("device", help="a .urdf or .yaml file, or a built-in device name")
    v.add_argument("--samples", type=ca.samples, default=400, help="workspace configurations for the bounds (>= 1)")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--no-cache", action="store_true", help="derive again even if a cached model exists")
    v.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    v.add_argument("--plots", type=ca.atomic_output_dir, metavar="DIR", help="also write the figures of show into DIR")
    v.set_defaults(func=cmd_verify)
    g = sub.add_parser("generate", help="generate the C controller for a device")
    g.add_argument("device", help="a .urdf or .yaml file, or a built-in device name")
    g.add_argument("-o", "--output", type=ca.atomic_output_dir, required=True,
                   help="output directory (written atomically)")
    g.add_argument("--controller", choices=CONTROLLERS, default="admittance")
    g.add_argument("--model", choices=MODELS, default="full")
    g.add_argument("--scalar", choices=SCALARS, default="double")
    g.add_argument("--prefix", type=ca.prefix, help="C prefix (default: the device name)")
    g.add_argument("--newton-loops", action="store_true",
                   help="solve loop closures by Newton's method even where a closed form exists")
    g.add_argument("--example", action="store_true", help="also write example_main.c (fixed-rate loop vs plant)")
    g.add_argument("--compile", action="store_true", help="compile the generated source as a check")
    g.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a controller option's compiled default (repeatable; docs/controllers.md lists them)")
    g.add_argument("--no-certify", action="store_true", help="skip the quick stability certificate")
    g.add_argument("--force", action="store_true", help="write a controller the certificate rejects")
    g.add_argument("--keep-tool-mass", action="store_true", help="keep m_tool where the certificate would raise it")
    g.set_defaults(func=cmd_generate)
    s = sub.add_parser("simulate", help="run one of the paper's experiments in closed loop (CSV, PNG, metrics)")
    s.add_argument("scenario", help="free, chirp, wall, constraint, tapping, sliding, double_mass, impedance, "
                                     "impedance_free, coupler")
    s.add_argument("--device", default="pantograph")
    s.add_argument("--model", choices=SIMULATED_MODELS, default="full")
    s.add_argument("--duration", type=ca.duration,
                   help=f"seconds, {ca.DURATION_MIN:g} to {ca.DURATION_MAX:g} (default: the scenario's)")
    s.add_argument("--k-wall", type=ca.nonnegative)
    s.add_argument("--b-wall", type=ca.nonnegative)
    s.add_argument("--hand-mass", type=ca.hand_mass, help="hand mass per axis [kg] (default: the scenario's, 0.1)")
    s.add_argument("--delay", type=int, choices=range(9), default=1, metavar="0..8", help="computation delay [samples]")
    s.add_argument("--amplifier-tau", type=ca.nonnegative, default=0.0, help="first-order amplifier lag [s] (0: ideal)")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    s.add_argument("--counts", type=ca.nonnegative, default=20000.0, help="encoder counts/rev (0: no quantization)")
    s.add_argument("--exact-velocity", action="store_true", help="controller gets the plant's exact velocity")
    s.add_argument("--joint-encoders", action="store_true", help="encoders on the joints, not on the drives' motors")
    s.add_argument("--force-noise", type=ca.nonnegative, default=0.0, help="force-sensor noise std [N]")
    s.add_argument("--plant-mass-scale", type=ca.positive, default=1.0, help="plant inertial parameters x this factor")
    s.add_argument("-o", "--output", type=ca.output_dir, default="sim_out")
    s.set_defaults(func=cmd_simulate)
    z = sub.add_parser("zwidth", help="Z-width map: stability of the linearized sampled loop over (k_wall, b_wall)")
    z.add_argument("device", help="a .urdf or .yaml file, or a built-in device name")
    z.add_argument("--controller", choices=CONTROLLERS, default="coupler")
    z.add_argument("--model", choices=SIMULATED_MODELS, default="full")
    z.add_argument("-o", "--output", type=ca.output_dir, required=True, help="output directory (CSV and PNG)")
    z.add_argument("--n", type=ca.grid_points, default=40, help=f"grid points per axis (2 to {ca.ZWIDTH_N_MAX})")
    z.add_argument("--k-min", type=ca.positive, default=500.0)
    z.add_argument("--k-max", type=ca.positive, default=200000.0)
    z.add_argument("--b-max", type=ca.nonnegative, help="default: 3 x the controller's default wall damping")
    z.add_argument("--delay", type=int, choices=range(9), default=1, metavar="0..8")
    z.add_argument("--exact-velocity", action="store_true", help="no velocity estimate in the loop")
    z.add_argument("--amplifier-tau", type=ca.nonnegative, default=0.0, help="first-order amplifier lag [s]")
    z.add_argument("--jobs", type=ca.nonnegative_int, default=1,
                   help="local worker processes for the stiffness columns (0: one per core)")
    z.add_argument("--scheduler", help="address of a Dask distributed scheduler to run the columns on "
                                       "(needs hapticgen[dask])")
    z.set_defaults(func=cmd_zwidth)
    _certify_parser(sub)
    cli_show.add_parser(sub)
    r = sub.add_parser("regenerate", help="regenerate the checked-in generated/ tree of the built-in devices")
    r.add_argument("-o", "--output", type=ca.atomic_output_dir, default="generated")
    r.set_defaults(func=cmd_regenerate)
    ca.add_limit_options(sub)
    for command in sub.choices.values():   # --debug after the subcommand too
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: run one subcommand; exit 2 with a message on bad input (a value is checked when parsed), 1
    with a message and a hint on an unexpected error (the traceback with ``--debug``)."""
    from .errors import HapticgenError

    args = ca.parse(build_parser(), argv)
    if isinstance(args, int):   # --help, or a usage error (its message printed)
        return args
    try:
        return args.func(args)
    except (HapticgenError, FileNotFoundError, ValueError) as exc:
        if args.debug:
            raise
        print(f"hapticgen: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hapticgen: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.debug:
            raise
        print(f"hapticgen: error: {type(exc).__name__}: {exc}\n{ca.BUG_HINT}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
