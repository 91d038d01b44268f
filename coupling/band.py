"""Transition band between the SPH near field and the FE far field (docs/coupling.md).

In a band where particles and elements overlap, alpha(x) rises from 0 at the FE mesh's inner
edge to 1 at the SPH region's outer edge. FE cells carry stiffness and mass weighted by alpha
(fem.FarFieldOptions.cell_weight), band particles their stress weighted by 1 - alpha
(Particles.stress_weight). Band particles are moved by the FE interpolation at their
reference positions X_p (x_p = X_p + N u, v_p = N v); their SPH forces go to the element
nodes through the same shape functions, their inertia (1 - alpha) m_p to the lumped mass.

- momentum: pair forces are antisymmetric and the shape functions a partition of unity;
- consistency: a uniform stress is an equilibrium, since (1 - alpha) + alpha = 1 in the
  continuum, and discretely once the weights are calibrated (coupling/calibration.py);
- energy: the band's kinetic energy is the FE's; the forces the band hands to the FE do the
  work the particles would have taken, so they are internal to the coupled budget.
"""
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI
from numba import njit

from core.errors import FarFieldError
from core.stages import Stage


@njit(cache=True)
def band_nodal_forces(mine, alpha, m, dv_dt, gravity, rows, weights, out_nodal):
    """out_nodal[rows[p, a]] = sum_p N_a(X_p) m_i (dv_i/dt - alpha_p g), i = mine[p]: the band
    particles' SPH forces less the far field's share of their weight [N] (overwritten)."""
    out_nodal[:] = 0.0
    for p in range(mine.shape[0]):
        i = mine[p]
        for d in range(out_nodal.shape[1]):
            f = m[i] * (dv_dt[i, d] - alpha[p] * gravity[d])
            for a in range(rows.shape[1]):
                out_nodal[rows[p, a], d] += weights[p, a] * f


@njit(cache=True)
def interpolate_band_kinematics(u_nodal, v_nodal, rows, weights, held, lag, out):
    """out[held[p]] = (N u + lag N v, N v) at band particle p (N_a = weights[p, a] at the
    nodes rows[p, a]): its displacement carried lag [s] ahead, and its velocity."""
    dim = u_nodal.shape[1]
    for p in range(held.shape[0]):
        q = held[p]
        for d in range(dim):
            u = 0.0
            v = 0.0
            for a in range(rows.shape[1]):
                u += weights[p, a] * u_nodal[rows[p, a], d]
                v += weights[p, a] * v_nodal[rows[p, a], d]
            out[q, d] = u + lag * v
            out[q, dim + d] = v


@njit(cache=True)
def move_band_particles(index, reference, kinematics, dt_kick, x, v, dv_dt, v_previous):
    """x = X + u, v from kinematics ((k, 2 dim): u then v), dv/dt = (v - v_previous) / dt_kick
    (unless dt_kick = 0) for the band particles index; v_previous <- v."""
    dim = x.shape[1]
    for q in range(index.shape[0]):
        i = index[q]
        for d in range(dim):
            vq = kinematics[q, dim + d]
            x[i, d] = reference[q, d] + kinematics[q, d]
            if dt_kick > 0.0:
                dv_dt[i, d] = (vq - v_previous[q, d]) / dt_kick
            v[i, d] = vq
            v_previous[q, d] = vq


@dataclass(frozen=True)
class BandOnMesh:
    """The band in the numbering of the far field's MeshRecord, the same on every rank
    (couple_far_field): the cell holding each band particle (TransitionBand.index order) and
    its shape functions there, and the cells' stiffness and mass weights w_K, w_M."""
    cells: np.ndarray              # (k,) int64
    shape_functions: np.ndarray    # (k, dim + 1)
    stiffness_weight: np.ndarray   # (c,)
    mass_weight: np.ndarray        # (c,)


