"""SPH spread over MPI ranks (issue 14, sph/halo.py): the SPH-only scenes and the coupled
crater under `mpirun -n 2` and `mpirun --oversubscribe -n 3` equal the serial run.

Reference: the serial run of the same scene in this process. The distributed run evaluates
the same pairs, a pair across two ranks once on each for its own particle, and takes the
same steps (the CFL step's largest speed and the Verlet skin's decision are the ranks'
together); only the order of sums differs. So every history column agrees to 1e-9 of its
scale (energies: the largest |total energy| or kinetic energy; momentum and impulse: the
largest sum of m |v| the budget sees, M times the largest speed), the particle files hold
the same particles (same ids, same fields to 1e-9), and no particle is lost or duplicated
as particles cross ranks (SpreadOverRanks checks count, mass bits and ids at every
migration; here the files are checked too)."""
import csv
import json
import shutil
import subprocess
import sys

import meshio
import numpy as np
import pytest

from tests.conftest import ROOT

pytestmark = [pytest.mark.mpi,
              pytest.mark.skipif(shutil.which("mpirun") is None, reason="needs Open MPI's mpirun")]

#: scene, steps: each long enough for particles to cross ranks (counted below)
CASES = [("column_collapse", 1500), ("soil_column", 600), ("elastic_rings", 400),
         ("oscillating_plate", 800)]   # the kernel-corrected momentum: B in the halo


def run(scene, steps, outdir, env, ranks=1, sets=()):
    cmd = [sys.executable, "-m", "coupling", "run", f"scenes/{scene}.toml", "-o", str(outdir),
           "--max-steps", str(steps), "--quiet"]
    for s in sets:
        cmd += ["--set", s]
    if ranks > 1:
        cmd = ["mpirun", "--oversubscribe", "-n", str(ranks)] + cmd
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def history(path):
    rows = list(csv.DictReader(open(path)))
    return {k: np.array([float(row[k]) for row in rows]) for k in rows[0]}


def scales(h, mass, size, gravity):
    """Each column's scale (module docstring); a body at rest (the soil column) moves at
    round-off, so its scales are those of its weight: energy at least M |g| L, momentum
    M sqrt(|g| L), velocity sqrt(|g| L) and displacement L (L the particles' box)."""
    energy = max(np.abs(h["total_energy"]).max(), np.abs(h["kinetic_energy"]).max(),
                 np.abs(h["internal_energy"]).max(), np.abs(h["impactor_kinetic_energy"]).max(),
                 np.abs(h["fem_kinetic_energy"]).max(), mass * gravity * size)
    speed = max(np.sqrt(2.0 * h["kinetic_energy"].max() / mass), np.sqrt(gravity * size))
    out = {}
    for k, col in h.items():
        if k.startswith(("momentum", "impulse")):
            out[k] = max(mass * speed, np.abs(col).max())
        elif k.endswith("energy") or k in ("external_work", "energy_balance"):
            out[k] = energy
        elif "_v" in k:
            out[k] = max(speed, np.abs(col).max())
        elif "_u" in k:
            out[k] = max(size, np.abs(col).max())
        else:
            out[k] = max(np.abs(col).max(), 1e-300)
    return out


def scene_scales(scene, sets=()):
    """(total mass [kg], the particles' box's largest side [m], |g| [m/s^2])."""
    from coupling.build import build_simulation
    from coupling.scene import load_scene
    sim = build_simulation(load_scene(str(ROOT / f"scenes/{scene}.toml"), list(sets)))
    lo, hi = sim.domain
    return sim.total_mass, float(np.max(hi - lo)), float(np.linalg.norm(sim.ctx.gravity))


def last_particles(outdir):
    files = sorted((outdir / "particles").glob("particles_*.vtu"))
    return meshio.read(files[-1])


@pytest.mark.parametrize("scene,steps,ranks", [(s, n, 2) for s, n in CASES]
                         + [("column_collapse", 1500, 3), ("elastic_rings", 400, 3)])
