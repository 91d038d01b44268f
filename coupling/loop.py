"""The explicit loop: run the plan's stages step by step, record the budgets, write outputs.

One step: neighbours -> state -> timestep -> rates -> to_fe -> fe_step -> to_sph ->
integrate (core/stages.py). The step size is the smallest limit the timestep stages report.
The guards that stop a run whose answer would be wrong (RunUnstable, exit 3) are in
coupling/guards.py: each step the particles, the far field, the pounder, the receivers and
the watchers (`check(ctx)`), a fixed step against the stable one; each output row its
numbers and the energy balance against run.energy_limit.
"""
import math
import time as wallclock

import numpy as np

from core.errors import RunUnstable
from core.stages import OneRank, StepContext

from .diagnostics import Budget, check_finite, particles_outside, preload_strain_energy
from .far_field import FarFieldStep
from .guards import (check_energy, check_far_field, check_fixed_step_now, check_row, energy_floor,
                     start_shift)


class Simulation:
    """A built scene: particles, plan and (optionally) far field, ready to run."""

    #: not in a checkpoint's walk (coupling/checkpoint.py): the rows are saved as the
    #: history, the rest is configuration or belongs to this process
    checkpoint_skip = ("history", "interrupted", "scene", "comm", "ranks", "_receiver_slots")

    def __init__(self, scene, plan, particles, materials, index, far_field=None, effects=(),
                 comm=None):
        """plan: coupling.plan.Plan; particles: sph Particles or None; materials: {name:
        record}; index: {material name: particle indices}; far_field: fem FarField or None;
        effects: the names of the effects the plan comes from (coupling/effects.py); comm:
        the communicator of a run without a far field (None: MPI.COMM_WORLD)."""
        self.scene = scene
        self.effects = list(effects)
        self.plan = plan
        self.particles = particles
        self.materials = materials
        self.index = index
        self.far_field = far_field
        g = np.zeros(3)
        if scene.run.gravity is not None:
            g[: scene.dimension] = scene.run.gravity
        self.ctx = StepContext(particles=particles, gravity=g)
        self.pre = plan.before_step_size()
        self.post = plan.after_step_size()
        self.dt0 = None
        self.history = []
        from mpi4py import MPI
        self.comm = far_field.comm if far_field is not None else (comm or MPI.COMM_WORLD)
        # the ranks that share the particles (coupling/distributed.py): one unless spread
        self.ranks = OneRank()
        self.spread = None          # sph.halo.SpreadOverRanks of distributed particles
        self._receiver_slots = None  # (the ids array it was found in, {name: slot or -1})
        # receivers: the far field takes those inside its mesh, the nearest particle the rest
        self.fe_step = plan.first(FarFieldStep)
        fe_receivers = self.fe_step.receivers if self.fe_step is not None else {}
        self.receivers = {}
        if particles is not None:
            # the initial positions travel with the particles (Particles.state_of)
            particles.extra["initial_position"] = particles.x[: particles.n_real].copy()
            self.domain = (self.x0.min(axis=0), self.x0.max(axis=0))   # particles_outside
            self.total_mass = float(particles.m[: particles.n_real].sum())
            self.particle_count = particles.n_real
            # a particle receiver is the nearest particle, named by its id
            for name, pt in scene.receivers.items():
                if name not in fe_receivers:
                    nearest = int(np.argmin(np.linalg.norm(self.x0 - np.array(pt), axis=1)))
                    self.receivers[name] = int(particles.pid[nearest])
        else:
            self.total_mass = 0.0
            self.particle_count = 0
        # the budget's energy floor: the preload strain energy of the far field and of the
        # particles (coupling/diagnostics.py)
        self.budget = Budget((far_field.reference_strain_energy if far_field is not None else 0.0)
                             + preload_strain_energy(particles, materials, index))
        self.ppv = {name: 0.0 for name, _ in scene.receivers.items()}
        # what reads each receiver, for the summary
        self.receiver_source = {
            name: "far field" if name in fe_receivers else
            f"particle {self.receivers[name]} at ("
            + ", ".join(f"{c:.4g}" for c in self.x0[self.receiver_slots()[name]]) + ") m"
            for name in scene.receivers}
        self.crater = None          # CraterDiagnostics, with a pounder
        self.near_field = None      # NearFieldWatch, coupled with a plastic soil
        self.mesh_quality = None    # the far-field mesh's MeshQuality
        self.band_report = None     # the band calibration's CalibrationReport
        # stages and diagnostics that add to each history row (pounder, far field, crater)
        self.recorders = [st for st in plan.stages if hasattr(st, "record")]
        # wall time of each stage over the run [s], stages of one kind summed
        self.stage_seconds = {st.name: 0.0 for st in plan.stages}
        # what is checked after every step (check(ctx) raises RunUnstable): the pounder,
        # the near field (coupling/guards.py, coupling/near_field_watch.py)
        self.watchers = []
        # the signal that stopped the run (Simulation.run's stop), or None
        self.interrupted = None
        # the time of the next output row [s] (Simulation.run; a checkpoint keeps it)
        self.next_output = None

    @property
    def x0(self):
        """(n_real, dim) the initial positions of this rank's particles [m]."""
        ps = self.particles
        if ps is None:
            return np.zeros((0, self.scene.dimension))
        return ps.extra["initial_position"]

    def receiver_slots(self):
        """{name: the slot of its particle on this rank, or -1} of the particle receivers
        (found again after particles have moved between ranks)."""
        ps = self.particles
        if self._receiver_slots is None or self._receiver_slots[0] is not ps.pid:
            pids = ps.pid[: ps.n_real]
            slots = {}
            for name, pid in self.receivers.items():
                hit = np.flatnonzero(pids == pid)
                slots[name] = int(hit[0]) if hit.size else -1
            self._receiver_slots = (ps.pid, slots)
        return self._receiver_slots[1]

    def _run_stages(self, stages):
        ctx, seconds, clock = self.ctx, self.stage_seconds, wallclock.perf_counter
        for st in stages:
            t0 = clock()
            st(ctx)
            seconds[st.name] += clock() - t0

    # ------------------------------------------------------------------ one step
    def step(self, check_time_step=False):
        """One step. check_time_step: a fixed run.time_step is first compared with the
        stable step of the current state (guards.check_fixed_step_now; Simulation.run asks
        for it, a test probing the integrator past its limit does not)."""
        ctx = self.ctx
        self._run_stages(self.pre)
        dt = self.ranks.min(min(ctx.dt_limits.values()))
        if self.scene.run.time_step is not None:
            dt = self.scene.run.time_step
        if self.dt0 is None:
            self.dt0 = dt
        remaining = self.scene.run.end_time - ctx.time
        if dt > remaining:
            dt = max(remaining, 1e-12 * dt)
        if check_time_step and self.scene.run.time_step is not None:
            self._agree(check_fixed_step_now, self, dt)
        ctx.dt = dt
        ctx.dt_kick = 0.5 * (ctx.dt_prev + dt)
        self._run_stages(self.post)
        ctx.time += dt
        ctx.step += 1
        ctx.dt_prev = dt
        self._agree(self._checks)

    def _checks(self):
        ctx = self.ctx
        if self.particles is not None:
            check_finite(self.particles, ctx.step, ctx.time, ctx.dt, self.dt0)
        if self.far_field is not None:
            check_far_field(self.far_field, ctx.step, ctx.time)
        for watcher in self.watchers:
            watcher.check(ctx)

    def _agree(self, check, *args):
        """check(*args), which raises RunUnstable; with particles spread over ranks, a
        check that fails on one rank stops all of them with the lowest such rank's words."""
        if self.ranks.size == 1:
            check(*args)
            return
        message = None
        try:
            check(*args)
        except RunUnstable as err:
            message = str(err)
        message = self.ranks.first_message(message)
        if message:
            raise RunUnstable(message)

    # ------------------------------------------------------------------ records
    def record(self):
        ps, ctx, dim = self.particles, self.ctx, self.scene.dimension
        if ps is None:
            m, v, x, e = np.zeros(0), np.zeros((0, dim)), np.zeros((0, dim)), np.zeros(0)
        else:
            n = ps.n_real
            # particles slaved to the far field carry no inertia of their own (it is the FE's)
            m, v, x, e = ps.m[:n] * ps.free[:n], ps.v[:n], ps.x[:n], ps.e[:n]
        # Everything is taken at t - dt/2, where the leap-frog velocities are: the potential
        # of gravity (from the initial positions) at x - dt/2 v, its impulse M g (t - dt/2);
        # internal energy and external work are kick sums that end there too.
        x_half = x - 0.5 * ctx.dt_prev * v
        # a particle slaved to a far field carries the share of its weight that the far
        # field's own gravity does not (Particles.extra["gravity_share"])
        m_g = m if ps is None or "gravity_share" not in ps.extra else ps.m[:n] * ps.extra["gravity_share"]
        pe = -float(np.sum(m_g[:, None] * (x_half - self.x0) * ctx.gravity[:dim]))
        mom = np.zeros(3)
        mom[:dim] = (m[:, None] * v).sum(axis=0)
        impulse = ctx.impulse_external + self.total_mass * ctx.gravity * ctx.kick_time
        # this rank's sums, then the whole's (one reduction; none in a serial run)
        slots = self.receiver_slots() if self.receivers else {}
        local = [0.5 * float(np.sum(m * np.sum(v * v, axis=1))),
                 float(np.sum(ps.m[:n] * e)) if ps is not None else 0.0, pe, *mom,
                 float(np.sum(m * np.linalg.norm(v, axis=1)))]
        for name, i in slots.items():
            here = i >= 0
            local += list(x[i] - self.x0[i]) if here else [0.0] * dim
            local += list(v[i]) if here else [0.0] * dim
        sums = local if self.ranks.size == 1 else [float(a) for a in self.ranks.sum(np.array(local))]
        kinetic, internal, pe = sums[:3]
        mom = np.array(sums[3:6])
        moving_momentum = sums[6]
        row = {
            "time": ctx.time, "step": ctx.step, "dt": ctx.dt,
            "kinetic_energy": kinetic,
            "internal_energy": internal,
            "fem_kinetic_energy": 0.0, "fem_strain_energy": 0.0,
            "impactor_kinetic_energy": 0.0, "potential_energy": pe,
            "absorbed_energy": 0.0, "damped_energy": 0.0, "external_work": ctx.work_external,
            "momentum_x": mom[0], "momentum_y": mom[1], "momentum_z": mom[2],
            "impulse_x": impulse[0], "impulse_y": impulse[1], "impulse_z": impulse[2],
            "impactor_z": 0.0, "impactor_vz": 0.0, "crater_depth": 0.0,
        }
        at = 7
        for name in slots:
            for a, axis in enumerate("xyz"[:dim]):
                row[f"{name}_u{axis}"] = float(sums[at + a])
            for a, axis in enumerate("xyz"[:dim]):
                row[f"{name}_v{axis}"] = float(sums[at + dim + a])
            at += 2 * dim
        for rec in self.recorders:
            rec.record(ctx, row)
        # a NaN anywhere stops the run before the budget's max() can drop it
        check_row(row, ctx.step, ctx.time)
        # momentum's floor: gravity's impulse on the particles over one step
        gravity_step = self.total_mass * float(np.linalg.norm(ctx.gravity)) * (self.dt0 or 0.0)
        self.budget.record(row, max(moving_momentum, gravity_step))
        check_row({k: row[k] for k in ("total_energy", "energy_balance")}, ctx.step, ctx.time)
        self.history.append(row)
        return row

    def update_ppv(self):
        """Peak particle velocity at each receiver, every step (a non-finite velocity stops
        the run: max() would keep the old peak)."""
        speeds = {}
        if self.receivers:
            v = self.particles.v
            slots = self.receiver_slots()
            local = np.array([float(np.linalg.norm(v[i])) if i >= 0 else 0.0
                              for i in slots.values()])
            speeds.update(zip(slots, self.ranks.sum(local) if self.ranks.size > 1 else local))
        if self.fe_step is not None and self.fe_step.receivers:
            vel = self.fe_step.receiver_values().velocity
            for name, k in self.fe_step.receivers.items():
                speeds[name] = float(np.linalg.norm(vel[k]))
        for name, speed in speeds.items():
            if not np.isfinite(speed):
                ctx = self.ctx
                raise RunUnstable(f"step {ctx.step}, t = {ctx.time:.6g} s: receiver {name} "
                                  f"({self.receiver_source[name]}) has a non-finite velocity")
            self.ppv[name] = max(self.ppv[name], speed)

    def thrown(self):
        """(count, farthest distance [m]) of the particles thrown far from the domain
        (diagnostics.particles_outside); (0, 0.0) without particles."""
        if self.particles is None:
            return 0, 0.0
        count, farthest = particles_outside(self.particles.x[: self.particles.n_real], *self.domain)
        if self.ranks.size == 1:
            return count, farthest
        return int(self.ranks.sum(float(count))), self.ranks.max(farthest)

    # ------------------------------------------------------------------ run
    def run(self, writer=None, progress=None, max_steps=None, stop=None, checkpoints=None):
        """Run to end_time (or max_steps); writer gets each output; returns wall seconds.
        stop: a callable asked after each step, a true value (a signal number, cli.py)
        ending the run there, with an output of that step; it is kept in
        self.interrupted (under MPI the ranks agree on it, so that they stop together).
        checkpoints: a coupling.checkpoint.Checkpoints, asked after each step (and at a
        stop) whether to write one. A Simulation restored from a checkpoint (its
        next_output set) goes on from there without the first output."""
        run = self.scene.run
        self.interrupted = None
        every = run.output_every or run.end_time / 50.0
        max_steps = max_steps or run.max_steps
        t_wall = wallclock.perf_counter()
        if self.next_output is None:
            self._output(writer, force=True)
            self.next_output = every
        while self.ctx.time < run.end_time * (1 - 1e-12):
            if max_steps is not None and self.ctx.step >= max_steps:
                break
            self.step(check_time_step=True)   # raises RunUnstable: outputs so far are good
            self.update_ppv()
            if self.ctx.time >= self.next_output * (1 - 1e-9):
                self._output(writer)
                self.next_output = (math.floor(self.ctx.time / every + 1e-9) + 1) * every
            if progress is not None:
                progress(self.ctx)
            stopping = stop is not None and self._stop_requested(stop)
            if checkpoints is not None:
                checkpoints.after_step(self, writer, force=stopping)
            if stopping:
                break
        if not self.history or self.history[-1]["step"] != self.ctx.step:
            self._output(writer)
        return wallclock.perf_counter() - t_wall

    def _stop_requested(self, stop):
        """stop()'s answer, the largest over the ranks (one allreduce a step under MPI)."""
        asked = int(stop() or 0)
        if self.comm.size > 1:
            from mpi4py import MPI
            asked = self.comm.allreduce(asked, op=MPI.MAX)
        if asked:
            self.interrupted = asked
        return bool(asked)

    def _output(self, writer, force=False):
        row = self.record()
        try:
            check_energy(row, self.budget, self.scene.run.energy_limit, energy_floor(self),
                         start_shift(self))
        except RunUnstable:
            # the row is finite: history.csv shows the breach (no field output of it)
            if writer is not None and hasattr(writer, "write_row"):
                writer.write_row(row)
            raise
        if writer is not None:
            writer.write_output(self, row)
