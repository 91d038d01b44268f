"""A model of the distributed crater's wall time on many ranks over a network (issue 14),
from costs and halo sizes measured here; prints its inputs and tables.

    .venv/bin/python benchmarks/scaling_model.py [--set sph.spacing=150] [--steps 150]

Measured in this process, on one core (NUMBA_NUM_THREADS as set):
- the cost of the SPH stages per unit of pair weight a step (the weight RCB shares out:
  a particle's neighbour-list row plus one) and of the far field's step per node, from
  `--steps` steps of the scene after a warm-up;
- the halo that SpreadOverRanks's rule gives each rank (sph.halo.halo_sizes) for RCB
  boxes of this scene's particles on P = 2 ... 64 ranks, and the bytes per halo particle
  of each step's exchanges (the distributed plan's fields).

The model (its assumptions, printed with the tables):
1. A rank's SPH work is its pair weight times the measured cost, plus, for the stages that
   go through every particle it holds (PER_SOURCE), its own and its halo particles times
   theirs; the RCB's balance is perfect; cores as fast as this machine's one; one thread.
2. The far field's step falls as nodes / P at the measured cost per node (dolfinx's own
   ghost updates are left out).
3. The halo of a rank that owns n particles is a shell of depth delta spacings around a
   cube of them, (n^(1/3) + 2 delta)^3 - n, with delta and the neighbour ranks counted on
   RCB boxes of a cubic lattice of 216,000 particles at the scene's reach (an inner box's,
   the largest); the scene's own halos are printed beside it.
4. Each step makes the distributed plan's halo exchanges and the band's two. As built
   (sph.halo.alltoallv) each is point to point with the neighbour ranks: a latency alpha
   per neighbour rank; the table beside gives MPI_Alltoallv's pairwise algorithm, the
   former exchange, which pays alpha for every other rank (P - 1). Bytes go at the
   bandwidth beta; the band's exchanges carry the halo's share of the band particles.
   Each step also makes REDUCTIONS small allreduces at 2 alpha log2 P each.
5. No overlap of communication with computation; the neighbour rebuild's migrations and
   the build are left out; every rank's steps are the same.
Not a test.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: the far field's stages (the rest of a step is the SPH side's, the band's included)
FAR_FIELD = ("FarFieldStep", "FarFieldTimeStep")
#: the SPH stages whose work goes with every source particle a rank holds, its halo too
#: (the neighbour cells, the mirror ghosts); the others go with its own particles' rows
PER_SOURCE = ("NeighbourSearch", "MirrorGhosts", "RefreshGhosts", "VerletSkin")
#: small allreduces a step in the distributed plan: the time step, the rebuild decision,
#: the leap-frog's impulse and work, the contact force, the guards' agreement
REDUCTIONS = 5
#: networks (latency alpha [s] per message, bandwidth beta [B/s] per rank): typical figures
#: of MPI over shared memory, InfiniBand HDR and 10 Gb Ethernet (assumed, not measured)
NETWORKS = {"shared memory": (0.5e-6, 5e9), "InfiniBand": (2e-6, 10e9),
            "10 GbE": (30e-6, 1.1e9)}
#: dr_crater's steps to 0.42 s at 150 mm (docs/accuracy.md's study: 1,120; 1,728 at
#: 100 mm), scaled as 1 / spacing (the CFL step)
STEPS_AT_150_MM = 1120
#: crater check's estimate of dr_crater's particles at 24 mm (the SPH body's extent in
#: whole spacings: 12 spacings beyond the 2.4 x 2.7 m near field)
CRATER_24_MM = 1.23e6
RANKS = (16, 32, 64, 128, 256)


def measure(scene_path, sets, steps):
    """The inputs of the model from the scene, serially in this process."""
    from mpi4py import MPI

    from coupling.build import build_simulation
    from coupling.capacity import estimate_far_field_nodes
    from coupling.distributed import distributed_plan
    from coupling.effects import MIRRORS, _planes, _skin, _kernel
    from coupling.scene import load_scene
    from sph.halo import HaloRefresh, SpreadOverRanks, particle_field
    from sph.kernels import SUPPORT_RATIO

    scene = load_scene(scene_path, sets)
    sim = build_simulation(scene, comm=MPI.COMM_SELF)
    for _ in range(20):   # warm-up: numba's cache loaded, the first neighbour list made
        sim.step()
    sim.stage_seconds = dict.fromkeys(sim.stage_seconds, 0.0)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wall = time.perf_counter() - t0
    ps = sim.particles
    n = ps.n_real
    weight = np.diff(ps.nbr_start[: n + 1]).astype(np.float64) + 1.0
    ff_seconds = sum(v for k, v in sim.stage_seconds.items() if k in FAR_FIELD)
    source_seconds = sum(v for k, v in sim.stage_seconds.items() if k in PER_SOURCE)
    sph_seconds = sum(sim.stage_seconds.values()) - ff_seconds - source_seconds
    nodes = sim.far_field.num_owned_nodes if sim.far_field is not None else 0
    points, normals, _ = _planes(scene, MIRRORS)
    spread = SpreadOverRanks(SUPPORT_RATIO[_kernel(scene)], _skin(scene), points, normals)
    reach = spread.support_ratio * float(ps.h[:n].max()) + spread.skin   # as _halo_lists's
    refreshes = [st.names for st in distributed_plan(sim.plan, spread).stages
                 if isinstance(st, HaloRefresh)]
    width = sum(int(np.prod(particle_field(ps, f).shape[1:]))
                for names in refreshes + [spread.step_fields] for f in names)
    band = int(np.count_nonzero(~ps.free[:n]))
    node_estimate = None
    if scene.far_field is not None:
        node_estimate = estimate_far_field_nodes(scene.far_field, scene.dimension)[0]
    return dict(scene=scene, particles=n, nodes=nodes, node_estimate=node_estimate, band=band,
                x=ps.x[:n].copy(), weight=weight, reach=reach, points=points, normals=normals,
                exchanges=len(refreshes) + 1, bytes_per_halo=8 * width, steps=steps, wall=wall,
                cost_weight=sph_seconds / (steps * weight.sum()),
                cost_node=ff_seconds / (steps * max(nodes, 1)),
                cost_source=source_seconds / (steps * n))


def scene_halos(m, parts=(2, 4, 8, 16, 32, 64)):
    """[(P, N/P, largest halo, neighbour ranks of that rank)] of RCB boxes of the scene's
    own particles, by SpreadOverRanks's rule (sph.halo.halo_sizes)."""
    from sph.halo import halo_sizes, owners, rcb_boxes
    rows = []
    for p in parts:
        lo, hi = rcb_boxes(m["x"], m["weight"], p)
        halo, neighbours = halo_sizes(m["x"], owners(m["x"], lo, hi), p, m["reach"],
                                      m["points"], m["normals"])
        worst = int(np.argmax(halo))
        rows.append((p, m["particles"] / p, int(halo[worst]), int(neighbours[worst])))
    return rows


