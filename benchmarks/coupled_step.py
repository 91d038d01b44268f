"""Wall time per coupled step of the crater scene, split into SPH, far field and exchange;
prints a table.

    /usr/bin/python3 benchmarks/coupled_step.py [--steps 200] [--set key=value ...]

It builds scenes/dr_crater.toml (with the overrides given, e.g. the paper's resolution as in
README), runs `--steps` steps and times every stage of the plan. The stages fall into three
groups: exchange (BandForcesToFarField, BandKinematics: the transition band's forces onto
the nodes and its particles' kinematics), far field (FarFieldTimeStep, FarFieldStep) and SPH
(all the others, the pounder's contact included). Setup (mesh, band calibration, numba
compile on a first run) is reported apart. The wall time to end_time is estimated with
the dt of the timed steps; after the impact the real run takes smaller steps (at 48 mm,
3,780 steps, not 2,610). Not a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

EXCHANGE = {"BandForcesToFarField", "BandKinematics"}
FAR_FIELD = {"FarFieldTimeStep", "FarFieldStep"}


def timed(stage, totals, group):
    call = stage.__call__

    def wrapper(ctx):
        t0 = time.perf_counter()
        call(ctx)
        totals[group] += time.perf_counter() - t0
    return wrapper


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    args = ap.parse_args()
    from coupling.build import build_simulation
    from coupling.scene import load_scene

    t0 = time.perf_counter()
    scene = load_scene(str(ROOT / "scenes" / "dr_crater.toml"), args.overrides)
    sim = build_simulation(scene)
    setup = time.perf_counter() - t0
    totals = {"SPH": 0.0, "far field": 0.0, "exchange": 0.0}
    for stages in (sim.pre, sim.post):
        for k, st in enumerate(stages):
            group = "exchange" if st.name in EXCHANGE else "far field" if st.name in FAR_FIELD else "SPH"
            stages[k] = timed(st, totals, group)
    sim.step()   # first step: lazy allocations, neighbour build
    for key in totals:
        totals[key] = 0.0
    t1 = time.perf_counter()
    for _ in range(args.steps):
        sim.step()
    wall = time.perf_counter() - t1
    per = wall / args.steps
    steps_total = scene.run.end_time / sim.ctx.dt
    print(f"crater scene: {sim.particles.n_real} particles, {sim.far_field.num_global_nodes} "
          f"far-field nodes, dt {sim.ctx.dt:.3g} s, setup {setup:.1f} s")
    print("| part | ms per step | share |")
    print("|---|---|---|")
    for key, val in totals.items():
        print(f"| {key} | {1e3 * val / args.steps:.3f} | {val / wall:.1%} |")
    print(f"| whole step | {1e3 * per:.3f} | 100% |")
    print(f"estimated wall time to end_time {scene.run.end_time:g} s: {per * steps_total:.0f} s "
          f"({steps_total:.0f} steps)")


if __name__ == "__main__":
    main()
