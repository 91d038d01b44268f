"""What `crater check` prints about a built simulation: its parts above the plan, its cost
below."""
import math
import time

import numpy as np

from core.errors import RunUnstable


def check_lines(sim):
    """Lines: dimension and units, the effects, particles and the SPH step, the far field
    and its step, mesh quality and the band calibration."""
    scene = sim.scene
    lines = [f"dimension: {scene.dimension}-D, units in: {scene.units}",
             f"effects: {', '.join(sim.effects)}"]
    ps = sim.particles
    if ps is not None:
        mats = ", ".join(f"{k}: {v.size}" for k, v in sim.index.items())
        c = max(np.sqrt(sim.materials[k].p_wave_modulus / sim.materials[k].density) for k in sim.index)
        h = scene.sph.smoothing_ratio * scene.sph.spacing
        dt = scene.run.cfl * h / c
        lines += [f"particles: {ps.n_real} ({mats}), spacing {scene.sph.spacing:g} m, h {h:g} m",
                  f"SPH sound speed: {c:.4g} m/s; CFL time step about {dt:.3g} s; "
                  f"about {int(np.ceil(scene.run.end_time / dt))} steps to end_time {scene.run.end_time:g} s"]
    ff = sim.far_field
    if ff is not None:
        dt = ff.critical_time_step()
        lines.append(f"far field: {ff.num_global_nodes} nodes, critical time step {dt:.3g} s, "
                     f"about {int(np.ceil(scene.run.end_time / dt))} steps")
        if sim.mesh_quality is not None:
            lines += ["far-field " + line for line in sim.mesh_quality.lines()]
        if sim.band_report is not None:
            lines += sim.band_report.lines()
    return lines


def measure_step_cost(sim, warmup=1, timed=3):
    """(wall seconds per step, steps to end_time) of a built simulation on this machine:
    `timed` steps after `warmup` (numba's first call), the steps counted at the step size
    they took (fewer than the run takes where an impact densifies the soil and the step
    shrinks). The steps change the simulation: for estimates only. Raises RunUnstable."""
    for _ in range(warmup):
        sim.step()
    t0, step0, time0 = time.perf_counter(), sim.ctx.step, sim.ctx.time
    for _ in range(timed):
        sim.step()
    per_step = (time.perf_counter() - t0) / max(sim.ctx.step - step0, 1)
    dt = (sim.ctx.time - time0) / max(sim.ctx.step - step0, 1)
    return per_step, (math.ceil(sim.scene.run.end_time / dt) if dt > 0 else 0)


def estimated_cost(sim, warmup=1, timed=3):
    """One line: the run's cost, measured on this machine (measure_step_cost): a lower
    bound where the step shrinks as the run goes."""
    try:
        per_step, steps = measure_step_cost(sim, warmup, timed)
    except RunUnstable as err:
        return f"estimated cost: not measured, the first steps are unstable ({err})"
    return (f"estimated cost: about {steps} steps x {1e3 * per_step:.3g} ms = "
            f"{steps * per_step:.3g} s of stepping (measured over {timed} steps here)")