def halo_depth(m, side=60, parts=(64, 128)):
    """The halo's depth delta [spacings] on a large body: RCB boxes of a cubic lattice of
    side^3 particles (the scene's reach in spacings), the largest halo (an inner box's) of
    a box of n particles being (n^(1/3) + 2 delta)^3 - n (a cube of particles with a
    shell of delta around it). Returns [(P, n, largest halo, neighbour ranks, delta)]."""
    from sph.halo import halo_sizes, owners, rcb_boxes
    g = np.arange(side, dtype=np.float64)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) + 0.5
    reach = m["reach"] / m["scene"].sph.spacing
    rows = []
    for p in parts:
        lo, hi = rcb_boxes(x, np.ones(len(x)), p)
        halo, neighbours = halo_sizes(x, owners(x, lo, hi), p, reach, np.zeros((0, 3)),
                                      np.zeros((0, 3)))
        worst = int(np.argmax(halo))
        n = len(x) / p
        delta = 0.5 * ((halo[worst] + n) ** (1 / 3) - n ** (1 / 3))
        rows.append((p, n, int(halo[worst]), int(neighbours[worst]), delta))
    return rows


def step_time(m, delta, neighbour_ranks, n, nodes, ranks, alpha, beta, pairwise=False):
    """(seconds a step, its communication share) of the model (module docstring) for n
    particles and `nodes` far-field nodes on `ranks` ranks; delta: the halo's depth
    [spacings] (halo_depth), neighbour_ranks: the ranks an inner box receives from;
    pairwise: with MPI_Alltoallv's latency for every other rank."""
    per_rank = n / ranks
    compute = m["cost_weight"] * (m["weight"].sum() / m["particles"]) * per_rank
    compute += m["cost_node"] * nodes / ranks
    halo = 0.0
    if ranks > 1:
        halo = min((per_rank ** (1 / 3) + 2.0 * delta) ** 3 - per_rank, n - per_rank)
    compute += m["cost_source"] * (per_rank + halo)
    peers = ranks - 1 if pairwise else min(ranks - 1, neighbour_ranks)
    exchanges = m["exchanges"] + 2
    band_share = m["band"] / m["particles"]
    halo_bytes = halo * m["bytes_per_halo"] + 2 * halo * band_share * 8 * 3 * m["x"].shape[1]
    comm = exchanges * alpha * peers + halo_bytes / beta
    comm += REDUCTIONS * 2.0 * alpha * math.log2(ranks) if ranks > 1 else 0.0
    return compute + comm, comm / (compute + comm)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(ROOT / "scenes/dr_crater.toml"))
    ap.add_argument("--set", action="append", default=None, dest="sets")
    ap.add_argument("--steps", type=int, default=150)
    args = ap.parse_args()
    sets = args.sets or ["sph.spacing=150"]
    m = measure(args.scene, sets, args.steps)
    print(f"measured: {args.scene} {' '.join(sets)}; {m['particles']:,} particles "
          f"({m['band']:,} in the band), {m['nodes']:,} far-field nodes, {m['steps']} steps "
          f"in {m['wall']:.2f} s on one core (NUMBA_NUM_THREADS="
          f"{os.environ.get('NUMBA_NUM_THREADS', 'all')})")
    print(f"  SPH: {m['cost_weight'] * 1e9:.1f} ns per unit of pair weight a step "
          f"({m['weight'].mean():.1f} a particle: "
          f"{m['cost_weight'] * m['weight'].mean() * 1e6:.2f} us a particle-step), and "
          f"{m['cost_source'] * 1e6:.2f} us a step for each particle held, halo included "
          f"({', '.join(PER_SOURCE)}); far field: {m['cost_node'] * 1e6:.2f} us a node-step")
    print(f"  halo: reach {m['reach']:.3f} m; {m['exchanges']} exchanges a step, "
          f"{m['bytes_per_halo']} B a halo particle a step")
    rows = scene_halos(m)
    print("\nthe halo of RCB boxes of these particles (sph.halo.halo_sizes)")
    print(f"{'ranks':>6} {'owned':>8} {'largest halo':>13} {'halo / owned':>13} "
          f"{'its neighbour ranks':>20}")
    for p, per_rank, largest, neighbours in rows:
        print(f"{p:>6} {per_rank:>8,.0f} {largest:>13,} {largest / per_rank:>13.2f} "
              f"{neighbours:>20}")
    depth = halo_depth(m)
    print("\nthe halo's depth on a large body (a cubic lattice of 216,000 particles, the same "
          "reach in spacings)")
    print(f"{'ranks':>6} {'owned':>8} {'largest halo':>13} {'neighbour ranks':>16} "
          f"{'depth delta [spacings]':>23}")
    for p, n, largest, neighbours, delta in depth:
        print(f"{p:>6} {n:>8,.0f} {largest:>13,} {neighbours:>16} {delta:>23.2f}")
    delta = depth[-1][4]
    neighbour_ranks = depth[-1][3]
    print(f"the model takes delta = {delta:.2f} spacings and {neighbour_ranks} neighbour ranks "
          f"(reach {m['reach'] / m['scene'].sph.spacing:.2f} spacings: the halo is found by "
          f"whole cubes of that side)")

    alpha, beta = NETWORKS["shared memory"]
    one = step_time(m, delta, neighbour_ranks, m["particles"], m["nodes"], 1, alpha, beta)[0]
    two = step_time(m, delta, neighbour_ranks, m["particles"], m["nodes"], 2, alpha, beta)[0]
    print(f"\ncheck on this scene, 2 ranks over shared memory: modelled x{one / two:.2f} "
          f"(docs/scaling.md measured x1.37-1.56 at 150 mm: the model leaves out the waiting "
          f"for the slower rank and the far field's step, which does not halve)")

    cases = []
    ffs = m["scene"].far_field
    if ffs is not None:
        from coupling.capacity import estimate_far_field_nodes
        ratio = m["nodes"] / m["node_estimate"]
        fine = dataclasses.replace(ffs, element_size=0.024)
        nodes = ratio * estimate_far_field_nodes(fine, m["scene"].dimension)[0]
        cases.append(("dr_crater at 24 mm to 0.42 s", CRATER_24_MM, nodes,
                      STEPS_AT_150_MM * 0.15 / 0.024))
    cases.append(("3-D site, 10M particles, 1000 steps", 10e6, 0.0, 1000))
    print("\nAssumptions: benchmarks/scaling_model.py's docstring (compute as measured here, "
          "the halo a shell of delta, neighbour-rank messages, no overlap); networks: "
          + "; ".join(f"{k} alpha {v[0] * 1e6:g} us, beta {v[1] / 1e9:g} GB/s"
                      for k, v in NETWORKS.items()))
    for title, n, nodes, nsteps in cases:
        serial = step_time(m, delta, neighbour_ranks, n, nodes, 1,
                           *NETWORKS["shared memory"])[0] * nsteps
        print(f"\n{title}: {n:,.0f} particles, {nodes:,.0f} far-field nodes, {nsteps:,.0f} "
              f"steps; one core: {serial / 3600:.1f} h; {n / RANKS[-1]:,.0f} to "
              f"{n / RANKS[0]:,.0f} particles a rank")
        print(f"{'network':>14} {'ranks':>6} {'wall':>9} {'speed-up':>9} {'efficiency':>11} "
              f"{'comm share':>11} {'with MPI_Alltoallv: wall, comm':>32}")
        for net, (alpha, beta) in NETWORKS.items():
            for p in RANKS:
                t, share = step_time(m, delta, neighbour_ranks, n, nodes, p, alpha, beta)
                tn, share_n = step_time(m, delta, neighbour_ranks, n, nodes, p, alpha, beta,
                                        pairwise=True)
                wall = t * nsteps
                print(f"{net:>14} {p:>6} {_clock(wall):>9} {serial / wall:>9.1f} "
                      f"{serial / wall / p:>11.0%} {share:>11.0%} "
                      f"{_clock(tn * nsteps):>24}, {share_n:.0%}")


def _clock(seconds):
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.1f} s"


if __name__ == "__main__":
    main()
