"""The SPH particles spread over MPI ranks: ownership in space, the halo, migration.

- Ownership: recursive coordinate bisection (RCB, Berger & Bokhari 1987, IEEE Trans.
  Computers 36:570) of the particles, weighted by each particle's pair count (its
  neighbour-list row), so that each rank gets an equal share of the pair sweeps' work.
  Each rank owns the particles inside its box; the boxes tile space (the outer ones reach
  to infinity), a cut lies half way between two lattice coordinates.
- Halo: each rank holds, after its own particles, copies of the other ranks' particles
  that lie (or whose mirror images lie) within a pair support plus the Verlet skin,
  kappa h_max + skin, of one of its own: found by cubes of that side (a rank sends a
  particle to each rank that owns a particle in the particle's cube or one of the 3^dim
  around it). They are columns of the neighbour lists, never rows: a pair with
  a halo particle is evaluated by each of its two ranks for its own particle (the rates'
  one-sided columns, sph/rates.py), so the two halves are equal and opposite to round-off.
  Mirror ghosts are made on each rank from its own particles and its halo.
- Each step the fields the pair sweeps read are sent in one exchange each time (alltoallv,
  point to point with the neighbour ranks). SpreadOverRanks sends, after the drift, those
  the last step changed after their last HaloRefresh (x and v in the shipped plans; all of
  them when the halo is new), and each HaloRefresh those a stage of the step has changed
  before a stage that reads them of its neighbours.
- Migration: at each neighbour rebuild (a decision all ranks take together) a particle
  outside its rank's box moves, with its whole state and its global id, to the rank whose
  box holds it; the boxes are cut again when the busiest rank has `imbalance_limit` times
  the mean pair count. The particle count, the masses and the ids are checked exactly at
  every migration (integer checksums of their bit patterns, independent of order).

Every rank starts from the whole set of particles (the scene's build) and keeps its own
(SpreadOverRanks.distribute); after that it holds only its own and its halo.
"""
from dataclasses import dataclass, field

import numpy as np
from mpi4py import MPI

from core.errors import RunUnstable
from core.stages import Stage

from . import boundaries
from .stages import refresh_ghosts

#: the fields the pair sweeps read of a neighbour (Particles._with_ghosts)
HALO_FIELDS = ("x", "v", "v_pred", "m", "rho", "h", "p", "s", "c", "stress_weight")
#: fields that some stages read of a neighbour but that are made anew each step before
#: them (not state): only a HaloRefresh sends them, where the plan needs it
STEP_HALO_FIELDS = ("shape_matrix",)


def particle_field(ps, name):
    """The array of the particles' field `name`: an attribute of Particles or one of its
    extra arrays."""
    arr = getattr(ps, name, None)
    return ps.extra[name] if arr is None else arr


class Ranks:
    """The reductions over the ranks of comm that stages and the loop ask for (the serial
    counterpart is core.stages.OneRank): a number in, a float out; an array in, a float
    array of its shape out."""

    def __init__(self, comm):
        self.comm = comm
        self.size = comm.size
        self.rank = comm.rank

    def _reduce(self, value, op):
        if np.ndim(value) == 0:
            return float(self.comm.allreduce(float(value), op=op))
        arr = np.ascontiguousarray(value, dtype=np.float64)
        out = np.empty_like(arr)
        self.comm.Allreduce(arr, out, op=op)
        return out

    def sum(self, value):
        return self._reduce(value, MPI.SUM)

    def max(self, value):
        return self._reduce(value, MPI.MAX)

    def min(self, value):
        return self._reduce(value, MPI.MIN)

    def first_message(self, message):
        """The message of the lowest rank that has one (a str), or None: how a check that
        failed on one rank stops all of them together."""
        for m in self.comm.allgather(message):
            if m:
                return m
        return None