def test_sph_scene_on_ranks_equals_serial(scene, steps, ranks, tmp_path, mpi_env):
    serial, spread = tmp_path / "serial", tmp_path / "spread"
    run(scene, steps, serial, mpi_env)
    run(scene, steps, spread, mpi_env, ranks)
    a, b = history(serial / "history.csv"), history(spread / "history.csv")
    assert a.keys() == b.keys() and a["time"].size == b["time"].size > 2
    assert np.array_equal(a["step"], b["step"])
    mass, size, gravity = scene_scales(scene)
    sc = scales(a, mass, size, gravity)
    worst = {k: float(np.abs(a[k] - b[k]).max() / sc[k]) for k in a}
    assert max(worst.values()) < 1e-9, sorted(worst.items(), key=lambda kv: -kv[1])[:4]
    summary = json.loads((spread / "summary.json").read_text())
    assert summary["ranks"] == ranks
    assert "SpreadOverRanks" in summary["stages"]
    assert summary["particles"] == json.loads((serial / "summary.json").read_text())["particles"]
    # the particle files: the same particles in the same order (by id), the same fields
    pa, pb = last_particles(serial), last_particles(spread)
    assert np.array_equal(pa.point_data["id"], pb.point_data["id"])
    assert np.array_equal(np.sort(pb.point_data["id"]), np.arange(summary["particles"]))
    size = np.ptp(pa.points, axis=0).max()
    assert np.abs(pa.points - pb.points).max() < 1e-9 * size
    # floors as the history's (scales): a speed sqrt(|g| L), a specific energy |g| L
    floor = {"velocity": np.sqrt(gravity * size), "internal_energy": gravity * size}
    for name in ("velocity", "density", "pressure", "internal_energy"):
        scale = max(np.abs(pa.point_data[name]).max(), floor.get(name, 0.0), 1e-300)
        assert np.abs(pa.point_data[name] - pb.point_data[name]).max() < 1e-9 * scale, name
    assert summary["distributed"]["owned"] and sum(summary["distributed"]["owned"]) == \
        summary["particles"]


#: the coupled crater at the MPI tests' resolution (tests/mpi/test_coupled_mpi.py)
CRATER = ["sph.spacing=250", "run.end_time=0.15"]


def test_coupled_crater_on_three_ranks_equals_serial(tmp_path, mpi_env):
    """dr_crater with its particles spread over 3 ranks (tests/mpi/test_coupled_mpi.py
    holds 2 ranks to the same): every history column to 1e-9 of its scale, the crater
    depth, the PPVs and the crater profile to 1e-9."""
    ranks = 3
    serial, spread = tmp_path / "serial", tmp_path / "spread"
    run("dr_crater", 100000, serial, mpi_env, sets=CRATER)
    run("dr_crater", 100000, spread, mpi_env, ranks, sets=CRATER)
    a, b = history(serial / "history.csv"), history(spread / "history.csv")
    assert a.keys() == b.keys() and a["time"].size == b["time"].size > 5
    sc = scales(a, *scene_scales("dr_crater", CRATER))
    worst = {k: float(np.abs(a[k] - b[k]).max() / sc[k]) for k in a}
    assert max(worst.values()) < 1e-9, sorted(worst.items(), key=lambda kv: -kv[1])[:4]
    sa = json.loads((serial / "summary.json").read_text())
    sb = json.loads((spread / "summary.json").read_text())
    assert sum(sb["distributed"]["owned"]) == sb["particles"] == sa["particles"]
    assert min(sb["distributed"]["owned"]) > 0.8 * sb["particles"] / ranks   # shared out
    dist = sb["distributed"]
    assert len(dist["boxes"]) == len(dist["peak_memory_mib"]) == ranks
    assert min(dist["peak_memory_mib"]) > 0 and sum(dist["band_owned"]) < sb["particles"]
    assert abs(sa["crater_depth"] - sb["crater_depth"]) <= 1e-9 * sa["crater_depth"]
    for name, ppv in sa["ppv"].items():
        assert abs(sb["ppv"][name] - ppv) <= 1e-9 * ppv, name
    assert (serial / "crater_profile.csv").read_text() == (spread / "crater_profile.csv").read_text()


