"""A coupled scene (SPH bodies with a far field) under `mpirun -n 2`: not distributed yet,
so it must stop before running with exit code 2 and one line saying so, writing nothing
(the contract for input the run cannot take)."""
import os
import shutil
import subprocess
import sys

import pytest

from tests.helpers import ROOT

ENV = {**os.environ, "PYTHONPATH": ROOT, "OMPI_ALLOW_RUN_AS_ROOT": "1",
       "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1", "NUMBA_NUM_THREADS": "1"}


@pytest.mark.mpi
@pytest.mark.skipif(shutil.which("mpirun") is None, reason="needs Open MPI's mpirun")
def test_coupled_scene_under_mpirun_says_it_runs_on_one_rank(tmp_path):
    r = subprocess.run(["mpirun", "-n", "2", sys.executable, "-m", "coupling", "run",
                        os.path.join(ROOT, "scenes", "dr_crater.toml"), "-o",
                        str(tmp_path / "out"), "--quiet"], env=ENV, capture_output=True,
                       text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 2, r.stderr + r.stdout
    lines = {line for line in r.stderr.strip().splitlines() if line.startswith("crater:")}
    assert len(lines) == 1 and "one rank" in lines.pop()
    assert not (tmp_path / "out").exists()