# ---------------------------------------------------------------- ownership
def rcb_boxes(x, weight, parts, share=None):
    """Recursive coordinate bisection of the points x (n, dim) [m] with weights (n,) into
    `parts` boxes: (lo, hi), each (parts, dim) [m], box r holding lo <= x < hi (the outer
    faces at -inf / +inf). Each cut is across the longest extent of its points, half way
    between two distinct coordinates, and splits the weight in the ratio of the parts on
    either side (floor(k/2) : ceil(k/2)), or of their `share` (parts,) of the weight (box r
    gets about share_r / sum(share) of it). Depends only on the set of points and weights,
    not on their order."""
    share = np.ones(parts) if share is None or not np.sum(share) > 0 else np.asarray(share, float)
    n, dim = x.shape
    lo = np.full((parts, dim), -np.inf)
    hi = np.full((parts, dim), np.inf)

    def split(idx, first, count, box_lo, box_hi):
        if count == 1:
            lo[first], hi[first] = box_lo, box_hi
            return
        left = count // 2
        pts = x[idx]
        if idx.size == 0:
            axis, cut = 0, 0.5 * (max(box_lo[0], -1e300) + min(box_hi[0], 1e300))
        else:
            axis = int(np.argmax(pts.max(axis=0) - pts.min(axis=0)))
            part = share[first: first + count]
            ratio = part[:left].sum() / part.sum() if part.sum() > 0 else left / count
            cut = _cut(pts[:, axis], weight[idx], ratio)
        go_left = pts[:, axis] < cut
        left_hi, right_lo = box_hi.copy(), box_lo.copy()
        left_hi[axis] = right_lo[axis] = cut
        split(idx[go_left], first, left, box_lo, left_hi)
        split(idx[~go_left], first + left, count - left, right_lo, box_hi)

    split(np.arange(n), 0, parts, lo[0].copy(), hi[0].copy())
    return lo, hi


def _cut(coord, weight, share):
    """A coordinate half way between two distinct values of coord such that the weight
    below it is as near as it can be to share of the total."""
    values, inverse = np.unique(coord, return_inverse=True)
    if values.size == 1:
        return float(values[0]) + 1.0   # all on one plane: the left part is empty
    below = np.cumsum(np.bincount(inverse, weights=weight))   # weight up to each value
    target = share * below[-1]
    k = int(np.clip(np.searchsorted(below, target), 0, values.size - 2))
    # below[k - 1] < target <= below[k]: cut after value k or after k - 1, the nearer one
    if k > 0 and abs(below[k - 1] - target) < abs(below[k] - target):
        k -= 1
    return 0.5 * (float(values[k]) + float(values[k + 1]))


def owners(x, lo, hi):
    """(n,) the box (rank) of each point of x (n, dim): lo <= x < hi."""
    out = np.full(x.shape[0], -1, dtype=np.int64)
    for r in range(lo.shape[0]):
        inside = np.all((x >= lo[r]) & (x < hi[r]), axis=1)
        out[inside] = r
    return out


#: voxel coordinates are offset by this many cubes so that a key is a non-negative integer
_VOXEL_OFFSET = 1 << 20


def _keys(cells):
    key = np.zeros(cells.shape[0], dtype=np.int64)
    for d in range(cells.shape[1]):
        key = (key << 21) | np.clip(cells[:, d] + _VOXEL_OFFSET, 0, (1 << 21) - 1)
    return key


def voxel_keys(x, side):
    """(n,) int64: the cube of side `side` [m] that holds each point of x (n, dim), as one
    integer (21 bits a coordinate, points within 2^20 cubes of the origin)."""
    return _keys(np.floor(x / side).astype(np.int64))


def neighbour_voxel_keys(x, side):
    """(n, 3^dim) the keys (voxel_keys) of each point's cube and the cubes around it."""
    dim = x.shape[1]
    cells = np.floor(x / side).astype(np.int64)
    shifts = np.stack(np.meshgrid(*[np.array([-1, 0, 1])] * dim, indexing="ij"), -1).reshape(-1, dim)
    return np.stack([_keys(cells + s) for s in shifts], axis=1)