def test_damped_crater_on_two_ranks_equals_serial(tmp_path, mpi_env):
    """dr_crater with Rayleigh material damping ([damping], 5% over 2-40 Hz) on both sides
    of the band, its particles spread over 2 ranks: every history column (the damped
    energy and the damping heat among them, each rank's summed) to 1e-9 of its scale, and
    the PPVs to 1e-9 (measured 7e-13). Reference: the serial run."""
    sets = CRATER + ["damping.ratio=0.05", "damping.frequencies=[2.0, 40.0]"]
    serial, spread = tmp_path / "serial", tmp_path / "spread"
    run("dr_crater", 100000, serial, mpi_env, sets=sets)
    run("dr_crater", 100000, spread, mpi_env, 2, sets=sets)
    a, b = history(serial / "history.csv"), history(spread / "history.csv")
    assert a.keys() == b.keys() and a["time"].size == b["time"].size > 5
    assert a["damped_energy"][-1] > 0 and a["damping_heat"][-1] > 0
    sc = scales(a, *scene_scales("dr_crater", sets))
    sc["damping_heat"] = sc["total_energy"]
    worst = {k: float(np.abs(a[k] - b[k]).max() / sc[k]) for k in a}
    assert max(worst.values()) < 1e-9, sorted(worst.items(), key=lambda kv: -kv[1])[:4]
    sa = json.loads((serial / "summary.json").read_text())
    sb = json.loads((spread / "summary.json").read_text())
    assert "SpreadOverRanks" in sb["stages"] and sum(sb["distributed"]["owned"]) == sa["particles"]
    for name, ppv in sa["ppv"].items():
        assert abs(sb["ppv"][name] - ppv) <= 1e-9 * ppv, name


