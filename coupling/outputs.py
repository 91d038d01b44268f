"""What a run leaves in OUTDIR (DESIGN.md's contract).

history.csv (one row per output time), summary.json, plan.txt, scene.json (the resolved
scene, SI), particles/ (one VTU per output time and particles.pvd for ParaView) and PNG
plots of the energy budget.

What survives a stop: history.csv is appended row by row as the run goes (its header with
the first row, each row flushed), and summary.json is written at the start with status
"running" and rewritten at each output and at the end (a temporary file, then os.replace:
a reader never sees half a file). A run killed with SIGKILL leaves the rows up to the kill
and a summary "running"; one stopped by SIGTERM/SIGINT ends with status "interrupted"
(coupling/cli.py). Under MPI only rank 0 writes them.
"""
import csv
import json
import os
import time as wallclock
import xml.etree.ElementTree as ET

import numpy as np

from .distributed import distribution_summary, gathered_particles

HISTORY_COLUMNS = [
    "time", "step", "dt", "kinetic_energy", "internal_energy", "fem_kinetic_energy",
    "fem_strain_energy", "impactor_kinetic_energy", "potential_energy", "absorbed_energy",
    "damped_energy", "external_work", "total_energy", "energy_balance", "momentum_x", "momentum_y",
    "momentum_z", "impulse_x", "impulse_y", "impulse_z", "impactor_z", "impactor_vz", "crater_depth",
]


def von_mises(s):
    """Effective stress sqrt(3 J2) of deviators s (n, 3, 3) [Pa]."""
    return np.sqrt(1.5 * np.einsum("nab,nab->n", s, s))


