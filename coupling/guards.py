"""What stops a run whose answer would be wrong (exit 3) or refuses it before it starts
(exit 2): DESIGN.md's "a run that exits 0 promises its answer to the accuracy it reports".

Before the run (`crater run` and `crater check`, coupling/cli.py), exit 2:
- a fixed `run.time_step` above the stable step that the initial state already shows
  (stable_steps_at_start): the SPH step of eq. (19) at the largest accepted C_CFL
  (coupling/scene.py CFL_LIMIT), s the largest initial speed of a particle that has
  neighbours (below), the Rayleigh damping's limits at that C_CFL (sph/material_damping.py
  RayleighTimeStep), and the far field's critical step at its proven safety factor
  (fem.DEFAULT_CFL_SAFETY: 2 / omega_e >= 0.505 h_e / c_p over every element shape tried,
  docs/far_field.md, section 2) when it shares the common step (not subcycled).

While running (coupling/loop.py), exit 3 with step, time, where and what:
- every step, before it is taken: a fixed run.time_step against the same limits at the
  current state (check_fixed_step_now), eq. (19) now with s, the largest speed of a particle
  that has neighbours (a particle alone in its support, thrown clear of the rest, has no
  pair for its speed to cross: it flies on its straight line exactly,
  tests/stability/test_thrown_particles.py);
- every step: non-finite particles (diagnostics.check_finite), far-field energies and
  fields (check_far_field), the pounder's state, a particle centre more than half a
  spacing inside the pounder (the contact has failed: the pounder passes through the
  soil), the pounder's bottom below the free SPH soil (PounderWatch), a free particle more
  than a spacing beyond the near field's edge (coupling/near_field_watch.py), a receiver's
  velocity not finite (Simulation.update_ppv);
- every output row: a non-finite number in it (check_row), and the energy guard
  (check_energy): |energy_balance| over the energy scale above `run.energy_limit`.
"""
import math

import numpy as np

from core.errors import RunUnstable, SceneError

#: The energy guard must raise no false alarm at the start of a run, where the energies
#: are small. diagnostics.Budget's scale has a floor, the preload strain energy (a soil at
#: rest); the guard adds two (energy_floor, start_shift):
#: - its scale is at least ENERGY_ROUND_OFF x the weight of everything that moves
#:   (particles and pounder) x the size of the particles' box: below that the potential
#:   energy, a sum of m g (x - x0) over coordinates of that size, is round-off (a body at
#:   rest without preload: round-off against round-off);
#: - a balance within START_SHIFT_SHARE x the leap-frog's start shift never trips it. The
#:   staggered energy of a body starting from rest under a force F is shifted by
#:   -dt^2/8 F.M^-1 F by the first half kick (docs/far_field.md, section 2), for gravity
#:   M g^2 dt0^2 / 8: at the first step a third of the energy so far (an elastic box
#:   falling from rest onto a floor: balance -2.0e-6 J against a scale of 5.8e-6 J, 0.35,
#:   the shift of its whole mass 2.1e-6 J), which tripped the guard before this
#:   tolerance. The shift stays constant while the scale grows: in the crater scene
#:   (2.8 J at 250 mm, 0.46 J at 150 mm) it is under 4e-5 of the scale from the first step.
ENERGY_ROUND_OFF = 1e-12
START_SHIFT_SHARE = 4.0

#: the energies of a history row that make up the budget, with the words of the messages
ENERGY_TERMS = (("kinetic_energy", "SPH kinetic"), ("internal_energy", "SPH internal"),
                ("fem_kinetic_energy", "far-field kinetic"), ("fem_strain_energy", "far-field strain"),
                ("impactor_kinetic_energy", "pounder kinetic"), ("potential_energy", "potential"),
                ("contact_energy", "contact"), ("absorbed_energy", "absorbed"),
                ("damped_energy", "damped"), ("external_work", "external work"))