def mirror_images(x, reach, plane_point, plane_normal):
    """(points (m, dim), source (m,)): x and the mirror images sph.boundaries makes of it
    (every point, or earlier image, closer than reach to a plane on its inner side,
    reflected across it, plane by plane)."""
    pts, src = x, np.arange(x.shape[0])
    for p0, nrm in zip(plane_point, plane_normal):
        dist = (pts - p0) @ nrm
        near = (dist >= 0.0) & (dist < reach)
        pts = np.vstack([pts, pts[near] - 2.0 * dist[near, None] * nrm[None, :]])
        src = np.concatenate([src, src[near]])
    return pts, src


def halo_sizes(x, owner, parts, reach, plane_point, plane_normal):
    """The halo that SpreadOverRanks's rule gives each of `parts` ranks, counted in one
    process from all the particles x (n, dim) [m] and their ranks owner (n,): a particle
    goes to every other rank that owns a particle in the cube of side reach [m] of the
    particle, or of one of its mirror images (plane_point, plane_normal), or in one of the
    3^dim cubes around it. Returns (halo (parts,) the particles each rank receives,
    neighbours (parts,) the ranks it receives them from). For benchmarks/scaling_model.py;
    the same count that _halo_lists makes on the ranks."""
    n = x.shape[0]
    owner = np.asarray(owner, dtype=np.int64)
    own_keys = voxel_keys(x, reach)
    cubes = np.unique(own_keys)
    occupied = np.zeros((cubes.size, parts), dtype=bool)   # which ranks have a particle there
    occupied[np.searchsorted(cubes, own_keys), owner] = True
    pts, src = mirror_images(x, reach, plane_point, plane_normal)
    around = neighbour_voxel_keys(pts, reach)
    at = np.clip(np.searchsorted(cubes, around), 0, cubes.size - 1)
    hit = cubes[at] == around
    near = np.zeros((pts.shape[0], parts), dtype=bool)
    for k in range(around.shape[1]):
        near |= occupied[at[:, k]] & hit[:, k, None]
    wanted = near[:n].copy()
    np.logical_or.at(wanted, src[n:], near[n:])   # a particle goes where its images do
    wanted[np.arange(n), owner] = False
    halo = wanted.sum(axis=0).astype(np.int64)
    neighbours = np.array([np.unique(owner[wanted[:, r]]).size for r in range(parts)],
                          dtype=np.int64)
    return halo, neighbours


# ---------------------------------------------------------------- the exchange
def alltoallv(comm, send, send_counts, recv_counts, recv=None):
    """Rows of send (grouped by destination, send_counts per rank) to the ranks; the rows
    received, grouped by source rank (recv_counts per rank), flat; into recv (contiguous,
    of send's dtype and the rows' size) when given. Point to point with the ranks that
    send or receive rows only (non-blocking sends and receives, then one wait), so that a
    rank's exchange costs a message latency per neighbour rank, not per rank of the run
    as MPI_Alltoallv's pairwise algorithm does (benchmarks/scaling_model.py)."""
    row = int(np.prod(send.shape[1:], dtype=np.int64))
    dtype = np.uint8 if send.dtype == np.bool_ else send.dtype
    send = np.ascontiguousarray(send, dtype=dtype).reshape(-1)
    if recv is None:
        recv = np.empty(int(recv_counts.sum()) * row, dtype=dtype)
    recv = recv.reshape(-1)
    sc, rc = np.asarray(send_counts) * row, np.asarray(recv_counts) * row
    sd = np.concatenate([[0], np.cumsum(sc)[:-1]]).astype(np.int64)
    rd = np.concatenate([[0], np.cumsum(rc)[:-1]]).astype(np.int64)
    me = comm.rank
    # the peers only (a loop over every rank of a large run would cost more than a message)
    requests = [comm.Irecv(recv[rd[r]: rd[r] + rc[r]], source=int(r), tag=_EXCHANGE_TAG)
                for r in np.flatnonzero(rc) if r != me]
    requests += [comm.Isend(send[sd[r]: sd[r] + sc[r]], dest=int(r), tag=_EXCHANGE_TAG)
                 for r in np.flatnonzero(sc) if r != me]
    if sc[me] != rc[me]:
        raise ValueError(f"rank {me} sends itself {sc[me]} values but expects {rc[me]}")
    recv[rd[me]: rd[me] + rc[me]] = send[sd[me]: sd[me] + sc[me]]
    MPI.Request.Waitall(requests)
    return recv