class TransitionBand:
    """The band particles, their FE interpolation and the nodes it touches.

    Under MPI every rank holds all the particles (the SPH side is the same on every rank)
    and interpolates the band particles in the cells it owns (``held``); their positions and
    velocities are then summed over the ranks, so that every rank has them all. With the
    particles spread over ranks (coupling/distributed.py) a rank owns the band particles of
    its box and holds the cells of its part of the mesh; BandSpread carries the
    accelerations from the owners to the holders and the kinematics back."""

    def __init__(self, ps, far_field, alpha, gravity, index):
        """ps: Particles, their stress weights already set (couple_far_field sets them);
        far_field: fem FarField built with cell_weight = alpha;
        alpha: callable (k, dim) points -> (k,) in [0, 1], the FE's share of the mass;
        gravity (dim,) [m/s^2];
        index: the particles slaved to the far field, those its mesh covers (also where
        alpha = 0: a free particle must not see a neighbour whose weight is below 1).
        Collective."""
        self.index = np.asarray(index, dtype=np.int64)
        self.far_field_share = alpha
        self.alpha = np.clip(np.asarray(alpha(ps.x[self.index]), dtype=float), 0.0, 1.0)
        self.reference = ps.x[self.index].copy()
        held, nodes, weights = far_field.locate(self.reference)
        missing = self.index.size - far_field.comm.allreduce(held.size)
        if missing:
            raise FarFieldError(f"{missing} band particles lie outside the far-field mesh: "
                                "the mesh must cover the band")
        self.held = np.asarray(held, dtype=np.int64)
        nodes = np.asarray(nodes, dtype=np.int64)
        self.weights = np.ascontiguousarray(weights)
        self.touched = np.unique(nodes)
        # rows into the touched nodes of each held particle's cell (N_a = weights)
        row_of = np.full(int(self.touched.max(initial=-1)) + 1, -1, dtype=np.int64)
        row_of[self.touched] = np.arange(self.touched.size)
        self.rows = np.ascontiguousarray(row_of[nodes])
        self.gravity = np.asarray(gravity, dtype=float)
        ps.free[self.index] = False
        # the share of each particle's weight that is not in the far field's own gravity
        share = ps.require("gravity_share", (), fill=1.0)
        share[self.index] = 1.0 - self.alpha
        self._alpha_held = self.alpha[self.held]
        extra = ((1.0 - self._alpha_held) * ps.m[self.mine])[:, None] * self.weights
        far_field.add_lumped_mass(nodes.ravel(), extra.ravel())
        self.far_field = far_field
        dim = ps.dim
        self._nodal = np.zeros((self.touched.size, dim))
        self._u_nodal = np.zeros((self.touched.size, dim))
        self._v_nodal = np.zeros((self.touched.size, dim))
        # x - X and v of every band particle, [:, :dim] and [:, dim:] (summed over ranks)
        self._kinematics = np.zeros((self.index.size, 2 * dim))
        self._v_previous = ps.v[self.index].copy()
        self.on_mesh = None       # BandOnMesh, set by couple_far_field
        # particles spread over ranks: the exchange between the rank that holds a band
        # particle's cell and the rank that owns the particle (BandSpread), else None
        self.spread = None
        self.geostatic = None     # the coupled geostatic start's CoupledGeostaticEquilibrium

    @property
    def mine(self):
        """(held,) the slots of the band particles this rank's cells hold (index follows
        the particles when they are spread over ranks)."""
        return self.index[self.held]


class BandSpread:
    """The band's exchange when the particles are spread over ranks (coupling/distributed.py
    localise_band): a band particle is owned by the rank of its box (it never moves to
    another) and interpolated by the rank that holds its far-field cell. The holder's
    tables (TransitionBand.rows, weights, _alpha_held) are sorted by (owner, band id), the
    owner's (index, reference, _v_previous) by slot; `order` lists the owner's band
    particles sorted by (holder, band id), the order in which it sends and receives.

    mass_held (k_held,) [kg]: the masses of the particles in this rank's cells; to_owners,
    from_holders (ranks,): how many rows this rank sends to each owner and receives from
    each holder."""

    def __init__(self, comm, mass_held, to_owners, from_holders, order):
        self.comm = comm
        self.mass_held = mass_held
        self.to_owners = to_owners
        self.from_holders = from_holders
        self.order = order

    checkpoint_skip = ("comm",)

    def held_accelerations(self, ps, index):
        """(rows, masses, accelerations) of the band particles in this rank's cells, their
        owners' dv/dt (one exchange, sph.halo.alltoallv): what band_nodal_forces takes."""
        from sph.halo import alltoallv
        send = ps.dv_dt[index[self.order]]
        got = alltoallv(self.comm, send, self.from_holders, self.to_owners)
        got = got.reshape(self.mass_held.size, ps.dim)
        return np.arange(self.mass_held.size), self.mass_held, got

    def kinematics_to_owners(self, kinematics):
        """The (u, v) rows this rank interpolated, at the ranks that own the particles; the
        rows of this rank's own band particles in its slot order."""
        from sph.halo import alltoallv
        got = alltoallv(self.comm, kinematics, self.to_owners, self.from_holders)
        got = got.reshape(self.order.size, kinematics.shape[1])
        out = np.empty_like(got)
        out[self.order] = got
        return out