class OutputWriter:
    """Writes OUTDIR. Under MPI every rank calls it (the far-field XDMF is collective);
    rank 0 writes the rest (the SPH state is the same on every rank)."""

    def __init__(self, outdir, sim, field_output=True, resume=None):
        """resume: what coupling.checkpoint.restore_simulation returned, to go on with
        the outputs of a run resumed from a checkpoint (OutputWriter._resume)."""
        self.outdir = outdir
        self.field_output = field_output
        self.root = sim.comm.rank == 0
        self.rows = []
        self.pvd = []
        self.xdmf = None
        self._history = None        # the open history.csv (rank 0, from the first row)
        self._history_writer = None
        self._t0 = wallclock.perf_counter() - (resume["wall_time_s"] if resume else 0.0)
        if resume is not None:
            self._resume(sim, resume)
            return
        if self.root:
            os.makedirs(outdir, exist_ok=True)
            if field_output and sim.particles is not None:
                os.makedirs(os.path.join(outdir, "particles"), exist_ok=True)
            with open(os.path.join(outdir, "plan.txt"), "w") as f:
                f.write("\n".join(sim.plan.describe()) + "\n")
            with open(os.path.join(outdir, "scene.json"), "w") as f:
                json.dump(sim.scene.to_dict(), f, indent=2, default=_plain)
            self._write_summary(self._progress_summary(sim))
        sim.comm.Barrier()
        if field_output and sim.far_field is not None:
            self.xdmf = sim.far_field.open_xdmf(os.path.join(outdir, "far_field.xdmf"))

    def _resume(self, sim, resume):
        """Go on with the outputs of a resumed run: history.csv written again with the
        checkpoint's rows (a row written after the checkpoint, before the kill, goes), the
        particle files and the far field's series cut back to the checkpoint's last
        output; then appended to as the run goes."""
        rows = resume["rows"]
        self.pvd = list(resume["pvd"])
        last_time = rows[-1]["time"] if rows else -1.0
        if self.root:
            for row in rows:
                self._append_row(row)
            self.rows = list(rows)
            keep = {f for _, f in self.pvd}
            folder = os.path.join(self.outdir, "particles")
            if os.path.isdir(folder):
                for name in os.listdir(folder):
                    if f"particles/{name}" not in keep:
                        os.remove(os.path.join(folder, name))
            if self.pvd:
                self._write_pvd()
        else:
            self.rows = list(rows)
        if self.field_output and sim.far_field is not None:
            path = os.path.join(self.outdir, "far_field.xdmf")
            why = None
            if self.root:
                try:
                    from fem.output import truncate_xdmf
                    truncate_xdmf(path, last_time)
                except (OSError, ValueError, KeyError) as err:
                    why = f"{type(err).__name__}: {err}"
            why = sim.comm.bcast(why, root=0) if sim.comm.size > 1 else why
            if why is not None:   # unreadable (killed while it was being written): anew
                import warnings
                warnings.warn(f"far_field.xdmf could not be continued ({why}); it starts "
                              "again at the resumed step")
            self.xdmf = sim.far_field.open_xdmf(path, append=why is None)
        if self.root:
            self._write_summary(self._progress_summary(sim))

    def write_output(self, sim, row):
        self._append_row(row)
        if self.field_output:
            if self.xdmf is not None:
                self.xdmf.write(row["time"])
            if sim.particles is not None:
                view = gathered_particles(sim)   # collective when the particles are spread
                if self.root:
                    self._write_particles(view, len(self.pvd), row["time"])
        if self.root:
            self._write_summary(self._progress_summary(sim))

    def write_row(self, row):
        """A history row without field output (the row at which a guard stopped the run:
        finite, but not a good state, coupling/loop.py)."""
        self._append_row(row)

    def _append_row(self, row):
        """Keep the row and append it to history.csv, flushed (rank 0). The columns are
        fixed by the first row: HISTORY_COLUMNS, then the rest of its keys (receivers,
        recorders) in their order."""
        self.rows.append(row)
        if not self.root:
            return
        if self._history is None:
            extra = [c for c in row if c not in HISTORY_COLUMNS]
            self._history = open(os.path.join(self.outdir, "history.csv"), "w", newline="")
            self._history_writer = csv.DictWriter(self._history, fieldnames=HISTORY_COLUMNS + extra,
                                                  extrasaction="ignore")
            self._history_writer.writeheader()
        self._history_writer.writerow({k: (f"{v:.12g}" if isinstance(v, float) else v)
                                       for k, v in row.items()})
        self._history.flush()

    def _close_history(self):
        """Close history.csv; a run stopped before its first row leaves the header alone."""
        if self._history is None and not self.rows:
            with open(os.path.join(self.outdir, "history.csv"), "w", newline="") as f:
                csv.writer(f).writerow(HISTORY_COLUMNS)
        if self._history is not None:
            self._history.close()
            self._history = None

    def _progress_summary(self, sim):
        """The summary while the run goes (status "running"): how far it has come."""
        ctx = sim.ctx
        return {
            "status": "running", "message": "",
            "steps": ctx.step, "final_time": ctx.time,
            "wall_time_s": wallclock.perf_counter() - self._t0,
            "particles": sim.particle_count,
            "fem_nodes": int(sim.far_field.num_global_nodes) if sim.far_field is not None else 0,
            "ranks": sim.comm.size, "stages": sim.plan.names(),
            "stage_seconds": sim.stage_seconds,
            "crater_depth": self.rows[-1]["crater_depth"] if self.rows else 0.0,
            "ppv": sim.ppv,
        }

    def _write_particles(self, ps, k, time):
        """particles/particles_K.vtu of ps (coupling.distributed.gathered_particles)."""
        import meshio
        n = ps.n_real
        pts = np.zeros((n, 3))
        pts[:, : ps.dim] = ps.x[:n]
        vel = np.zeros((n, 3))
        vel[:, : ps.dim] = ps.v[:n]
        disp = np.zeros((n, 3))
        disp[:, : ps.dim] = ps.x[:n] - ps.x0
        name = f"particles_{k:05d}.vtu"
        mesh = meshio.Mesh(pts, [("vertex", np.arange(n).reshape(-1, 1))], point_data={
            "velocity": vel, "displacement": disp, "density": ps.rho[:n].copy(),
            "pressure": ps.p[:n].copy(), "von_mises": von_mises(ps.s[:n]),
            "internal_energy": ps.e[:n].copy(), "material": ps.material[:n].astype(np.int32),
            "id": ps.pid[:n].astype(np.int64)})
        # binary, uncompressed: zlib took 0.16 s per file at 47k particles (7 s of a 3-minute
        # run) to save 10% of the size
        mesh.write(os.path.join(self.outdir, "particles", name), compression=None)
        self.pvd.append((time, f"particles/{name}"))
        self._write_pvd()

    def _write_pvd(self):
        """particles.pvd: the collection of the particle files written so far."""
        root = ET.Element("VTKFile", type="Collection", version="0.1")
        coll = ET.SubElement(root, "Collection")
        for t, f in self.pvd:
            ET.SubElement(coll, "DataSet", timestep=f"{t:.9g}", part="0", file=f)
        ET.ElementTree(root).write(os.path.join(self.outdir, "particles.pvd"))

    def finish(self, sim, wall_time, status="done", message="", extra=None):
        """history.csv, summary.json, crater_profile.csv and the plots. An unstable run
        (status "unstable") writes them all from what is good: the rows written so far
        (every one finite, coupling/guards.py), the crater profile of the last output whose
        surface was finite, and each plot it can draw; a plot it cannot is skipped, with
        the reason in summary.json's `skipped_outputs` (and on the console, cli.py). An
        interrupted run (status "interrupted", SIGTERM/SIGINT) is treated the same way.
        history.csv has been written row by row; here it is closed. extra: more keys of
        the summary (the signal of an interrupted run)."""
        unstable = status != "done"
        skipped = {}
        self.close_fields()
        section = far_field_section(sim, ids=True)   # collective
        view = gathered_particles(sim) if sim.particles is not None else None   # collective
        thrown = sim.thrown()   # collective
        spread = distribution_summary(sim)   # collective
        if sim.crater is not None:
            sim.crater.gather_surface(sim.comm)   # collective when spread
        if not self.root:
            return None
        self._close_history()
        rows = self.rows
        ctx = sim.ctx
        summary = {
            "status": status, "message": message,
            "steps": ctx.step, "final_time": ctx.time, "wall_time_s": wall_time,
            "particles": sim.particle_count,
            "fem_nodes": int(sim.far_field.num_global_nodes) if sim.far_field is not None else 0,
            "ranks": sim.comm.size, "stages": sim.plan.names(),
            "stage_seconds": sim.stage_seconds,
            "crater_depth": rows[-1]["crater_depth"] if rows else 0.0,
            "energy_error": sim.budget.energy_error,
            # the far field's rollers and dashpots take impulses that it does not book yet
            "momentum_error": sim.budget.momentum_error if sim.far_field is None else None,
            "particle_steps_per_second": (sim.particle_count * ctx.step / wall_time
                                          if wall_time > 0 else 0.0),
            "ppv": sim.ppv,
            "receiver_source": sim.receiver_source,
            "peak_memory_mib": peak_memory_mib(),   # rank 0's
        }
        summary["particles_outside"], summary["farthest_outside"] = thrown
        if spread is not None:
            summary["distributed"] = spread
        if sim.near_field is not None:
            summary["near_field_edge_share"] = sim.near_field.share
            summary["near_field_warning"] = sim.near_field.warning()
        if sim.crater is not None:
            summary["crater_profile_time"] = sim.crater.last_good_time
        summary.update(extra or {})
        summary["skipped_outputs"] = skipped
        self._write_summary(summary)

        def draw(name, fn, *args):
            """Write one output; in an unstable run a failure skips it, with the reason."""
            if not unstable:
                fn(*args)
                return
            try:
                fn(*args)
            except Exception as err:   # noqa: BLE001 - an unstable run keeps what it can
                skipped[name] = f"{type(err).__name__}: {err}"

        if rows:
            draw("energy.png", plot_energy, rows, os.path.join(self.outdir, "energy.png"))
        if sim.crater is not None:
            draw("crater_profile.csv", write_crater_profile, sim.crater,
                 os.path.join(self.outdir, "crater_profile.csv"))
            if rows:
                draw("pounder.png", plot_pounder, rows, os.path.join(self.outdir, "pounder.png"))
        if sim.particles is not None:
            why = _state_not_finite(sim, view, section)
            if why is None:
                draw("von_mises_section.png", plot_von_mises_section, sim,
                     os.path.join(self.outdir, "von_mises_section.png"), section, view)
            else:
                skipped["von_mises_section.png"] = (f"{why} at the stop (t = {ctx.time:.6g} s); "
                                                    "the last good fields are in the field output")
        if skipped:
            self._write_summary(summary)
        return summary

    def close_fields(self):
        """Close the far field's XDMF/HDF5 files (collective; again: nothing)."""
        if self.xdmf is not None:
            self.xdmf.close()
            self.xdmf = None

    def _write_summary(self, summary):
        """summary.json, atomically: a temporary file beside it, then os.replace."""
        path = os.path.join(self.outdir, "summary.json")
        tmp = path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(summary, f, indent=2, default=_plain)
            f.flush()
        os.replace(tmp, path)


