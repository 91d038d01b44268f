"""Run by tests/mpi/test_distributed_sph.py, serially and under `mpirun -n 2`: the coupled
crater (dr_crater at the MPI tests' resolution) with, on two ranks, the boundary between the
ranks' boxes put through the impact zone (the plane x = X_CUT, under the pounder, whose
bottom radius is 0.46 m) and kept there (no rebalancing), while the transition band's
particles stay split between the ranks as the first boxes left them. The run's history rows (the
crater depth among them) and PPVs go to the JSON file argv[1]; the test compares the two files
(reference: the serial run)."""
import json
import sys
from pathlib import Path

import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from coupling.build import build_simulation  # noqa: E402
from coupling.scene import load_scene  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SETS = ["sph.spacing=250", "run.end_time=0.15"]
X_CUT = 0.3   # [m]


def cut_through_the_impact_zone(sim):
    """Boxes x < X_CUT and x >= X_CUT, kept for the run; returns what each rank owns under
    the pounder (free particles with x, y < 0.46 m in the top metre) and in the band, once
    the first step has moved the particles to these boxes."""
    spread, ps = sim.spread, sim.particles
    dim = ps.dim
    spread.lo = np.full((2, dim), -np.inf)
    spread.hi = np.full((2, dim), np.inf)
    spread.hi[0, 0] = spread.lo[1, 0] = X_CUT
    spread.imbalance_limit = np.inf
    sim.step()
    n = ps.n_real
    x, free = ps.x[:n], ps.free[:n]
    under = free & (x[:, 0] < 0.46) & (x[:, 1] < 0.46) & (x[:, 2] > x[:, 2].max() - 1.0)
    return int(np.count_nonzero(under)), int(np.count_nonzero(~free))


def main():
    comm = MPI.COMM_WORLD
    sim = build_simulation(load_scene(str(ROOT / "scenes/dr_crater.toml"), SETS))
    owned = None
    if comm.size > 1:
        assert comm.size == 2 and sim.spread is not None
        owned = comm.gather(cut_through_the_impact_zone(sim), root=0)
    else:
        sim.step()   # as the ranks' first step
    sim.run()
    rows = [{k: float(v) for k, v in row.items()} for row in sim.history]
    out = {"rows": rows, "ppv": {k: float(v) for k, v in sim.ppv.items()},
           "under_pounder_and_band_per_rank": owned}
    if comm.rank == 0:
        Path(sys.argv[1]).write_text(json.dumps(out))


if __name__ == "__main__":
    main()