@dataclass
class BandForcesToFarField(Stage):
    """The band particles' SPH forces, less the far field's share alpha of their weight,
    onto the element nodes through the shape functions (to_fe)."""
    band: TransitionBand
    phase = "to_fe"
    reads = ("dv_dt",)
    writes = ("fe_forces",)

    def describe(self):
        return (f"BandForcesToFarField: {self.band.index.size} band particles onto "
                f"{self.band.touched.size} nodes")

    def __call__(self, ctx):
        b, ps = self.band, ctx.particles
        if ctx.step == 0:   # the velocities the run starts from (BandKinematics needs them)
            b._v_previous[:] = ps.v[b.index]
        if b.spread is None:
            mine, m, dv_dt = b.mine, ps.m, ps.dv_dt
        else:   # the accelerations of the particles in this rank's cells, from their owners
            mine, m, dv_dt = b.spread.held_accelerations(ps, b.index)
        band_nodal_forces(mine, b._alpha_held, m, dv_dt, b.gravity, b.rows, b.weights, b._nodal)
        b.far_field.add_nodal_forces(b.touched, b._nodal)


@dataclass
class BandKinematics(Stage):
    """Band particles follow the far field: x = X + N u^{n+1}, v = N v^{n+1/2} (after the
    leap-frog, which they must not take); a subcycled far field's u, short of t^{n+1},
    is carried there with v. Collective under MPI."""
    band: TransitionBand
    phase = "integrate"
    reads = ("fe_state",)
    writes = ("x", "v")

    def describe(self):
        return "BandKinematics: band particles move with the far-field interpolation"

    def __call__(self, ctx):
        b, ps = self.band, ctx.particles
        ff = b.far_field
        ff.sync_ghosts()   # collective: every rank, whether or not it reads ghosts
        ff.displacements(b.touched, out=b._u_nodal)
        ff.velocities(b.touched, out=b._v_nodal)
        kin = b._kinematics
        # a subcycled far field's displacement is behind t^{n+1} (FarFieldStep), by 0 else
        interpolate_band_kinematics(b._u_nodal, b._v_nodal, b.rows, b.weights, b.held,
                                    ctx.time + ctx.dt - ff.time, kin)
        if b.spread is not None:   # to the ranks that own the particles
            kin = b.spread.kinematics_to_owners(kin)
        elif ff.comm.size > 1:   # each is held by one rank, zeros elsewhere
            ff.comm.Allreduce(MPI.IN_PLACE, kin, op=MPI.SUM)
        # their acceleration is the far field's, not their own SPH force over their mass:
        # the next step's predicted velocity (PredictVelocity) must use it
        move_band_particles(b.index, b.reference, kin, ctx.dt_kick, ps.x, ps.v, ps.dv_dt,
                            b._v_previous)
        if ff.comm.size > 1 and b.spread is None:
            kin[:] = 0.0


def near_field_distance(ffs, dim):
    """fn(points (k, dim)) -> (k,) [m]: the distance from the near field into the far-field
    mesh, negative inside the near field. The crater mesh's near field is its hole, a
    cylinder of radius near_field_radius about the vertical axis (or a box) down to
    near_field_depth below the ground z = 0 (meshes/crater.py); the bar's is x > length."""
    if ffs.mesh == "bar":
        return lambda x: ffs.length - x[:, 0]
    radius, depth = ffs.near_field_radius, ffs.near_field_depth

    def distance(x):
        z = x[:, -1]
        if dim == 2 or ffs.near_field == "box":
            lateral = np.max(np.abs(x[:, :-1]), axis=1) - radius
        else:
            lateral = np.linalg.norm(x[:, :-1], axis=1) - radius
        below = -depth - z
        outside = np.sqrt(np.maximum(lateral, 0.0) ** 2 + np.maximum(below, 0.0) ** 2)
        return np.where((lateral > 0) | (below > 0), outside, np.maximum(lateral, below))
    return distance