# ------------------------------------------------------------------ the step size
def material_sound_speed(ps, materials, index):
    """(n_real,) the sound speed of each particle at its current density [m/s], as the
    stress stages set it: sqrt(M / rho) for elastic and MAT_005 soil, c0 (rho / rho0)^((gamma
    - 1) / 2) for a Tait fluid (sph/stress.py)."""
    from .materials import Tait
    c = np.zeros(ps.n_real)
    for name, idx in index.items():
        mat = materials[name]
        if isinstance(mat, Tait):
            c[idx] = mat.sound_speed * (ps.rho[idx] / mat.density) ** (0.5 * (mat.exponent - 1.0))
        else:
            c[idx] = np.sqrt(mat.p_wave_modulus / ps.rho[idx])
    return c


def _cfl_limit():
    from .scene import CFL_LIMIT
    return CFL_LIMIT


def _damping_limits(sim, h, c):
    """[(limit [s], what)] of the Rayleigh damping's RayleighTimeStep at C_CFL = CFL_LIMIT."""
    from sph.material_damping import RayleighTimeStep
    st = sim.plan.first(RayleighTimeStep)
    if st is None:
        return []
    cl, out = _cfl_limit(), []
    if st.a1 > 0.0:
        idx = st.index
        k = int(np.argmin(h[idx] ** 2 / c[idx] ** 2))
        out.append((cl * h[idx[k]] ** 2 / (st.a1 * c[idx[k]] ** 2),
                    f"the Rayleigh damping's C h^2 / (a1 c^2) at C_CFL {cl:g}, particle "
                    f"{int(sim.particles.pid[idx[k]])}"))
    if st.a0 > 0.0:
        out.append((cl / st.a0, f"the Rayleigh damping's C / a0 at C_CFL {cl:g}"))
    return out


def _far_field_limit(sim):
    """[(limit, what)] of a far field on the common step, at its proven safety factor."""
    from fem import DEFAULT_CFL_SAFETY

    from .far_field import FarFieldTimeStep
    st = sim.plan.first(FarFieldTimeStep)
    if st is None:
        return []
    return [(st.far_field.critical_time_step(DEFAULT_CFL_SAFETY),
             f"the far field's critical step, FarField.critical_time_step at safety "
             f"{DEFAULT_CFL_SAFETY:g}")]


def _sph_limit(ps, h, c, speed):
    """(limit, what) of eq. (19) at CFL_LIMIT with the speed s [m/s]."""
    n = ps.n_real
    cl = _cfl_limit()
    k = int(np.argmin(h[:n] / (c[:n] + speed)))
    return (cl * h[k] / (c[k] + speed),
            f"eq. (19) at C_CFL {cl:g}, particle {int(ps.pid[k])}: h {h[k]:.3g} m, c "
            f"{c[k]:.4g} m/s, s {speed:.4g} m/s")


def _paired_speed(ps, paired):
    """The largest |v| [m/s] of the real particles flagged in paired (n_real,)."""
    n = ps.n_real
    return math.sqrt(float(np.max(np.sum(ps.v[:n][paired] ** 2, axis=1), initial=0.0)))


def stable_steps_at_start(sim):
    """[(limit [s], what)] the initial state already shows (module docstring); the
    neighbours are searched here among the real particles (the run's list is not built)."""
    from sph.kernels import KERNEL_IDS, SUPPORT_RATIO
    from sph.neighbours import build_neighbour_list
    out = []
    ps = sim.particles
    if ps is not None and ps.n_real:
        n = ps.n_real
        c = material_sound_speed(ps, sim.materials, sim.index)
        kappa = SUPPORT_RATIO[KERNEL_IDS[sim.scene.sph.kernel]]
        start, _ = build_neighbour_list(ps.x[:n], ps.h[:n], n, kappa)
        out.append(_sph_limit(ps, ps.h[:n], c, _paired_speed(ps, np.diff(start) > 0)))
        out += _damping_limits(sim, ps.h[:n], c)
    return out + _far_field_limit(sim)


def check_fixed_time_step(sim):
    """Raise SceneError (exit 2) when run.time_step exceeds a stable step of the initial
    state; nothing when the step is not fixed."""
    dt = sim.scene.run.time_step
    if dt is None:
        return
    limits = stable_steps_at_start(sim)
    if sim.ranks.size > 1:   # spread particles: every rank's limits, so that all agree
        limits = [lw for part in sim.comm.allgather(limits) for lw in part]
    if not limits:
        return
    limit, what = min(limits, key=lambda lw: lw[0])
    if dt > limit:
        raise SceneError(f"run.time_step: {dt:.4g} s is above the stable step {limit:.4g} s "
                         f"({what}); give at most that, or leave run.time_step out for the "
                         "CFL step")