def test_particles_cross_ranks_with_their_id_and_state(mpi_env):
    """In process under mpirun -n 2 (tests/mpi/distributed_probe.py): particles move
    between ranks during the column collapse, each keeps its id and its whole state (the
    gathered state equals the serial run's particle by particle, by id), none is lost or
    duplicated, and the ranks' pair counts stay within the rebalancing limit."""
    cmd = ["mpirun", "-n", "2", sys.executable, str(ROOT / "tests/mpi/distributed_probe.py")]
    r = subprocess.run(cmd, cwd=ROOT, env=mpi_env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert "probe ok" in r.stdout, r.stdout


def test_more_ranks_than_particles_is_refused_in_one_line(tmp_path, mpi_env):
    """A rank count the particles cannot carry: exit 2, one line from rank 0, nothing
    written (issue 14, bad input)."""
    out = tmp_path / "out"
    cmd = ["mpirun", "--oversubscribe", "-n", "3", sys.executable, "-m", "coupling", "run",
           "scenes/soil_column.toml", "-o", str(out), "--set", "sph.spacing=0.1",
           "--quiet"]
    r = subprocess.run(cmd, cwd=ROOT, env=mpi_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("crater:")]
    assert len(lines) == 1 and "ranks" in lines[0], r.stderr
    assert not out.exists()


def test_killed_spread_run_resumes_to_the_same_history(tmp_path, mpi_env):
    """Checkpoints hold on ranks (issue 14 asks it of issue 13's): each rank saves its own
    particles, boxes and halo lists; the column collapse killed with SIGKILL after a
    checkpoint and resumed under mpirun -n 2 gives the uninterrupted run's history to 1e-12
    of each column's scale (reference: that run; measured: bitwise)."""
    import os
    import signal
    import time
    args = ["scenes/column_collapse.toml", "--set", "run.end_time=0.1", "--set",
            "run.checkpoint_every=300", "--quiet"]

    def mpirun(extra):
        return ["mpirun", "-n", "2", sys.executable, "-m", "coupling", "run", *extra]

    full, killed = tmp_path / "full", tmp_path / "killed"
    r = subprocess.run(mpirun(args + ["-o", str(full)]), cwd=ROOT, env=mpi_env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    proc = subprocess.Popen(mpirun(args + ["-o", str(killed)]), cwd=ROOT, env=mpi_env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    marker = killed / "checkpoints" / "step_000000300.rank1.npz"
    t_end = time.monotonic() + 300
    while not marker.exists():
        assert proc.poll() is None, "the run ended before its first checkpoint"
        assert time.monotonic() < t_end, "no checkpoint in time"
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    r = subprocess.run(mpirun(["--resume", str(killed), "--quiet"]), cwd=ROOT, env=mpi_env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "resuming at step" in r.stderr
    a, b = history(full / "history.csv"), history(killed / "history.csv")
    assert a.keys() == b.keys() and a["time"].size == b["time"].size > 3
    for k in a:
        scale = max(np.abs(a[k]).max(), 1e-300)
        assert np.abs(a[k] - b[k]).max() <= 1e-12 * scale, k


def test_a_fixed_step_above_the_stable_one_is_refused_on_every_rank(tmp_path, mpi_env):
    """The stable step at the start is the ranks' together (guards.check_fixed_time_step):
    each rank alone sees only its own particles, and a refusal on one rank only would leave
    the others running. Exit 2, one line, within the timeout."""
    cmd = ["mpirun", "-n", "2", sys.executable, "-m", "coupling", "run",
           "scenes/column_collapse.toml", "-o", str(tmp_path / "out"), "--set",
           "run.time_step=0.01", "--quiet"]
    r = subprocess.run(cmd, cwd=ROOT, env=mpi_env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("crater:")]
    assert len(lines) == 1 and "run.time_step" in lines[0], r.stderr


def test_free_floating_half_sph_half_fe_body_keeps_its_momentum_on_two_ranks(mpi_env):
    """In process under mpirun -n 2 (tests/mpi/free_body_probe.py): the free-floating body
    of tests/coupled/test_free_body.py, its particles spread and its far field partitioned,
    set moving and spinning; reference: conservation of linear momentum, |P(t) - P(0)|
    within 1e-12 of |P(0)| over 2000 steps (measured 5e-13) while particles cross ranks."""
    cmd = ["mpirun", "-n", "2", sys.executable, str(ROOT / "tests/mpi/free_body_probe.py")]
    r = subprocess.run(cmd, cwd=ROOT, env=mpi_env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    assert "probe ok" in r.stdout, r.stdout


def test_a_rank_boundary_through_the_impact_zone_and_the_band_gives_the_serial_answer(
        tmp_path, mpi_env):
    """tests/mpi/crater_cut_probe.py, serially and under mpirun -n 2 with the boundary
    between the ranks' boxes held at x = 0.3 m, under the pounder (bottom radius 0.46 m),
    and the band's particles split between the ranks: the contact, the crater and the band
    exchange work across it. Reference: the serial run; every history column to 1e-9 of its
    scale (as above), the crater depth and the PPVs to 1e-9 (measured 7e-13)."""
    probe = str(ROOT / "tests/mpi/crater_cut_probe.py")
    serial, cut = tmp_path / "serial.json", tmp_path / "cut.json"
    for cmd, out in (([sys.executable, probe], serial),
                     (["mpirun", "-n", "2", sys.executable, probe], cut)):
        r = subprocess.run(cmd + [str(out)], cwd=ROOT, env=mpi_env, capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    a, b = json.loads(serial.read_text()), json.loads(cut.read_text())
    (under0, band0), (under1, band1) = b["under_pounder_and_band_per_rank"]
    assert min(under0, under1) > 0 and min(band0, band1) > 0   # the cut is where it says
    assert len(a["rows"]) == len(b["rows"]) > 5
    ha = {k: np.array([row[k] for row in a["rows"]]) for k in a["rows"][0]}
    hb = {k: np.array([row[k] for row in b["rows"]]) for k in a["rows"][0]}
    sc = scales(ha, *scene_scales("dr_crater", CRATER))
    worst = {k: float(np.abs(ha[k] - hb[k]).max() / sc[k]) for k in ha}
    assert max(worst.values()) < 1e-9, sorted(worst.items(), key=lambda kv: -kv[1])[:4]
    assert ha["crater_depth"][-1] > 0
    for name, ppv in a["ppv"].items():
        assert abs(b["ppv"][name] - ppv) <= 1e-9 * ppv, name
