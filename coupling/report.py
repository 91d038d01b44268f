"""What `crater check` prints about a built simulation, above its plan."""
import numpy as np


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
