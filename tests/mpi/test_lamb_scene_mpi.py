"""`crater run scenes/lamb.toml` serially and under `mpirun -n 2` (the far field partitioned
by dolfinx): the same history (receivers, energies) to 1e-10 relative, a plan without any
SPH stage, and the contract's outputs (issue: far field serial and MPI)."""
import csv
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

SHORT = ["--set", "run.end_time=0.03"]


def _history(path):
    rows = list(csv.DictReader(open(path)))
    cols = [c for c in rows[0] if c[:1] == "r" and c[1:2].isdigit()] + [
        "fem_kinetic_energy", "fem_strain_energy", "absorbed_energy", "external_work"]
    return cols, np.array([[float(r[c]) for c in cols] for r in rows])


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="needs Open MPI's mpirun")
def test_lamb_scene_mpi_equals_serial(tmp_path, scene_path, mpi_env):
    serial, parallel = tmp_path / "serial", tmp_path / "mpi"
    scene = scene_path("lamb")
    r = subprocess.run([sys.executable, "-m", "coupling", "run", scene, "-o", str(serial),
                        "--quiet", *SHORT], env=mpi_env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(["mpirun", "-n", "2", sys.executable, "-m", "coupling", "run", scene,
                        "-o", str(parallel), "--quiet", *SHORT], env=mpi_env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr + r.stdout
    cols, a = _history(serial / "history.csv")
    _, b = _history(parallel / "history.csv")
    assert a.shape == b.shape and a.shape[0] > 5
    scale = np.abs(a).max(axis=0)
    assert np.all(np.abs(a - b) <= 1e-10 * np.where(scale > 0, scale, 1.0))
    s1 = json.load(open(serial / "summary.json"))
    s2 = json.load(open(parallel / "summary.json"))
    assert s1["ranks"] == 1 and s2["ranks"] == 2
    assert s1["stages"] == ["FarFieldTimeStep", "SurfaceLoad", "FarFieldStep"]
    assert s1["particles"] == 0 and s1["fem_nodes"] > 1000
    assert s2["ppv"]["r2"] == pytest.approx(s1["ppv"]["r2"], rel=1e-10)
    assert (parallel / "far_field.xdmf").exists()
