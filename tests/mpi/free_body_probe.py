"""Run under `mpirun -n 2` by tests/mpi/test_distributed_sph.py: the free-floating 2-D
body of tests/coupled/test_free_body.py (half SPH, half FE, overlapping in a transition
band; no gravity, no boundary, no dissipation; set moving and spinning) with its particles
spread over the ranks and its far field partitioned.

Reference: conservation of linear momentum. Newton's third law holds pair by pair, a pair
across two ranks is evaluated once on each rank for its own particle with the same halo
state, and the band's shape functions are a partition of unity, so the total momentum of
particles plus nodes stays constant to round-off: within 1e-12 of |P| over the steps (the
issue's bound) and within three times the far field alone's round-off floor, measured on
the same ranks, as the serial test holds it. Prints "probe ok" on rank 0."""
import sys
from pathlib import Path

import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.coupled.test_free_body import (BAND, DX, E, L, L_FE, NU, RHO, WIDTH, ZONE,  # noqa: E402
                                          far_field_alone_drift, rigid_velocity)
from tests.helpers import band_column_scene, simulation  # noqa: E402

STEPS = 2000


def main():
    comm = MPI.COMM_WORLD
    sim = simulation(band_column_scene(WIDTH, L_FE - 2 * ZONE - BAND, L, L_FE, rollers=[],
                                       boundaries=(), spacing=DX, density=RHO, youngs=E,
                                       poisson=NU))
    assert sim.spread is not None, "the particles were not spread"
    ps, ff = sim.particles, sim.far_field
    owned = comm.allgather(ps.n_real)
    assert min(owned) > 0, owned
    n = ps.n_real
    ps.v[:n] = rigid_velocity(ps.x[:n])
    ff.set_state(velocity=rigid_velocity)
    row = sim.record()
    p0 = np.array([row["momentum_x"], row["momentum_y"]])
    dp = 0.0
    while sim.ctx.step < STEPS:
        sim.step()
        if sim.ctx.step % 20 == 0:
            row = sim.record()
            dp = max(dp, float(np.linalg.norm([row["momentum_x"], row["momentum_y"]] - p0)))
    floor = far_field_alone_drift(0.5, STEPS)
    moved = comm.allreduce(sim.spread.migrations)
    if comm.rank != 0:
        return
    size = float(np.linalg.norm(p0))
    assert size > 0
    assert dp <= 1e-12 * size, dp / size
    assert dp < 3.0 * floor * size, (dp / size, floor)
    print(f"probe ok: |P(t) - P(0)| / |P(0)| = {dp / size:.2e} over {STEPS} steps on "
          f"{comm.size} ranks (particles {owned}, {moved} moves between ranks); the far "
          f"field alone {floor:.2e}")


if __name__ == "__main__":
    main()