def stable_steps_now(sim):
    """[(limit [s], what)] at the current state, after the step's neighbour, state and
    timestep stages (module docstring: s of the particles that have neighbours)."""
    ctx, out = sim.ctx, []
    ps = sim.particles
    if ps is not None and ps.n_real:
        n = ps.n_real
        speed = _paired_speed(ps, np.diff(ps.nbr_start[: n + 1]) > 0)
        out.append(_sph_limit(ps, ps.h[:n], ps.c[:n], speed))
        out += _damping_limits(sim, ps.h[:n], ps.c[:n])
    if "fem_cfl" in ctx.dt_limits:
        out += _far_field_limit(sim)
    return out


def check_fixed_step_now(sim, dt):
    """Raise RunUnstable when the fixed step dt exceeds a stable step of the current state."""
    limits = stable_steps_now(sim)
    if not limits:
        return
    limit, what = min(limits, key=lambda lw: lw[0])
    if dt > limit:
        ctx = sim.ctx
        raise RunUnstable(f"step {ctx.step + 1}, t = {ctx.time:.6g} s: run.time_step {dt:.4g} s "
                          f"is above the stable step {limit:.4g} s ({what}); the state before "
                          "this step is the last good one")


# ------------------------------------------------------------------ non-finite values
def check_far_field(ff, step, time):
    """Raise RunUnstable when the far field's energies are not finite, naming the first
    node (global id) of this rank with a non-finite displacement or velocity."""
    e = ff.energies
    values = {"kinetic": e.kinetic, "strain": e.strain, "absorbed": e.absorbed,
              "external work": e.external_work, "damped": e.damped}
    bad = {k: v for k, v in values.items() if not math.isfinite(v)}
    if not bad:
        return
    where = "no node of this rank holds it"
    for name, arr in (("u", ff.u.x.array), ("v", ff.v.x.array)):
        nd = ff.num_owned_nodes * ff.dim
        wrong = np.flatnonzero(~np.isfinite(arr[:nd]))
        if wrong.size:
            node = int(wrong[0]) // ff.dim
            where = f"node {int(ff.global_ids[node])} has non-finite {name} ({arr[wrong[0]]})"
            break
    terms = ", ".join(f"{k} {v}" for k, v in bad.items())
    raise RunUnstable(f"step {step}, t = {time:.6g} s: far-field energy not finite ({terms}); "
                      f"far-field {where}")


def check_row(row, step, time):
    """Raise RunUnstable naming the history columns of a row that are not finite numbers
    (the budget's max() would drop a NaN: Python's max(x, nan) is x)."""
    bad = [k for k, v in row.items()
           if isinstance(v, (float, int, np.floating, np.integer)) and not math.isfinite(v)]
    if bad:
        shown = ", ".join(f"{k} = {row[k]}" for k in bad[:6]) + (", ..." if len(bad) > 6 else "")
        raise RunUnstable(f"step {step}, t = {time:.6g} s: history values not finite: {shown}")


# ------------------------------------------------------------------ the energy guard
def _moving_mass_and_gravity(sim):
    """(M [kg], |g| [m/s^2]): the particles' and the pounder's mass, gravity."""
    g = float(np.linalg.norm(sim.ctx.gravity))
    mass = sim.total_mass
    from .impactor import PounderMotion
    motion = sim.plan.first(PounderMotion)
    if motion is not None:
        mass += motion.pounder.mass
    return mass, g


def energy_floor(sim):
    """The energy guard's least scale [J]: ENERGY_ROUND_OFF M |g| (the particles' box's
    largest side); 0 without particles or gravity."""
    if sim.particles is None:
        return 0.0
    mass, g = _moving_mass_and_gravity(sim)
    lo, hi = sim.domain
    return ENERGY_ROUND_OFF * mass * g * float(np.max(hi - lo))


