"""crater: run or check a scene.

    crater run SCENE.toml [-o OUTDIR] [--set key.path=value ...] [--max-steps N]
    crater check SCENE.toml [--set ...]
    crater study SCENE.toml --vary key.path=v1,v2,... [--vary ...] [--set ...] [-o DIR]

Exit codes: 0 done; 2 the scene is invalid (one line, nothing written; a fixed
run.time_step above the stable step is invalid too); 3 the run became numerically unstable
or left what the model can answer (the message names step, time, where and what: a
particle, node, receiver, the pounder or the energy balance, coupling/guards.py; the
outputs up to the last good state are written).
"""
import argparse
import os
import sys
import time

EXIT_OK, EXIT_INVALID, EXIT_UNSTABLE = 0, 2, 3


def _parser():
    p = argparse.ArgumentParser(prog="crater", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scene")
    r.add_argument("scene")
    r.add_argument("-o", "--outdir", default=None, help="output folder (default runs/SCENE)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, e.g. --set sph.spacing=0.05")
    r.add_argument("--max-steps", type=int, default=None, help="stop after this many steps")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    c = sub.add_parser("check", help="validate a scene and print its plan; run nothing")
    c.add_argument("scene")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    s = sub.add_parser("study", help="run a scene at several values of its keys: accuracy "
                                     "against cost (coupling/study.py)")
    s.add_argument("scene")
    s.add_argument("--vary", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="the values of a key to run (several --vary: every combination)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a key fixed in every variant")
    s.add_argument("-o", "--outdir", default=None, help="study folder (default runs/SCENE_study)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def build(scene_path, overrides):
    """Scene file -> ready Simulation (raises an InputError on bad input, a fixed
    run.time_step above the initial state's stable step among them; writes nothing)."""
    from .build import build_simulation
    from .guards import check_fixed_time_step
    from .scene import load_scene
    sim = build_simulation(load_scene(scene_path, overrides))
    check_fixed_time_step(sim)
    return sim


def _format_warning(message, category, filename, lineno, line=None):
    return f"crater: warning: {message}\n"


def main(argv=None):
    import warnings
    warnings.formatwarning = _format_warning
    args = _parser().parse_args(argv)
    from core.errors import InputError
    if args.command == "study":
        return study(args)
    t0 = time.perf_counter()
    try:
        sim = build(args.scene, args.set)
    except InputError as err:
        from mpi4py import MPI
        if MPI.COMM_WORLD.rank == 0:
            where = f"{err.section}: " if err.section else ""
            print(f"crater: invalid scene: {where}{err}", file=sys.stderr)
        return EXIT_INVALID
    if args.command == "check":
        print(f"scene: {args.scene}" + (f" ({sim.scene.title})" if sim.scene.title else ""))
        from .report import check_lines
        for line in check_lines(sim):
            print(line)
        print("plan:")
        for line in sim.plan.describe():
            print("  " + line)
        print(f"built in {time.perf_counter() - t0:.1f} s")
        from .report import estimated_cost
        print(estimated_cost(sim))
        return EXIT_OK
    return run(sim, args)


def study(args):
    """`crater study`: exit 0 when the study ran (its variants' own outcomes are in
    study.csv), 2 when a variant's scene is invalid or the folder holds another study."""
    from core.errors import InputError

    from .study import parse_vary, run_study
    outdir = args.outdir or os.path.join(
        "runs", os.path.splitext(os.path.basename(args.scene))[0] + "_study")
    try:
        vary = parse_vary(args.vary)
        rows = run_study(args.scene, vary, args.set, outdir, progress=not args.quiet)
    except InputError as err:
        print(f"crater: invalid study: {err}", file=sys.stderr)
        return EXIT_INVALID
    done = sum(r["status"] == "done" for r in rows)
    print(f"study: {done} of {len(rows)} variants done; {outdir}/study.md, study.csv")
    return EXIT_OK


def stage_shares(seconds, least=0.01):
    """'A 41%, B 22%, ..., others 3%': each stage's share of the stages' wall time, largest
    first, those under `least` summed as others."""
    total = sum(seconds.values())
    if total <= 0:
        return "no time measured"
    parts, rest = [], 0.0
    for name, t in sorted(seconds.items(), key=lambda kv: -kv[1]):
        if t / total >= least:
            parts.append(f"{name} {100 * t / total:.0f}%")
        else:
            rest += t
    if rest:
        parts.append(f"others {100 * rest / total:.0f}%")
    return ", ".join(parts)


def run(sim, args):
    from core.errors import RunUnstable

    from .outputs import OutputWriter
    from .progress import Progress
    outdir = args.outdir or os.path.join("runs", os.path.splitext(os.path.basename(args.scene))[0])
    writer = OutputWriter(outdir, sim, field_output=sim.scene.run.field_output)
    root = sim.comm.rank == 0
    progress = None if (args.quiet or not root) else Progress(sim.scene.run.end_time)
    t0 = time.perf_counter()
    try:
        wall = sim.run(writer, progress=progress, max_steps=args.max_steps)
    except RunUnstable as err:
        if progress:
            progress.close()
        summary = writer.finish(sim, time.perf_counter() - t0, status="unstable", message=str(err))
        if root:
            print(f"crater: run unstable: {err}; last good state in {outdir}", file=sys.stderr)
            for name, why in summary["skipped_outputs"].items():
                print(f"crater: not written: {name}: {why}", file=sys.stderr)
        return EXIT_UNSTABLE
    if progress:
        progress.close()
    summary = writer.finish(sim, wall)
    if root:
        mom = summary["momentum_error"]
        print(f"done: {summary['steps']} steps to t = {summary['final_time']:.4g} s in "
              f"{wall:.1f} s on {summary['ranks']} rank(s); energy error "
              f"{summary['energy_error']:.2e}, momentum error "
              f"{'not tracked' if mom is None else f'{mom:.2e}'}; outputs in {outdir}")
        print("stages: " + stage_shares(summary["stage_seconds"]))
        if summary["particles_outside"]:
            print(f"crater: warning: {summary['particles_outside']} particle(s) thrown farther "
                  "from the domain than its size (the farthest "
                  f"{summary['farthest_outside']:.3g} m off); summary.json: particles_outside",
                  file=sys.stderr)
        if summary.get("near_field_warning"):
            print(f"crater: warning: {summary['near_field_warning']}", file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
