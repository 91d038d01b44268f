"""The rigid pounder: a truncated cone falling along the vertical axis onto the SPH soil.

Geometry: axis x = y = 0 (2-D: x = 0, a prism of trapezoidal section), bottom face at
height z_b, radius R_b there and R_t at the top, height H. The signed distance of a point
to the solid is the largest signed distance to the bottom, top and side planes of its
(r, s) section (r the distance to the axis, s = z - z_b): exact inside and in front of each
face, a little short of the true distance next to an edge, where contact starts early.

Contact (penalty, frictionless): a particle is a sphere of radius r_c = dx/2; where its
distance d to the solid is below r_c it is pushed out along the face normal with
f = k (r_c - d), k = contact_stiffness * M dx^(d-2) (M the soil's P-wave modulus: a
particle pushed by its own size feels the stiffness of the soil it replaces, so the
contact does not lower the stable time step). The pounder takes the opposite vertical
force; the lateral one goes to the guide that keeps it on the axis (an external impulse,
no work). Energy: the penalty potential 1/2 k (r_c - d)^2 is part of the budget.

The pounder moves under gravity and the contact force by the same leap-frog as the particles.
In a model cut by symmetry planes through the axis only that fraction of the pounder (and
of its mass) is modelled, like the soil.

Pull-out ([impactor] pull_time, pull_velocity): from pull_time on, the pounder is a kinematic
constraint rising at pull_velocity (a crane pulling it out of its crater). The kick that holds
its velocity there, a = (v_pull - v)/dt_kick, is split as a support's is (sph/integrate.py):
gravity and contact as before, and the crane's force f = M (a - F/M + g), whose impulse
dt_kick f and work dt_kick f (v_old + v_new)/2 enter the budget's external impulse and work,
so that the budget closes as it does without the pull.
"""
import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from core.stages import Stage


@njit(cache=True)
def _cone_distance(px, py, pz, dim, z_b, r_b, r_t, height):
    """(signed distance, n_r, n_s) of a point to the truncated cone; n outward in (r, s)."""
    if dim == 3:
        r = math.sqrt(px * px + py * py)
    else:
        r = abs(px)
    s = pz - z_b
    # bottom face: outward normal -s; top face: +s
    d = -s
    nr, ns = 0.0, -1.0
    if s - height > d:
        d, nr, ns = s - height, 0.0, 1.0
    # side: line through (r_b, 0) and (r_t, height); outward normal (height, -(r_t - r_b))
    lr, ls = height, -(r_t - r_b)
    norm = math.sqrt(lr * lr + ls * ls)
    lr /= norm
    ls /= norm
    side = (r - r_b) * lr + s * ls
    if side > d:
        d, nr, ns = side, lr, ls
    return d, nr, ns


@njit(cache=True, parallel=True)
def add_cone_contact(x, n_real, z_b, r_b, r_t, height, contact_radius, stiffness, m,
                     inout_dv_dt, out_force, out_energy, out_depth):
    """Penalty contact of the particles with the cone (module docstring).

    x (n, dim) [m]; stiffness k [N/m] (2-D: per metre of thickness); m (n,) [kg];
    inout_dv_dt (n_real, dim) incremented [m/s^2]; out_force (n_real, dim) overwritten:
    the force on each particle [N]; out_energy (n_real,) the penalty energy [J];
    out_depth (n_real,) the depth of each particle centre inside the solid [m] (0 outside).
    """
    dim = x.shape[1]
    for i in prange(n_real):
        for a in range(dim):
            out_force[i, a] = 0.0
        out_energy[i] = 0.0
        out_depth[i] = 0.0
        pz = x[i, dim - 1]
        py = x[i, 1] if dim == 3 else 0.0
        d, nr, ns = _cone_distance(x[i, 0], py, pz, dim, z_b, r_b, r_t, height)
        if d >= contact_radius:
            continue
        out_depth[i] = max(-d, 0.0)
        pen = contact_radius - d
        f = stiffness * pen
        out_energy[i] = 0.5 * stiffness * pen * pen
        if dim == 3:
            r = math.sqrt(x[i, 0] ** 2 + py * py)
            if r > 0.0:
                out_force[i, 0] = f * nr * x[i, 0] / r
                out_force[i, 1] = f * nr * py / r
        else:
            if x[i, 0] != 0.0:
                out_force[i, 0] = f * nr * math.copysign(1.0, x[i, 0])
        out_force[i, dim - 1] = f * ns
        for a in range(dim):
            inout_dv_dt[i, a] += out_force[i, a] / m[i]


