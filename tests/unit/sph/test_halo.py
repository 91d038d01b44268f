"""The serial parts of the particles' spread over ranks (sph/halo.py): the bisection, the
ownership, the halo's geometry, a particle's state packed and unpacked, and the plan's halo
updates (coupling/distributed.py). The exchanges themselves run under mpirun
(tests/mpi/test_distributed_sph.py)."""
import numpy as np
import pytest

from coupling.distributed import distributed_plan
from coupling.plan import build_plan
from sph import stages
from sph.halo import (HaloRefresh, SpreadOverRanks, halo_sizes, mirror_images,
                      neighbour_voxel_keys, owners, rcb_boxes, voxel_keys)
from sph.particles import Particles


def lattice(nx, ny, dx=0.1):
    g = np.stack(np.meshgrid(np.arange(nx) * dx, np.arange(ny) * dx, indexing="ij"), -1)
    return g.reshape(-1, 2)


@pytest.mark.parametrize("parts", [1, 2, 3, 5, 8])
def test_rcb_tiles_space_and_splits_the_weight_evenly(parts):
    """Every point is in exactly one box; a lattice of 40 x 30 points splits into parts of
    equal count to within one lattice column of the cut direction."""
    x = lattice(40, 30)
    lo, hi = rcb_boxes(x, np.ones(len(x)), parts)
    inside = np.stack([np.all((x >= lo[r]) & (x < hi[r]), axis=1) for r in range(parts)])
    assert np.all(inside.sum(axis=0) == 1)
    owner = owners(x, lo, hi)
    counts = np.bincount(owner, minlength=parts)
    assert counts.max() - counts.min() <= 40   # at most a lattice column apart
    # points far outside the particles' box still have an owner
    far = np.array([[-1e3, -1e3], [1e3, 1e3], [1e3, -1e3]])
    assert np.all(owners(far, lo, hi) >= 0)


def test_rcb_follows_the_weight_and_not_the_order():
    x = lattice(40, 10)
    w = np.where(x[:, 0] < 1.0, 3.0, 1.0)   # the left quarter weighs three times as much
    lo, hi = rcb_boxes(x, w, 2)
    cut = hi[0][0]
    assert abs(w[x[:, 0] < cut].sum() - w[x[:, 0] >= cut].sum()) <= 3.0 * 10
    perm = np.random.default_rng(1).permutation(len(x))
    lo2, hi2 = rcb_boxes(x[perm], w[perm], 2)
    assert np.array_equal(lo, lo2) and np.array_equal(hi, hi2)


def test_neighbour_cubes_hold_every_point_within_reach():
    """A point within `side` of another lies in its cube or one of the 3^dim around it."""
    rng = np.random.default_rng(3)
    x = rng.random((400, 3)) * 2.0 - 1.0
    side = 0.3
    own = voxel_keys(x, side)
    around = neighbour_voxel_keys(x, side)
    assert around.shape == (400, 27) and np.all(around[:, 13] == own)
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    i, j = np.nonzero(d < side)
    assert all(own[b] in around[a] for a, b in zip(i, j))


def test_mirror_images_are_those_the_ghosts_are_made_of():
    """The images of sph.boundaries.build_mirror_ghosts, corner images included: the same
    positions for the same points (reference: the ghost builder itself)."""
    from sph.boundaries import SLIP, build_mirror_ghosts
    x = lattice(6, 6, 0.1) + 0.05
    reach = 0.26
    pp = np.array([[0.0, 0.0], [0.0, 0.0]])
    nn = np.array([[1.0, 0.0], [0.0, 1.0]])
    pts, src = mirror_images(x, reach, pp, nn)
    cap = 400
    out_x = np.zeros((len(x) + cap, 2))
    out_x[: len(x)] = x
    source = np.zeros(cap, np.int64)
    z = np.zeros((cap, 3, 3))
    count = build_mirror_ghosts(len(x), reach, pp, nn, np.array([SLIP, SLIP]), out_x, source,
                                z.copy(), np.zeros((cap, 3)), z.copy(), z.copy())
    ghosts = out_x[len(x): len(x) + count]
    assert len(pts) == len(x) + count
    assert np.allclose(np.sort(pts[len(x):], axis=0), np.sort(ghosts, axis=0))
    assert np.array_equal(np.sort(src[len(x):]), np.sort(source[:count]))


def particles(n=10):
    rng = np.random.default_rng(0)
    ps = Particles(rng.random((n, 2)), rng.random((n, 2)), np.full(n, 2.0), np.full(n, 1000.0),
                   np.full(n, 0.1), np.zeros(n, np.int64), np.full(n, 1000.0))
    ps.require("max_volumetric_strain")[:] = np.arange(n)
    ps.scratch("sweep_factors", (6,))
    return ps


