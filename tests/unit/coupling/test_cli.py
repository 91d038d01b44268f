"""The CLI contract of DESIGN.md: exit codes, outputs, check prints the plan."""
import csv
import json
import os

import pytest

from tests.helpers import crater

SCENE = """
dimension = 2
[run]
end_time = 0.002
output_every = 0.0005
gravity = [0.0, -9.81]
[sph]
spacing = 0.02
[materials.soil]
model = "elastic"
density = 2000.0
youngs_modulus = 1.0e7
poisson_ratio = 0.3
[[bodies]]
material = "soil"
shape = "box"
min = [0.0, 0.0]
max = [0.2, 0.2]
[[boundaries]]
kind = "symmetry"
point = [0.0, 0.0]
normal = [0.0, 1.0]
[receivers]
top = [0.1, 0.19]
"""


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "box.toml"
    path.write_text(SCENE)
    return path


def test_run_writes_the_contract_outputs(scene_file, tmp_path):
    out = tmp_path / "out"
    r = crater("run", str(scene_file), "-o", str(out), "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(open(out / "history.csv")))
    for col in ["time", "step", "dt", "kinetic_energy", "internal_energy", "fem_kinetic_energy",
                "fem_strain_energy", "impactor_kinetic_energy", "potential_energy",
                "absorbed_energy", "total_energy", "momentum_x", "momentum_y", "momentum_z",
                "impactor_z", "impactor_vz", "crater_depth", "top_ux", "top_uy", "top_vx", "top_vy"]:
        assert col in rows[0], col
    assert float(rows[-1]["time"]) == pytest.approx(0.002)
    assert len(rows) >= 5
    summary = json.load(open(out / "summary.json"))
    for key in ["steps", "final_time", "wall_time_s", "particles", "fem_nodes", "ranks", "stages",
                "crater_depth", "energy_error", "momentum_error", "ppv", "peak_memory_mib",
                "particles_outside"]:
        assert key in summary, key
    assert "MomentumAndEnergy" in summary["stages"] and "Gravity" in summary["stages"]
    assert summary["energy_error"] < 1e-2 and summary["momentum_error"] < 1e-9
    # the wall time of each stage: every stage of the plan, together within the run's time
    seconds = summary["stage_seconds"]
    assert set(seconds) == set(summary["stages"]) and min(seconds.values()) > 0
    assert sum(seconds.values()) <= summary["wall_time_s"]
    shares = r.stdout.strip().splitlines()[-1]
    largest = max(seconds, key=seconds.get)
    assert shares.startswith("stages: ") and f"{largest} " in shares, (shares, seconds)
    assert os.path.exists(out / "particles.pvd") and os.path.exists(out / "energy.png")
    assert os.path.exists(out / "von_mises_section.png")
    assert len(os.listdir(out / "particles")) == len(rows)


def test_set_overrides_a_key_and_check_prints_the_plan(scene_file, tmp_path):
    r = crater("check", str(scene_file), "--set", "sph.spacing=0.01", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "particles: 400" in r.stdout
    assert "[rates]" in r.stdout and "Gravity" in r.stdout and "MirrorGhosts" in r.stdout
    # the cost from a few steps timed here: steps x time per step = the product printed
    # (time per step and product each to three digits, so to 1% of each other)
    last = r.stdout.strip().splitlines()[-1].split()
    assert last[:3] == ["estimated", "cost:", "about"] and last[5] == "x"
    steps, ms, total = int(last[3]), float(last[6]), float(last[9])
    assert steps > 0 and total == pytest.approx(steps * ms / 1e3, rel=1e-2)
    assert not os.path.exists(tmp_path / "runs")   # check writes nothing


@pytest.mark.parametrize("override, words", [
    ("materials.soil.density=-1", "materials.soil.density"),
    ("sph.spacng=0.1", "did you mean 'spacing'"),
    ("boundaries.0.point=[0.0, 0.05]", "overlaps"),
])
def test_invalid_scene_exits_2_with_one_line_and_writes_nothing(scene_file, tmp_path, override, words):
    out = tmp_path / "never"
    r = crater("run", str(scene_file), "-o", str(out), "--set", override, cwd=tmp_path)
    assert r.returncode == 2
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr
    assert not out.exists()


def _bytes_scene(tmp_path, data):
    path = tmp_path / "scene.toml"
    path.write_bytes(data)
    return str(path)


@pytest.mark.parametrize("make_scene, words", [
    (lambda tmp: _bytes_scene(tmp, b"\xff\xfe\x00 bad"), "not a UTF-8 text file"),
    (lambda tmp: _bytes_scene(tmp, "title = 'x'".encode("utf-16")), "not a UTF-8 text file"),
    (lambda tmp: str(tmp), "a folder, not a scene file"),
], ids=["binary", "utf-16", "folder"])
def test_unreadable_scene_files_exit_2_with_one_line(tmp_path, make_scene, words):
    """Issue 13, section 2: a binary or UTF-16 file, or a folder, as the scene was a
    traceback (exit 1); now exit 2, one line, nothing written."""
    out = tmp_path / "never"
    r = crater("run", make_scene(tmp_path), "-o", str(out), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_an_override_without_a_key_exits_2(scene_file, tmp_path):
    """Issue 13, section 2: `--set =5` was an IndexError traceback."""
    out = tmp_path / "never"
    r = crater("run", str(scene_file), "-o", str(out), "--set", "=5", cwd=tmp_path)
    assert r.returncode == 2 and "no key before '='" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()


@pytest.mark.parametrize("steps", ["0", "-1"])
def test_max_steps_below_one_is_refused(scene_file, tmp_path, steps):
    """Issue 13, section 2: --max-steps 0 ran the whole scene and -1 nothing, both exit 0."""
    out = tmp_path / "never"
    r = crater("run", str(scene_file), "-o", str(out), "--max-steps", steps, cwd=tmp_path)
    assert r.returncode == 2 and "must be at least 1" in r.stderr
    assert "Traceback" not in r.stderr and not out.exists()


def test_a_fixed_step_above_the_stable_step_is_refused(scene_file, tmp_path):
    """A fixed time step 7 times eq. (19)'s at C_CFL 0.7 (c = 82 m/s, h = 0.024 m: 2.05e-4
    s) blew the leap-frog up (exit 3 once it was NaN); it is refused before anything runs
    (exit 2, one line naming the key and the limit, nothing written; coupling/guards.py)."""
    out = tmp_path / "never"
    r = crater("run", str(scene_file), "-o", str(out), "--quiet", "--set", "run.time_step=1.5e-3",
               "--set", "run.end_time=0.5", cwd=tmp_path)
    assert r.returncode == 2, (r.returncode, r.stderr[-500:])
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert "run.time_step" in r.stderr and "stable step 0.0002048 s" in r.stderr, r.stderr
    assert not out.exists()


def test_unstable_run_exits_3_naming_step_and_keeps_last_good_state(scene_file, tmp_path):
    """A guard that stops the run (here the energy guard, run.energy_limit set below the
    leap-frog's own error of the box thrown onto its floor at 1 m/s) exits 3 naming the
    step, and writes the summary (status unstable, the message) and the history up to the
    stop."""
    out = tmp_path / "boom"
    r = crater("run", str(scene_file), "-o", str(out), "--quiet", "--set", "run.energy_limit=1e-9",
               "--set", "bodies.0.velocity=[0.0, -1.0]", cwd=tmp_path)
    assert r.returncode == 3, (r.returncode, r.stderr[-500:])
    assert "step" in r.stderr and "energy balance" in r.stderr
    summary = json.load(open(out / "summary.json"))
    assert summary["status"] == "unstable" and "run.energy_limit" in summary["message"]
    assert os.path.exists(out / "history.csv")


def test_curve_steeper_than_unloading_modulus_warns_clearly(tmp_path, scene_path):
    """A loading curve steeper than K_unload would create energy on unloading: one warning
    line on stderr naming the key and both slopes, and the check still succeeds."""
    scene = scene_path("soil_column")
    r = crater("check", scene, "--set",
               "materials.soil.pressure=[0.0, 0.05e6, 0.12e6, 0.30e6, 0.52e6, 0.78e6, 1.5e6]",
               cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "warning" in ln]
    assert len(lines) == 1
    assert "materials.soil.pressure" in lines[0] and "steeper than the unloading bulk modulus" in lines[0]


@pytest.fixture
def lamb(scene_path):
    return scene_path("lamb")


@pytest.mark.parametrize("override, words", [
    ("materials.ground.poisson_ratio=0.5", "materials.ground.poisson_ratio"),
    ("far_field.mesh=\"file\"", "far_field.mesh_file"),
    ("far_field.load.group=\"nowhere\"", "no group 'nowhere'"),
    ("far_field.material=\"rock\"", "unknown material 'rock'"),
])
def test_invalid_far_field_scene_exits_2(lamb, tmp_path, override, words):
    out = tmp_path / "never"
    r = crater("run", lamb, "-o", str(out), "--set", override, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_mesh_file_without_the_named_groups_exits_2(lamb, tmp_path):
    """A user's own gmsh mesh must carry the group names the solver looks up."""
    import meshes
    from meshes.io import write_mesh
    rec = meshes.build_bar_mesh(length=2.0, width=0.5, size=0.25)
    path = write_mesh(rec, tmp_path / "bar.msh")
    r = crater("check", lamb, "--set", "far_field.mesh=\"file\"", "--set",
               f"far_field.mesh_file=\"{path}\"", cwd=tmp_path)
    assert r.returncode == 2
    assert "far_field" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_check_prints_the_far_field_mesh_quality(lamb, tmp_path):
    r = crater("check", lamb, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "far-field 2-D mesh:" in r.stdout and "shape quality min/mean" in r.stdout
    assert "FarFieldStep" in r.stdout and "MomentumAndEnergy" not in r.stdout


def test_interface_size_far_from_the_spacing_exits_2(lamb, tmp_path):
    scene = tmp_path / "both.toml"
    scene.write_text(open(lamb).read() + """
[sph]
spacing = 0.2

[[bodies]]
material = "ground"
shape = "box"
min = [0.0, 0.0]
max = [0.4, 0.4]
""")
    r = crater("check", str(scene), cwd=tmp_path)
    assert r.returncode == 2
    assert "far_field.element_size" in r.stderr and "factor of two" in r.stderr
