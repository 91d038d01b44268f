"""Invalid input under `mpirun -n 2` (issue 13, section 2): every rank ends (no rank left
at a barrier: a timeout on each launch), exit 2, one line from rank 0 only, nothing
written.

Open MPI's mpirun adds its own banner ("Primary job terminated normally, but 1 process
returned a non-zero exit code ...") whenever a rank exits non-zero, which exit 2 must;
nothing inside the program avoids it (every rank exiting 2 after MPI_Finalize, as here,
still gets it). `mpirun --quiet` (or OMPI_MCA_orte_execute_quiet=1) leaves the one line
alone; measured with Open MPI 4.1.4.
"""
import shutil
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.mpi,
              pytest.mark.skipif(shutil.which("mpirun") is None, reason="needs Open MPI's mpirun")]


def mpirun(args, env, cwd, quiet=True):
    cmd = ["mpirun", *(["--quiet"] if quiet else []), "-n", "2", sys.executable, "-m",
           "coupling", *args]
    return subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=180)


def binary_scene(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_bytes(b"\xff\xfe\x00 bad")
    return str(path)


def existing_file(tmp_path):
    path = tmp_path / "a_file"
    path.write_text("x")
    return str(path)


@pytest.mark.parametrize("make_args, words", [
    # a traceback on every rank before
    (lambda tmp, sc: ["run", binary_scene(tmp), "-o", str(tmp / "out")],
     "crater: invalid scene: "),
    # rank 1 waited at a barrier forever before
    (lambda tmp, sc: ["run", sc("soil_column"), "-o", existing_file(tmp)],
     "crater: output folder: "),
    (lambda tmp, sc: ["run", sc("dr_crater"), "-o", str(tmp / "out"), "--set",
                      "materials.soil.density=2.35e-6"],
     "crater: invalid scene: materials.soil.density: "),
    (lambda tmp, sc: ["run", sc("soil_column"), "-o", str(tmp / "out"), "--bogus"],
     "crater: usage error: "),
], ids=["non-utf8", "outdir-is-a-file", "density-slip", "usage"])
def test_invalid_input_ends_every_rank_with_one_line(tmp_path, scene_path, mpi_env,
                                                     make_args, words):
    r = mpirun(make_args(tmp_path, scene_path), mpi_env, tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr[-3000:])
    assert len(lines) == 1 and lines[0].startswith(words), r.stderr[-3000:]
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert not (tmp_path / "out").exists()


def test_without_quiet_the_line_comes_first_and_mpirun_adds_its_banner(tmp_path, mpi_env):
    r = mpirun(["run", binary_scene(tmp_path), "-o", str(tmp_path / "out")], mpi_env, tmp_path,
               quiet=False)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and lines[0].startswith("crater: invalid scene: ")
    assert sum(ln.startswith("crater:") for ln in lines) == 1 and "Traceback" not in r.stderr


def test_the_particle_guard_counts_every_rank_on_the_machine(tmp_path, scene_path, mpi_env):
    """Every rank builds the whole model before it keeps its own particles: a crater scene
    whose particles fit this machine's memory on one rank but not on two (the first rank's
    bytes a particle and the other's, coupling/capacity.py) is refused under
    `mpirun -n 2`, naming the ranks, before it allocates anything."""
    from core.errors import SceneError
    from coupling.bodies import estimate_body_particles
    from coupling.scene import load_scene
    from coupling.capacity import (BYTES_PER_PARTICLE_OTHER_RANKS, available_memory,
                                   bytes_per_particle)
    have, n = available_memory(), 0
    other = BYTES_PER_PARTICLE_OTHER_RANKS["coupled"]
    for spacing in (150, 100, 75, 60, 48, 47, 46, 45, 44, 42, 36, 30, 26):
        try:   # serial: refused only beyond all of the memory
            scene = load_scene(scene_path("dr_crater"), [f"sph.spacing={spacing}"])
        except SceneError:
            break
        n = sum(estimate_body_particles(b, 3, scene.sph.spacing)[0] for b in scene.bodies)
        if n * (bytes_per_particle("coupled", n) + other) > have:
            break
    else:
        spacing = None
    if spacing is None or n * (bytes_per_particle("coupled", n) + other) <= have:
        pytest.skip("no spacing that fits one rank but not two")
    r = mpirun(["check", scene_path("dr_crater"), "--set", f"sph.spacing={spacing}"], mpi_env,
               tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr[-3000:]
    assert "on the other rank here" in lines[0], lines[0]