@dataclass
class Pounder:
    """State of the rigid truncated cone (SI)."""
    height: float
    bottom_radius: float
    top_radius: float
    density: float
    mass: float                  # of the modelled fraction [kg]
    fraction: float              # of the whole pounder in the model (1, 1/2, 1/4)
    z_bottom: float              # [m]
    velocity: float              # vertical [m/s], negative downwards
    z_bottom0: float = 0.0
    ground: float = 0.0          # level of the undisturbed ground [m]
    contact_radius: float = 0.0  # [m]
    force: float = 0.0           # vertical contact force on it [N]
    contact_energy: float = 0.0  # [J]
    max_depth: float = 0.0       # deepest particle centre inside it, over the run [m]
    pull_time: float | None = None   # from then on it rises at pull_velocity [s] (None: never)
    pull_velocity: float = 0.0       # [m/s], upwards
    pull_force: float = 0.0          # the crane's vertical force on it, last step [N]

    @staticmethod
    def volume(height, r_b, r_t, dim):
        if dim == 3:
            return math.pi * height * (r_b * r_b + r_b * r_t + r_t * r_t) / 3.0
        return height * (r_b + r_t)   # 2-D: the trapezoid's area per metre of thickness


@dataclass
class PounderContact(Stage):
    """Penalty contact between the pounder and the particles; rates phase."""
    pounder: Pounder
    contact_radius: float
    stiffness: float
    phase = "rates"
    reads = ("x", "dv_dt")
    writes = ("dv_dt",)

    def describe(self):
        p = self.pounder
        return (f"PounderContact: truncated cone H={p.height:g} m, R={p.bottom_radius:g}-"
                f"{p.top_radius:g} m, mass {p.mass:.4g} kg ({p.fraction:g} of it), "
                f"k={self.stiffness:.3g} N/m, r_c={self.contact_radius:g} m")

    def __call__(self, ctx):
        ps, p = ctx.particles, self.pounder
        n = ps.n_real
        force = ps.require("contact_force", (ps.dim,))
        energy = ps.require("contact_energy")
        depth = ps.require("contact_depth")
        add_cone_contact(ps.x, n, p.z_bottom, p.bottom_radius, p.top_radius, p.height,
                         self.contact_radius, self.stiffness, ps.m, ps.dv_dt, force, energy, depth)
        # the force, energy and depth of every rank's particles (core.stages.OneRank)
        local = np.concatenate([force.sum(axis=0), [energy.sum()]])
        total = ctx.ranks.sum(local) if ctx.ranks.size > 1 else local
        p.max_depth = max(p.max_depth, ctx.ranks.max(float(depth.max(initial=0.0))))
        p.force = -float(total[ps.dim - 1])
        p.contact_energy = float(total[ps.dim])
        total = total[: ps.dim]
        # the guide takes the lateral reaction: an external impulse on the whole system
        lateral = np.zeros(3)
        lateral[: ps.dim - 1] = total[:-1]
        ctx.impulse_external += ctx.dt_kick * lateral