#: the tag of alltoallv's messages (an exchange completes before the next one starts)
_EXCHANGE_TAG = 7141


def _checksum(ps):
    """(count, sum of the masses' bit patterns, sum of the ids) of the real particles, as
    exact integers: the same for the same set of particles in any order or place."""
    n = ps.n_real
    bits = int(ps.m[:n].view(np.uint64).sum(dtype=np.uint64))   # wraps: a sum mod 2^64
    return n, bits, int(ps.pid[:n].sum())


@dataclass
class SpreadOverRanks(Stage):
    """Each rank's own particles and its halo (module docstring); neighbours phase, after
    the Verlet skin's check and before the mirror ghosts and the neighbour search.

    support_ratio kappa; skin [m] the Verlet skin (0 without one); plane_point,
    plane_normal (k, dim): the mirror planes (their images decide the halo too);
    imbalance_limit: the busiest rank's pair count over the mean that cuts the boxes anew.
    """
    support_ratio: float
    skin: float
    plane_point: np.ndarray
    plane_normal: np.ndarray
    imbalance_limit: float = 1.1
    lo: np.ndarray = None          # the ranks' boxes (ranks, dim) [m]
    hi: np.ndarray = None
    send_index: np.ndarray = None  # own particles sent as halo, grouped by rank
    send_counts: np.ndarray = None
    recv_counts: np.ndarray = None
    index_holders: list = field(default_factory=list)   # stages whose `index` follows
    # the fields sent each step: those the step changes after their last HaloRefresh
    # (coupling/distributed.py's plan); all of them when the halo is new
    step_fields: tuple = HALO_FIELDS
    # the exchange's send and receive buffers of each set of fields (exchange)
    _buffers: dict = field(default_factory=dict, repr=False)
    migrations: int = 0            # particles that changed rank, over the run
    repartitions: int = 0
    halo_bytes: int = 0            # sent by this rank per exchange of all fields
    phase = "neighbours"
    reads = ("x", "h", "rebuild")
    writes = ("halo",)
    checkpoint_skip = ("ranks", "_buffers")

    def describe(self):
        ranks = getattr(self, "ranks", None)
        size = f"{ranks.size} " if ranks is not None else ""
        return (f"SpreadOverRanks: particles owned by {size}ranks (RCB by pair "
                f"count, rebalanced beyond {self.imbalance_limit:g} x the mean), halo "
                f"kappa h + skin")

    def distribute(self, ps, ranks, index_holders=(), pinned=None):
        """Keep this rank's share of the whole set of particles ps (every rank holds the
        same one): the first boxes by pair count where ps has a neighbour list (the
        band's calibration leaves one), else by particle count. index_holders: objects whose `index`
        (particle slots, ascending) must follow the particles as they move; pinned (n,)
        bool: particles that stay with the rank of their first box for good (a transition
        band's, which move with the far field). Returns the first boxes' owner of every
        particle (n,)."""
        self.ranks = ranks
        self.index_holders = list(index_holders)
        n = ps.n_real
        for k, st in enumerate(self.index_holders):
            tag = np.zeros(n, dtype=bool)
            tag[st.index] = True
            ps.extra[f"member_{k}"] = tag
        pinned = np.zeros(n, dtype=bool) if pinned is None else np.asarray(pinned, bool)
        ps.extra["pinned"] = pinned.copy()
        listed = ps.nbr_start.shape[0] == n + 1 and ps.nbr_start[-1] > 0
        weight = np.diff(ps.nbr_start).astype(np.float64) + 1.0 if listed else np.ones(n)
        self.lo, self.hi = rcb_boxes(ps.x[:n], weight, ranks.size)
        owner = owners(ps.x[:n], self.lo, self.hi)
        ps.keep_and_add(np.flatnonzero(owner == ranks.rank), None)
        self._reindex(ps)
        return owner

    def _reindex(self, ps):
        for k, st in enumerate(self.index_holders):
            st.index = np.flatnonzero(ps.extra[f"member_{k}"]).astype(np.int64)

    def __call__(self, ctx):
        ps = ctx.particles
        # the first step here builds everything (a list made before the particles spread,
        # by the band's calibration, has lost its columns)
        rebuild = bool(self.ranks.max(float(ctx.rebuild_neighbours))) or self.send_index is None
        if rebuild and not ctx.rebuild_neighbours and "x_at_build" in ps.extra:
            # another rank's particles moved past the skin: the list is built anew here too
            ps.extra["x_at_build"] = ps.x[: ps.n_real].copy()
            ps.extra["h_at_build"] = ps.h[: ps.n_real].copy()
        ctx.rebuild_neighbours = rebuild
        if rebuild:
            self._rebuild(ps)
        self.exchange(ps, HALO_FIELDS if rebuild else self.step_fields)

    # ------------------------------------------------------------ rebuild
    def _rebuild(self, ps):
        comm = self.ranks.comm
        n = ps.n_real
        rows = ps.nbr_start.shape[0] == n + 1 and ps.nbr_start[-1] > 0
        pairs = np.diff(ps.nbr_start).astype(np.float64) if rows else np.ones(n)
        # the boxes share out the particles that are not pinned (their pairs' work), so
        # that with each rank's pinned ones every rank has the mean work
        roams = ~ps.extra["pinned"]
        both = np.array(comm.allgather((float(pairs[roams].sum()), float(pairs[~roams].sum()))))
        loads = both.sum(axis=1)
        if loads.max() > self.imbalance_limit * loads.mean():
            self._repartition(ps, pairs + 1.0, np.maximum(loads.mean() - both[:, 1], 0.0))
        self._migrate(ps)
        self._halo_lists(ps)

    def _repartition(self, ps, weight, share):
        comm = self.ranks.comm
        roams = ~ps.extra["pinned"]
        x = np.vstack(comm.allgather(ps.x[: ps.n_real][roams]))
        w = np.concatenate(comm.allgather(weight[roams]))
        self.lo, self.hi = rcb_boxes(x, w, self.ranks.size, share)
        self.repartitions += 1

    def _migrate(self, ps):
        comm, size = self.ranks.comm, self.ranks.size
        before = comm.allreduce(_checksum(ps)[0]), self._global_checksum(ps)
        dest = owners(ps.x[: ps.n_real], self.lo, self.hi)
        dest[ps.extra["pinned"]] = self.ranks.rank
        leaving = np.flatnonzero(dest != self.ranks.rank)
        leaving = leaving[np.argsort(dest[leaving], kind="stable")]
        send_counts = np.bincount(dest[leaving], minlength=size).astype(np.int64)
        recv_counts = np.array(comm.alltoall(list(send_counts)), dtype=np.int64)
        moved = comm.allreduce(int(leaving.size))
        if moved:
            state = ps.state_of(leaving)
            incoming = {}
            for name, rows in state.items():
                got = alltoallv(comm, rows, send_counts, recv_counts)
                dtype = rows.dtype
                incoming[name] = got.astype(dtype).reshape((-1,) + rows.shape[1:])
            keep = np.flatnonzero(dest == self.ranks.rank)
            ps.keep_and_add(keep, incoming if recv_counts.sum() else None)
            self._reindex(ps)
            self.migrations += moved
        after = comm.allreduce(_checksum(ps)[0]), self._global_checksum(ps)
        if after != before:
            raise RunUnstable(f"migration between ranks lost or duplicated particles: "
                              f"(count, mass bits, ids) {before} before, {after} after")

    def _global_checksum(self, ps):
        _, bits, ids = _checksum(ps)
        parts = self.ranks.comm.allgather((bits, ids))
        return (sum(b for b, _ in parts) % (1 << 64), sum(i for _, i in parts))

    def _halo_lists(self, ps):
        comm, me, size = self.ranks.comm, self.ranks.rank, self.ranks.size
        n = ps.n_real
        h_max = self.ranks.max(float(ps.h[:n].max(initial=0.0)))
        reach = self.support_ratio * h_max + self.skin
        # the cubes of side reach that hold each rank's particles: a particle within reach
        # of one lies in the cube of its own or in one of the 3^dim around it
        mine = np.unique(voxel_keys(ps.x[:n], reach))
        occupied = comm.allgather(mine)
        pts, src = mirror_images(ps.x[:n], reach, self.plane_point, self.plane_normal)
        # by cube, not by particle: the cubes of the particles (and images), the cubes
        # around each, and which other rank has particles in one of those
        cells = np.floor(pts / reach).astype(np.int64)
        _, first, cube_of = np.unique(_keys(cells), return_index=True, return_inverse=True)
        around = neighbour_voxel_keys((cells[first] + 0.5) * reach, reach)   # (cubes, 3^dim)
        lists, counts = [], np.zeros(size, dtype=np.int64)
        for r in range(size):
            if r == me:
                continue
            keys = occupied[r]
            at = np.clip(np.searchsorted(keys, around), 0, max(keys.size - 1, 0))
            near_cube = (keys[at] == around).any(axis=1) if keys.size else np.zeros(first.size, bool)
            near = np.unique(src[near_cube[cube_of.ravel()]])
            lists.append(near)
            counts[r] = near.size
        self.send_index = (np.concatenate(lists) if lists else np.zeros(0, np.int64)).astype(np.int64)
        self.send_counts = counts
        self.recv_counts = np.array(comm.alltoall(list(counts)), dtype=np.int64)
        ps.n_ghost = 0
        ps.n_halo = int(self.recv_counts.sum())
        ps.ensure_capacity(n + ps.n_halo)
        width = sum(int(np.prod(getattr(ps, f).shape[1:], dtype=np.int64)) for f in HALO_FIELDS)
        self.halo_bytes = int(self.send_index.size) * width * 8

    # ------------------------------------------------------------ exchange
    def exchange(self, ps, names):
        """Send the fields `names` of the own particles in the send lists; the halo slots
        n_real.. n_real + n_halo - 1 receive the other ranks' (grouped by rank)."""
        n = ps.n_real
        widths = [int(np.prod(particle_field(ps, f).shape[1:], dtype=np.int64)) for f in names]
        shape = (self.send_index.size, ps.n_halo, sum(widths))
        # the buffers of these fields, kept while the halo lists stay
        buffers = self._buffers.get(names)
        if buffers is None or buffers[0] != shape:
            buffers = (shape, np.empty(shape[::2]), np.empty(shape[1:]))
            self._buffers[names] = buffers
        _, send, got = buffers
        col = 0
        for f, width in zip(names, widths):
            arr = particle_field(ps, f)
            send[:, col: col + width] = arr[self.send_index].reshape(shape[0], width)
            col += width
        alltoallv(self.ranks.comm, send, self.send_counts, self.recv_counts, got)
        col = 0
        for f, width in zip(names, widths):
            arr = particle_field(ps, f)
            arr[n: n + ps.n_halo] = got[:, col: col + width].reshape((ps.n_halo,) + arr.shape[1:])
            col += width


class HaloRefresh(Stage):
    """The halo takes the other ranks' new values of `names` (changed by a stage of this
    step) before a stage that reads them of its neighbours; the mirror ghosts of halo
    particles follow. Inserted by the plan of distributed particles, in that stage's phase
    (the class's phase and reads are those of one instance; each sets its own)."""
    phase = "state"
    reads = ("halo",)
    writes = ("halo",)

    def __init__(self, spread, names, phase):
        self.spread = spread
        self.names = tuple(names)
        self.phase = phase
        self.reads = self.names + ("halo",)

    def describe(self):
        return f"HaloRefresh: {', '.join(self.names)} of the other ranks' particles"

    def __call__(self, ctx):
        ps = ctx.particles
        self.spread.exchange(ps, self.names)
        if ps.n_ghost:
            refresh_ghosts(ps, ctx.gravity)
            if "v_pred" in self.names:
                boundaries.mirror_vector_to_ghosts(ps.n_sources, ps.n_ghost, ps.ghost_source,
                                                   ps.ghost_velocity_map, ps.v_pred[: ps.n_total])
