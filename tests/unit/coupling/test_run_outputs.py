"""Outputs that survive (issue 13, part 3): history.csv appended row by row and summary.json
rewritten as the run goes, SIGTERM/SIGINT ending a run cleanly (exit 143/130, one line,
status "interrupted", the far field's XDMF/HDF5 closed), SIGKILL leaving the rows up to the
kill, and the output folder checked before the build (coupling/cli.py, coupling/outputs.py)."""
import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.conftest import ROOT, SCENES
from tests.helpers import crater

#: a pounder run of ~1000 steps at 200 mm with an output every ~4 steps: long enough to
#: be stopped half way
POUNDER = [str(SCENES / "pounder_sph.toml"), "--quiet", "--set", "sph.spacing=200",
           "--set", "run.output_every=0.002"]
#: the far-field-only Lamb scene with an output every ~7 steps (far_field.xdmf/.h5)
LAMB = [str(SCENES / "lamb.toml"), "--quiet", "--set", "run.output_every=0.0005"]


def _start(args, out):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-m", "coupling", "run", *args, "-o", str(out)],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait_rows(proc, out, rows=3, timeout=60.0):
    """Wait until history.csv has `rows` rows (and the header): the run is under way."""
    path = out / "history.csv"
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        assert proc.poll() is None, proc.communicate()
        if path.exists() and sum(1 for _ in open(path)) > rows:
            return
        time.sleep(0.1)
    proc.kill()
    pytest.fail("the run wrote no history rows in time")


def _history(out):
    with open(out / "history.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows
    for r in rows:   # every row whole
        assert None not in r and all(v != "" for v in r.values()), r
        float(r["time"]), int(r["step"]), float(r["energy_balance"])
    return rows


def _stop(args, out, sig):
    proc = _start(args, out)
    _wait_rows(proc, out)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    return proc.returncode, stdout, stderr


def test_sigkill_leaves_the_rows_up_to_the_kill_and_a_running_summary(tmp_path):
    out = tmp_path / "out"
    proc = _start(POUNDER, out)
    _wait_rows(proc, out)
    proc.kill()
    proc.wait(timeout=30)
    rows = _history(out)
    steps = [int(r["step"]) for r in rows]
    assert steps == sorted(steps) and len(steps) >= 3
    summary = json.load(open(out / "summary.json"))
    assert summary["status"] == "running"
    assert summary["steps"] in steps and summary["steps"] > 0


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)],
                         ids=["SIGTERM", "SIGINT"])
def test_a_signal_ends_the_run_cleanly_with_its_exit_code(tmp_path, sig, code):
    """Lamb (a far field): the XDMF/HDF5 are closed and readable, history.csv parses, the
    summary says "interrupted" and names the signal, stderr is one line."""
    out = tmp_path / "out"
    rc, _, stderr = _stop(LAMB, out, sig)
    assert rc == code, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert lines[0].startswith(f"crater: interrupted by {sig.name} at step ")
    rows = _history(out)
    summary = json.load(open(out / "summary.json"))
    assert summary["status"] == "interrupted" and summary["signal"] == sig.name
    assert summary["steps"] == int(rows[-1]["step"]) and summary["final_time"] < 0.075
    h5py = pytest.importorskip("h5py")
    with h5py.File(out / "far_field.h5", "r") as f:   # one field output per history row
        assert {k: len(f["Function"][k]) for k in f["Function"]} == {
            "displacement": len(rows), "velocity": len(rows), "von_mises": len(rows)}
    from meshio import xdmf
    with xdmf.TimeSeriesReader(str(out / "far_field.xdmf")) as r:
        r.read_points_cells()
        assert r.num_steps == len(rows)
        t, _, cell_data = r.read_data(r.num_steps - 1)
        assert t == pytest.approx(float(rows[-1]["time"]), rel=1e-9) and "von_mises" in cell_data


def test_sigterm_in_a_particle_run_keeps_its_field_output(tmp_path):
    out = tmp_path / "out"
    rc, _, stderr = _stop(POUNDER, out, signal.SIGTERM)
    assert rc == 143 and len(stderr.strip().splitlines()) == 1, stderr
    rows = _history(out)
    assert json.load(open(out / "summary.json"))["status"] == "interrupted"
    assert len(os.listdir(out / "particles")) == len(rows)
    assert (out / "energy.png").exists() and (out / "particles.pvd").exists()


def _listing(folder):
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_an_existing_output_folder_is_refused_unless_overwrite(tmp_path):
    out = tmp_path / "out"
    (out / "particles").mkdir(parents=True)
    for name in ("plan.txt", "history.csv", "far_field.xdmf", "particles/particles_00099.vtu"):
        (out / name).write_text("an earlier run\n")
    before = _listing(out)
    r = crater("run", *POUNDER, "-o", str(out), "--max-steps", "3", cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "not empty" in r.stderr and "--overwrite" in r.stderr
    assert _listing(out) == before
    r = crater("run", *POUNDER, "-o", str(out), "--max-steps", "3", "--overwrite", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert not (out / "far_field.xdmf").exists()
    assert not (out / "particles" / "particles_00099.vtu").exists()
    assert len(_history(out)) == len(os.listdir(out / "particles"))
    assert json.load(open(out / "summary.json"))["status"] == "done"


def test_overwrite_never_clears_a_folder_that_holds_no_run(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious\n")
    r = crater("run", *POUNDER, "-o", str(out), "--overwrite", cwd=tmp_path)
    assert r.returncode == 2 and "not cleared" in r.stderr, r.stderr
    assert (out / "thesis.tex").read_text() == "precious\n"


def _unwritable(tmp_path):
    if os.geteuid() == 0:   # root writes anywhere a permission bit forbids
        return "/proc/crater_never"
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    return str(locked / "out")


@pytest.mark.parametrize("where", ["file", "under_a_file", "unwritable"])
def test_an_output_place_that_cannot_take_the_run_is_refused_before_the_build(tmp_path, where):
    """Measured before: a traceback after the build. Now exit 2, one line, before the
    scene is even read: an invalid --set is not reported, nothing is written."""
    (tmp_path / "a_file").write_text("x\n")
    out = {"file": str(tmp_path / "a_file"), "under_a_file": str(tmp_path / "a_file" / "out"),
           "unwritable": _unwritable(tmp_path)}[where]
    r = crater("run", *POUNDER, "-o", out, "--set", "sph.spacing=-1", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("crater: output folder: "), r.stderr
    assert (tmp_path / "a_file").read_text() == "x\n"
    assert sorted(os.listdir(tmp_path)) in (["a_file"], ["a_file", "locked"])
