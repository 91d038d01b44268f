"""The coupled crater scene (SPH near field, far field, transition band, pounder) serially and
under `mpirun -n 2`: the far field is partitioned by dolfinx, the particles are spread over
the ranks (docs/scaling.md), each band particle is interpolated by the rank owning its cell
and owned by the rank of its box. Reference: the
serial run; the same history (energies, momenta, pounder, crater, receivers) to 1e-9 of each
quantity's scale (energies: of the total energy), the same summary (issue: coupled run)."""
import csv
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import set_args

OVERRIDES = set_args(["sph.spacing=250"] + ["run.end_time=0.15"])


def history(path):
    rows = list(csv.DictReader(open(path)))
    cols = list(rows[0])
    return cols, np.array([[float(r[c]) for c in cols] for r in rows])


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="needs Open MPI's mpirun")
def test_coupled_crater_scene_mpi_equals_serial(tmp_path, scene_path, mpi_env):
    serial, parallel = tmp_path / "serial", tmp_path / "mpi"
    args = [scene_path("dr_crater"), "--quiet", *OVERRIDES]
    r = subprocess.run([sys.executable, "-m", "coupling", "run", *args, "-o", str(serial)],
                       env=mpi_env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run(["mpirun", "-n", "2", sys.executable, "-m", "coupling", "run", *args,
                        "-o", str(parallel)], env=mpi_env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:] + r.stdout[-2000:]
    cols, a = history(serial / "history.csv")
    _, b = history(parallel / "history.csv")
    assert a.shape == b.shape and a.shape[0] > 5
    energy = np.abs(a[:, cols.index("total_energy")]).max()
    scale = np.array([energy if c.endswith(("energy", "work", "balance"))
                      else max(np.abs(a[:, k]).max(), 1e-300) for k, c in enumerate(cols)])
    diff = np.abs(a - b).max(axis=0) / scale
    assert np.all(diff <= 1e-9), dict(zip(cols, diff))
    s1 = json.load(open(serial / "summary.json"))
    s2 = json.load(open(parallel / "summary.json"))
    assert s1["ranks"] == 1 and s2["ranks"] == 2
    assert "SpreadOverRanks" in s2["stages"] and sum(s2["distributed"]["owned"]) == s1["particles"]
    assert s1["crater_depth"] > 0.0
    assert s2["crater_depth"] == pytest.approx(s1["crater_depth"], rel=1e-9)
    for name, ppv in s1["ppv"].items():
        assert s2["ppv"][name] == pytest.approx(ppv, rel=1e-9), name
    assert (parallel / "far_field.xdmf").exists() and (parallel / "crater_profile.csv").exists()