def test_halo_sizes_counts_the_rule_of_the_ranks_halo_and_holds_every_pair():
    """halo_sizes (the scaling model's count) against the rule stated for the ranks'
    halo, checked particle by particle: p goes to rank r != its own when a particle of r
    lies in a cube next to (or in) the cube of p or of one of p's mirror images. And the
    halo is what the pair sweeps need: every particle of another rank within reach of one
    of r's, or whose image is, is in r's halo."""
    rng = np.random.default_rng(3)
    x = rng.uniform([0.0, 0.0], [2.0, 1.0], size=(400, 2))
    parts, reach = 5, 0.15
    lo, hi = rcb_boxes(x, rng.uniform(1.0, 3.0, len(x)), parts)
    owner = owners(x, lo, hi)
    point, normal = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]])
    halo, neighbours = halo_sizes(x, owner, parts, reach, point, normal)
    pts, src = mirror_images(x, reach, point, normal)
    cell = np.floor(pts / reach).astype(int)
    own_cell = np.floor(x / reach).astype(int)
    want = np.zeros((len(x), parts), dtype=bool)
    for k in range(len(pts)):
        close = np.abs(own_cell - cell[k]).max(axis=1) <= 1
        want[src[k], np.unique(owner[close])] = True
    want[np.arange(len(x)), owner] = False
    assert np.array_equal(halo, want.sum(axis=0))
    assert np.array_equal(neighbours, [np.unique(owner[want[:, r]]).size for r in range(parts)])
    for r in range(parts):
        mine = x[owner == r]
        d = np.linalg.norm(pts[:, None, :] - mine[None, :, :], axis=2).min(axis=1)
        needed = np.unique(src[(d < reach) & (owner[src] != r)])
        assert want[needed, r].all()
    assert halo.sum() > 0


def test_a_particle_takes_its_whole_state_and_id_with_it():
    ps = particles()
    ps.e[:] = np.arange(10) * 0.5
    ps.s[:, 0, 1] = np.arange(10)
    moving = np.array([7, 2])
    state = ps.state_of(moving)
    assert "extra:max_volumetric_strain" in state
    assert "extra:sweep_factors" not in state   # work space stays behind
    other = particles()
    other.keep_and_add(np.array([0, 1]), state)
    assert other.n_real == 4 and other.n_halo == other.n_ghost == 0
    assert list(other.pid) == [0, 1, 7, 2]
    assert list(other.e[2:]) == [3.5, 1.0]
    assert list(other.s[2:, 0, 1]) == [7.0, 2.0]
    assert list(other.extra["max_volumetric_strain"]) == [0.0, 1.0, 7.0, 2.0]
    assert np.array_equal(other.x[2:], ps.x[moving])
    assert "sweep_factors" not in other.extra
    assert other.nbr_start.shape == (5,)


def test_the_plan_gets_halo_updates_where_neighbours_read_changed_fields():
    """SpreadOverRanks after the Verlet skin; the stresses are sent before the ghosts take
    them (RefreshGhosts reads them of its sources), the predicted velocity before the
    momentum sweep; a stage that reads only its own rows gets none."""
    spread = SpreadOverRanks(2.0, 0.01, np.zeros((0, 2)), np.zeros((0, 2)))
    planes = (np.zeros((1, 2)), np.array([[0.0, 1.0]]), np.zeros(1, np.int64))
    plan = build_plan([stages.VerletSkin(0.01, 2.0), stages.MirrorGhosts(*planes, 2.0, 0.01),
                       stages.NeighbourSearch(2.0, 0.01),
                       stages.VelocityGradient(1), stages.DensityUpdate(),
                       stages.ElasticStress("a", np.arange(3), 1000.0, 1e6, 2e6),
                       stages.RefreshGhosts(), stages.CflTimeStep(0.3), stages.PredictVelocity(),
                       stages.MomentumAndEnergy(1, 1.0, 1.0, 0.01), stages.LeapFrog()])
    names = [st.describe() for st in distributed_plan(plan, spread).stages]
    names = [n.split(":")[0] if not n.startswith("HaloRefresh") else n for n in names]
    assert names[:2] == ["VerletSkin", "SpreadOverRanks"]
    assert names[names.index("RefreshGhosts") - 1] == \
        "HaloRefresh: c, p, rho, s of the other ranks' particles"
    assert names[names.index("MomentumAndEnergy") - 1] == \
        "HaloRefresh: v_pred of the other ranks' particles"
    assert sum(n.startswith("HaloRefresh") for n in names) == 2
    refresh = [st for st in distributed_plan(plan, spread).stages if isinstance(st, HaloRefresh)]
    assert [st.phase for st in refresh] == ["state", "rates"]