@dataclass
class PounderMotion(Stage):
    """Leap-frog of the pounder under gravity and the contact force; integrate phase."""
    pounder: Pounder
    g: float     # [m/s^2], positive: gravity points to -z
    phase = "integrate"
    reads = ("dt",)
    writes = ("pounder",)

    def describe(self):
        p = self.pounder
        pull = ("" if p.pull_time is None else
                f"; pulled up at {p.pull_velocity:g} m/s from t = {p.pull_time:g} s")
        return "PounderMotion: rigid body on the vertical axis, gravity and contact" + pull

    def __call__(self, ctx):
        p = self.pounder
        a = p.force / p.mass - self.g
        if p.pull_time is not None and ctx.time >= p.pull_time:
            # the crane holds v at pull_velocity; its force is external (module docstring)
            v_old = p.velocity
            p.pull_force = p.mass * ((p.pull_velocity - v_old) / ctx.dt_kick - a)
            ctx.impulse_external[ctx.particles.dim - 1] += ctx.dt_kick * p.pull_force
            ctx.work_external += ctx.dt_kick * p.pull_force * 0.5 * (v_old + p.pull_velocity)
            p.velocity = p.pull_velocity
        else:
            p.velocity += ctx.dt_kick * a
        p.z_bottom += ctx.dt * p.velocity

    def record(self, ctx, row):
        p = self.pounder
        v_half = p.velocity
        z_half = p.z_bottom - 0.5 * ctx.dt_prev * v_half
        row["impactor_kinetic_energy"] += 0.5 * p.mass * v_half * v_half
        row["potential_energy"] += p.mass * self.g * (z_half - p.z_bottom0)
        row["contact_energy"] = row.get("contact_energy", 0.0) + p.contact_energy
        row["impactor_z"] = p.z_bottom
        row["impactor_vz"] = v_half
        # how far its bottom (with the particles' contact radius) is below the ground
        row["impactor_penetration"] = p.ground - (p.z_bottom - p.contact_radius)
        row["impactor_force"] = p.force
        row["impactor_max_penetration"] = p.max_depth
        dim_axis = {2: "momentum_y", 3: "momentum_z"}
        row[dim_axis[ctx.particles.dim]] += p.mass * v_half
        g_axis = {2: "impulse_y", 3: "impulse_z"}
        row[g_axis[ctx.particles.dim]] -= p.mass * self.g * ctx.kick_time


def axis_fraction(scene):
    """The fraction of an axisymmetric body that the model holds: 1/2 per symmetry plane
    through the vertical axis (x = 0, and y = 0 in 3-D)."""
    count = 0
    for bd in scene.boundaries:
        if bd.kind != "symmetry":
            continue
        n = np.array(bd.normal) / np.linalg.norm(bd.normal)
        on_axis = abs(np.dot(np.array(bd.point)[:-1], n[:-1])) < 1e-12 and abs(n[-1]) < 1e-12
        if on_axis:
            count += 1
    return 0.5 ** count


def build_pounder(scene, ground, contact_modulus):
    """The pounder of [impactor] above the ground [m] with the speed `velocity` at first
    contact (it gains speed in the gap under gravity), and its contact stiffness
    k = contact_stiffness * M dx^(d-2), M = contact_modulus [Pa] (module docstring).

    Returns (Pounder, stiffness [N/m])."""
    imp = scene.impactor
    dim, dx = scene.dimension, scene.sph.spacing
    g = -scene.run.gravity[-1]
    gap = imp.gap if imp.gap is not None else 0.5 * dx
    contact_radius = 0.5 * dx
    z_b = ground + gap + contact_radius
    speed = math.sqrt(max(imp.velocity ** 2 - 2.0 * g * gap, 0.0))
    fraction = axis_fraction(scene)
    mass = imp.density * Pounder.volume(imp.height, imp.bottom_radius, imp.top_radius, dim) * fraction
    pounder = Pounder(imp.height, imp.bottom_radius, imp.top_radius, imp.density, mass, fraction,
                      z_b, -speed, z_bottom0=z_b, ground=ground, contact_radius=contact_radius,
                      pull_time=imp.pull_time, pull_velocity=imp.pull_velocity or 0.0)
    return pounder, imp.contact_stiffness * contact_modulus * dx ** (dim - 2)
