"""SPH throughput: a 3-D MAT_005 soil block of about 100k particles, whole steps.

Prints particle-steps per second (particles x steps / wall seconds over whole steps:
neighbours, velocity gradient, density, stress return, ghosts, rates, integration), the
nanoseconds per listed pair and sweep (the two pair sweeps' time / pairs / 2), and the
milliseconds per step of the sweeps, of the neighbour search (list builds and ghosts,
amortised over the steps) and of the rest, for 1 and 2 threads; the first-run compile time
(fresh numba cache) and memory per particle. The block falls at 1 m/s onto its symmetry
plane, so the Verlet list is rebuilt now and then (the count is printed).

    /usr/bin/python3 benchmarks/sph_throughput.py [--n-side 46] [--steps 100]
"""
import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

SKIN = 0.2
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def scene(n_side):
    dx = 0.05
    side = n_side * dx
    return {
        "dimension": 3,
        "run": {"end_time": 1.0, "cfl": 0.3, "gravity": [0.0, 0.0, -9.81]},
        "sph": {"spacing": dx, "smoothing_ratio": 1.2, "neighbour_skin": SKIN},
        "materials": {"soil": {"model": "soil_and_foam", "density": 2350.0,
                               "shear_modulus": 34.474e6, "unloading_bulk_modulus": 15.024e6,
                               "a2": 0.602,
                               "volumetric_strain": [0.0, 0.01, 0.02, 0.04, 0.06, 0.08, 0.10],
                               "pressure": [0.0, 0.05e6, 0.12e6, 0.30e6, 0.52e6, 0.78e6, 1.08e6]}},
        "bodies": [{"material": "soil", "shape": "box", "min": [0.0, 0.0, 0.0],
                    "max": [side, side, side], "velocity": [0.0, 0.0, -1.0]}],
        "initial_stress": {"surface": side},
        "boundaries": [{"kind": "symmetry", "point": [0.0, 0.0, 0.0], "normal": [1.0, 0.0, 0.0]},
                       {"kind": "symmetry", "point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0]},
                       {"kind": "symmetry", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}],
    }


SWEEPS = ("VelocityGradient", "MomentumAndEnergy")


def measure(n_side, steps, threads):
    import numba
    import numpy as np
    from tests.helpers import simulation
    numba.set_num_threads(threads)
    sim = simulation(scene(n_side))
    for _ in range(3):
        sim.step()   # warm-up (compiled already)
    stage_time = {}

    def timed(stage):
        call = stage.__call__

        def wrapper(ctx):
            t0 = time.perf_counter()
            call(ctx)
            stage_time[stage.name] = stage_time.get(stage.name, 0.0) + time.perf_counter() - t0
        return wrapper

    for stages in (sim.pre, sim.post):
        stages[:] = [timed(st) for st in stages]
    builds0 = sim.ctx.stats.get("neighbour_builds", 0)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wall = time.perf_counter() - t0
    ps = sim.particles
    n = ps.n_real
    pairs = ps.nbr_index.size
    state = sum(a.nbytes for a in vars(ps).values() if isinstance(a, np.ndarray))
    state += sum(a.nbytes for a in ps.extra.values())
    sweeps = sum(stage_time.get(k, 0.0) for k in SWEEPS)
    search = stage_time.get("NeighbourSearch", 0.0) + stage_time.get("MirrorGhosts", 0.0)
    return {"threads": threads, "particles": n, "ghosts": ps.n_ghost, "pairs": pairs,
            "steps_per_s": steps / wall, "particle_steps_per_s": n * steps / wall,
            "ns_per_pair": sweeps / steps / (2 * pairs) * 1e9, "bytes_per_particle": state / n,
            "builds": sim.ctx.stats.get("neighbour_builds", 0) - builds0,
            "ms_sweeps": sweeps / steps * 1e3, "ms_search": search / steps * 1e3,
            "ms_rest": (wall - sweeps - search) / steps * 1e3}


def compile_time():
    """First run in a fresh numba cache: import + build + one step, in a child process."""
    with tempfile.TemporaryDirectory() as cache:
        code = ("import time, sys; t=time.perf_counter(); sys.path.insert(0, %r);"
                "from benchmarks.sph_throughput import scene; from tests.helpers import simulation;"
                "s=simulation(scene(8)); s.step(); s.step(); print(time.perf_counter()-t)" % ROOT)
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        t_first = float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                       text=True, check=True).stdout.split()[-1])
        t_cached = float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                        text=True, check=True).stdout.split()[-1])
    return t_first, t_cached


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n-side", type=int, default=46, help="particles per side (46^3 = 97k)")
    ap.add_argument("--steps", type=int, default=100,
                    help="whole steps timed (long enough to include neighbour-list builds)")
    args = ap.parse_args()
    t_first, t_cached = compile_time()
    rows = [measure(args.n_side, args.steps, th) for th in (1, 2)]
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"SPH throughput, 3-D MAT_005 block, {rows[0]['particles']} particles "
          f"(+{rows[0]['ghosts']} ghosts), {rows[0]['pairs'] / rows[0]['particles']:.1f} "
          f"neighbours listed each, {args.steps} whole steps "
          f"({rows[0]['builds']} neighbour-list builds among them)")
    print(f"{'threads':>7} {'steps/s':>9} {'particle-steps/s':>17} {'ns/pair/sweep':>14} "
          f"{'sweeps ms':>10} {'search ms':>10} {'rest ms':>8}")
    for r in rows:
        print(f"{r['threads']:>7} {r['steps_per_s']:>9.2f} {r['particle_steps_per_s']:>17.3e} "
              f"{r['ns_per_pair']:>14.2f} {r['ms_sweeps']:>10.1f} {r['ms_search']:>10.1f} "
              f"{r['ms_rest']:>8.1f}")
    print(f"2-thread speed-up: {rows[1]['particle_steps_per_s'] / rows[0]['particle_steps_per_s']:.2f}x")
    print(f"first-run compile (fresh cache, import+build+2 steps): {t_first:.1f} s; "
          f"cached: {t_cached:.1f} s")
    print(f"arrays per particle: {rows[0]['bytes_per_particle']:.0f} B; peak RSS of this "
          f"process: {peak_mb:.0f} MB")


if __name__ == "__main__":
    main()