def write_crater_profile(crater, path):
    """crater_profile.csv: r, z_surface, depth (CraterDiagnostics.profile)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["r", "z_surface", "depth"])
        for r, z, d in crater.profile():
            w.writerow([f"{r:.6g}", f"{z:.6g}", f"{d:.6g}"])


def _state_not_finite(sim, ps, section):
    """Why the section through the state cannot be drawn (particles' positions or stress
    (ps: gathered_particles), the far field's section, the pounder not finite), or None."""
    n = ps.n_real
    if not (np.isfinite(ps.x[:n]).all() and np.isfinite(ps.s[:n]).all()):
        return "the particles' positions or stresses are not finite"
    if section is not None and not (np.isfinite(section[0]).all() and np.isfinite(section[1]).all()):
        return "the far field's displacements or stresses are not finite"
    from .impactor import PounderMotion
    motion = sim.plan.first(PounderMotion)
    if motion is not None and not np.isfinite(motion.pounder.z_bottom):
        return "the pounder's position is not finite"
    return None


def peak_memory_mib():
    """This process's peak resident memory [MiB]: VmHWM of /proc/self/status, which exec
    resets (getrusage's ru_maxrss keeps the high-water mark of the process that spawned
    it, so a run started by a large parent would report the parent's); ru_maxrss where
    there is no /proc."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return str(v)


def plot_energy(rows, path):
    """The energy budget against time: each part, the total and the external work."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = np.array([r["time"] for r in rows])
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for key, label in [("kinetic_energy", "SPH kinetic"), ("internal_energy", "SPH internal"),
                       ("fem_kinetic_energy", "FE kinetic"), ("fem_strain_energy", "FE strain"),
                       ("impactor_kinetic_energy", "pounder kinetic"),
                       ("potential_energy", "potential"), ("absorbed_energy", "absorbed"),
                       ("damped_energy", "damped (Rayleigh)"),
                       ("damping_heat", "Rayleigh heat (in SPH internal)"),
                       ("external_work", "work of walls/supports"), ("total_energy", "total")]:
        y = np.array([r.get(key, 0.0) for r in rows])
        if np.any(y != 0):
            ax.plot(t, y, label=label, lw=2.2 if key == "total_energy" else 1.2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy [J]")
    ax.set_title("Energy budget")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_pounder(rows, path):
    """Pounder penetration and velocity against time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = np.array([r["time"] for r in rows])
    pen = np.array([r["impactor_penetration"] for r in rows])
    v = np.array([r["impactor_vz"] for r in rows])
    depth = np.array([r["crater_depth"] for r in rows])
    fig, ax = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    ax[0].plot(t, pen, label="pounder bottom below the ground")
    ax[0].plot(t, depth, "--", label="crater depth")
    ax[0].set_ylabel("depth [m]")
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    ax[1].plot(t, v)
    ax[1].set_ylabel("pounder velocity [m/s]")
    ax[1].set_xlabel("time [s]")
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def far_field_section(sim, ids=False):
    """(positions (k, 2), von Mises [Pa] (k,)) of the far-field nodes in the section y ~ 0
    (3-D; all in 2-D), gathered on rank 0 (None elsewhere, and without a far field); with
    ids, also their (k,) input node indices (rows of sim.far_field_mesh). Collective."""
    ff = sim.far_field
    if ff is None:
        return None
    nodes = np.arange(ff.num_owned_nodes)
    x = ff.positions(nodes)
    vm = von_mises_plane(ff.stresses(nodes))
    gid = np.asarray(ff.global_ids)
    if ff.dim == 3:
        sel = np.abs(x[:, 1]) < 1e-9 * max(float(np.ptp(x, axis=0).max()), 1.0)
        x, vm, gid = x[sel][:, [0, 2]], vm[sel], gid[sel]
    parts = ff.comm.gather((x, vm, gid), root=0)
    if ff.comm.rank != 0:
        return None
    out = tuple(np.concatenate([p[i] for p in parts]) for i in range(3))
    return out if ids else out[:2]


def von_mises_plane(sig):
    """sqrt(3/2 s:s) [Pa] of (k, d, d) stresses (d = 2: the in-plane part only)."""
    d = sig.shape[1]
    dev = sig - np.einsum("kii->k", sig)[:, None, None] / d * np.eye(d)
    return np.sqrt(1.5 * np.einsum("kij,kij->k", dev, dev))


def plot_von_mises_section(sim, path, far_field=None, particles=None):
    """The section through the axis, as the paper's Fig. 7 (coupling/section_plot.py: one
    contour of effective stress over the particles and the far field, the pounder, the
    crater): of the run's last field output when it wrote one (what `crater plot OUTDIR`
    draws; in a run stopped by a guard, its last good state), else of the state in memory
    (far_field: far_field_section(sim, ids=True); particles: gathered_particles(sim))."""
    from . import section_plot
    outdir = os.path.dirname(path) or "."
    if os.path.exists(os.path.join(outdir, "particles.pvd")):
        section = section_plot.read_section(outdir)
    else:
        section = section_plot.simulation_section(sim, far_field, particles)
    section_plot.draw_section(section, path)