def start_shift(sim):
    """The leap-frog's start shift under gravity, M g^2 dt0^2 / 8 [J] (dt0 the first step;
    0 before it, and without particles or gravity)."""
    if sim.particles is None:
        return 0.0
    mass, g = _moving_mass_and_gravity(sim)
    return mass * (g * (sim.dt0 or 0.0)) ** 2 / 8.0


def check_energy(row, budget, limit, floor=0.0, shift=0.0):
    """Raise RunUnstable when |energy_balance| exceeds limit x the energy scale, the
    budget's (diagnostics.Budget: the largest of |E(0)| and of the moving and stored
    energies so far, at least the preload strain energy) and at least `floor`, and
    START_SHIFT_SHARE x `shift` (the leap-frog's start shift); the message names step,
    time and every term."""
    scale = max(budget.energy_scale, floor)
    balance = row["energy_balance"]
    if scale <= 0.0 or abs(balance) <= max(limit * scale, START_SHIFT_SHARE * shift):
        return
    terms = ", ".join(f"{words} {row.get(key, 0.0):.4g}" for key, words in ENERGY_TERMS
                      if row.get(key, 0.0) != 0.0)
    raise RunUnstable(
        f"step {row['step']}, t = {row['time']:.6g} s: energy balance E - E0 - W = "
        f"{balance:.4g} J is {abs(balance) / scale:.3g} of the energy scale {scale:.4g} J, "
        f"above run.energy_limit = {limit:g} (E {row['total_energy']:.6g} J, E0 "
        f"{budget.e0:.6g} J; terms [J]: {terms})")


# ------------------------------------------------------------------ the pounder
class PounderWatch:
    """Every step: the pounder's state finite, no particle centre more than half a spacing
    inside it (CONTACT_DEPTH: the whole sphere of radius dx/2 that the penalty contact
    gives a particle is then inside; the contact has failed and the pounder passes through
    the soil), and its bottom above the free SPH soil's bottom (below it, it has passed
    through the near field: the soil under it is the band's, or none)."""

    #: spacings a particle centre may be inside the pounder (tests/stability/cases.py)
    CONTACT_DEPTH = 0.5

    def __init__(self, pounder, ps, spacing, coupled):
        self.pounder = pounder
        self.spacing = spacing
        self.grow = ("the near field (far_field.near_field_depth)" if coupled else
                     "the soil body ([[bodies]])")
        n = ps.n_real
        free = ps.free[:n]
        z = ps.x[:n, -1][free] if free.any() else ps.x[:n, -1]
        self.bottom = float(z.min()) - 0.5 * spacing   # the free soil's bottom face [m]

    def check(self, ctx):
        p = self.pounder
        state = {"z_bottom": p.z_bottom, "velocity": p.velocity, "force": p.force,
                 "contact_energy": p.contact_energy, "mass": p.mass}
        bad = [f"{k} = {v}" for k, v in state.items() if not math.isfinite(v)]
        where = f"step {ctx.step}, t = {ctx.time:.6g} s: "
        if bad:
            raise RunUnstable(where + "the pounder's state is not finite: " + ", ".join(bad))
        ps = ctx.particles
        depth = ps.extra.get("contact_depth")
        if depth is not None and p.max_depth > self.CONTACT_DEPTH * self.spacing:
            i = int(np.argmax(depth[: ps.n_real]))
            raise RunUnstable(
                where + f"particle {int(ps.pid[i])} is {depth[i]:.3g} m inside the pounder "
                f"(more than half a spacing, {0.5 * self.spacing:.3g} m: the contact has failed "
                f"and the pounder passes through the soil, at {abs(p.velocity):.4g} m/s); lower "
                "impactor.velocity or sph.spacing")
        if p.z_bottom < self.bottom:
            raise RunUnstable(
                where + f"the pounder's bottom is {p.ground - p.z_bottom:.4g} m below the ground, "
                f"below the free SPH soil (its bottom {p.ground - self.bottom:.4g} m down): the "
                f"pounder has passed through the free soil; deepen {self.grow} or lower "
                "impactor.velocity")
