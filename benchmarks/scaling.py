"""Strong scaling of the SPH spread over MPI ranks (sph/halo.py) on this machine; prints a
table.

    .venv/bin/python benchmarks/scaling.py [--scene scenes/dr_crater.toml]
        [--set sph.spacing=100 ...] [--steps 400]

Runs the scene's first `--steps` steps three ways: 1 rank x 1 numba thread, 1 rank x 2
threads, 2 ranks x 1 thread (mpirun), each through `crater run` (so the build and numba's
first compile are outside the stepping time: summary.json's stage seconds are summed). It
prints the stepping time of each, the speed-up over 1 x 1, the share of the halo
(SpreadOverRanks and HaloRefresh) in a step, the bytes all ranks send per exchange of all
halo fields, the halo's size against the particles a rank owns (its memory beyond 1/n) and
each rank's peak memory (the build's, where every rank builds the whole model).
Every rank first builds the whole model, then keeps its own particles
(coupling/distributed.py). Not a test.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HALO = ("SpreadOverRanks", "HaloRefresh")


def run(scene, sets, steps, ranks, threads):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads), OMPI_ALLOW_RUN_AS_ROOT="1",
               OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        cmd = [sys.executable, "-m", "coupling", "run", scene, "-o", str(out), "--max-steps",
               str(steps), "--quiet", "--set", "run.output_every=1e9"]
        for s in sets:
            cmd += ["--set", s]
        if ranks > 1:
            cmd = ["mpirun", "-n", str(ranks)] + cmd
        r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr[-2000:]}")
        return json.loads((out / "summary.json").read_text())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="scenes/dr_crater.toml")
    ap.add_argument("--set", action="append", default=None, dest="sets")
    ap.add_argument("--steps", type=int, default=400)
    args = ap.parse_args()
    sets = args.sets or []
    rows = []
    for ranks, threads in ((1, 1), (1, 2), (2, 1)):
        s = run(args.scene, sets, args.steps, ranks, threads)
        stepping = sum(s["stage_seconds"].values())
        halo = sum(v for k, v in s["stage_seconds"].items() if k in HALO)
        dist = s.get("distributed") or {}
        rows.append((ranks, threads, s["particles"], s["steps"], stepping, halo, dist,
                     s["peak_memory_mib"]))
    base = rows[0][4]
    print(f"scene {args.scene} {' '.join(sets)}, {rows[0][2]:,} particles, {rows[0][3]} steps")
    print(f"{'ranks x threads':>16} {'stepping s':>11} {'speed-up':>9} {'halo share':>11} "
          f"{'halo B/exchange':>16} {'owned / halo per rank':>24} {'peak GB per rank':>17}")
    for ranks, threads, _, _, stepping, halo, dist, peak in rows:
        owned = dist.get("owned", [])
        per_rank = ", ".join(f"{o:,}/{h:,}" for o, h in zip(owned, dist.get("halo", []))) or "-"
        peaks = dist.get("peak_memory_mib") or [peak]
        memory = ", ".join(f"{p / 1024:.2f}" for p in peaks)
        print(f"{ranks:>9} x {threads:<4} {stepping:>11.2f} {base / stepping:>9.2f} "
              f"{halo / stepping:>11.1%} {dist.get('halo_bytes_per_exchange', 0):>16,} "
              f"{per_rank:>24} {memory:>17}")


if __name__ == "__main__":
    main()
