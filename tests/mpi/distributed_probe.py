"""Run under `mpirun -n 2` by tests/mpi/test_distributed_sph.py: the column collapse with
its particles spread over the ranks against the same scene held whole in each process
(build_simulation(comm=COMM_SELF)), after 3000 steps. Reference: that serial run. Checks
that particles crossed ranks, that each carries its id and whole state (every
per-particle field the state walk moves, compared by id to 1e-9 of the field's scale),
and that no particle is lost or duplicated; prints "probe ok" on rank 0."""
import sys
from pathlib import Path

import numpy as np
from mpi4py import MPI

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from coupling.build import build_simulation  # noqa: E402
from coupling.scene import load_scene  # noqa: E402

STEPS = 3000
ROOT = Path(__file__).resolve().parents[2]


def state_by_id(ps):
    n = ps.n_real
    fields = ps.state_of(np.arange(n))
    order = np.argsort(fields["pid"])
    return {k: v[order] for k, v in fields.items()}


def main():
    comm = MPI.COMM_WORLD
    scene = load_scene(str(ROOT / "scenes/column_collapse.toml"), [])
    spread = build_simulation(scene)
    whole = build_simulation(scene, comm=MPI.COMM_SELF)
    assert spread.spread is not None and whole.spread is None
    total = whole.particles.n_real
    for _ in range(STEPS):
        spread.step()
        whole.step()
    mine = state_by_id(spread.particles)
    parts = comm.gather(mine, root=0)
    moved = spread.spread.migrations
    if comm.rank != 0:
        return
    got = {k: np.concatenate([p[k] for p in parts]) for k in mine}
    order = np.argsort(got["pid"])
    got = {k: v[order] for k, v in got.items()}
    ref = state_by_id(whole.particles)
    assert moved > 0, "no particle crossed ranks"
    assert got["pid"].size == total and np.array_equal(got["pid"], np.arange(total)), \
        "particles lost or duplicated"
    # the rates of the last step, its work space and the reference positions of the
    # Verlet skin are state too; every field must agree
    for name, want in ref.items():
        have = got[name]
        assert have.shape == want.shape, name
        if want.dtype.kind in "biu":
            assert np.array_equal(have, want), name
            continue
        scale = float(np.abs(want).max()) or 1.0
        assert np.abs(have - want).max() <= 1e-9 * scale, (name, np.abs(have - want).max(), scale)
    print(f"probe ok: {moved} particle moves between ranks, {len(ref)} fields of {total} "
          f"particles equal by id, {spread.spread.repartitions} repartitions")


if __name__ == "__main__":
    main()
