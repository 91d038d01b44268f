"""Particles thrown far from the domain are carried, not a crash.

The neighbour search's cell grid used to span the bounding box of all the points, so a
particle thrown far off stretched it over the empty space between: its memory grew as the
distance to the power dim (a particle 1 km off the diagonal of a 3 m block at 0.2 m: a
MemoryError; this file's first test: killed for memory). It now spans the bulk of the
points and counts the far ones in its border cells, exactly (sph/neighbours.py;
tests/unit/sph/test_neighbours.py).

The scene: an elastic block at rest (a quarter model: symmetry planes x = 0, y = 0 and the
floor; free sides and top; no gravity, no initial stress) and one particle above it thrown
outwards along the diagonal, away from every plane, so that it crosses no wall.
References: with no force on it, the thrown particle flies at its velocity exactly (the
leap-frog of a free particle, to 1e-12 of its distance), and the block, at rest with no
load, does not move at all (displacement 0, every output). "Reported": its position is in
the particle outputs, summary.json counts it (`particles_outside`, `farthest_outside`) and
the console warns.
"""
import numpy as np

from tests.stability.cases import assert_done, assert_finite, beyond_walls, run_scene, write_scene

DX = 0.2
START = np.array([0.9, 0.9, 0.7])   # 0.8 m above the block: beyond a kernel support (0.48 m)


def _scene(speed, time_step=None, steps=60):
    run = {"end_time": 0.02, "output_every": 0.002}
    if time_step is not None:   # the step fixed: the particle goes speed * dt per step
        run = {"end_time": steps * time_step, "output_every": 10 * time_step,
               "time_step": time_step}
    lo, hi = START - 0.5 * DX, START + 0.5 * DX
    return {
        "dimension": 3, "run": run, "sph": {"spacing": DX},
        "materials": {"m": {"model": "elastic", "density": 2000.0, "youngs_modulus": 5.0e7,
                            "poisson_ratio": 0.3}},
        "bodies": [{"material": "m", "shape": "box", "min": [0.0, 0.0, -1.0],
                    "max": [1.0, 1.0, 0.0]},
                   {"material": "m", "shape": "box", "min": list(lo), "max": list(hi),
                    "velocity": [speed, speed, speed]}],
        "boundaries": [{"kind": "symmetry", "point": [0.0, 0.0, 0.0], "normal": n}
                       for n in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])]
        + [{"kind": "symmetry", "point": [0.0, 0.0, -1.0], "normal": [0.0, 0.0, 1.0]}],
    }


def _run(tmp_path, raw):
    return run_scene(write_scene(raw, tmp_path / "thrown.toml"), tmp_path / "run")


def _check_carried(run, speed):
    assert_done(run)
    assert_finite(run)
    assert beyond_walls(run) <= 0.0
    end = run.summary["final_time"]
    for points, fields in run.frames():
        thrown = np.linalg.norm(fields["velocity"], axis=1) > 0.5 * speed
        assert thrown.sum() == 1
        assert np.all(fields["displacement"][~thrown] == 0.0)
    expected = START + speed * end
    assert np.allclose(points[thrown][0], expected, rtol=1e-12, atol=0.0)
    return float(np.linalg.norm(points[thrown][0] - START))


def test_particle_thrown_kilometres_off_is_carried(tmp_path):
    """1e5 m/s along each axis on a fixed step of 3e-4 s (the block's own CFL step is
    3.9e-4 s): 30 m a step along each axis, 3.1 km off after 60 steps. With the grid over
    the bounding box (before) the run was killed for memory (SIGKILL, after 200 s, on a
    23 GB machine)."""
    run = _run(tmp_path, _scene(1.0e5, time_step=3.0e-4))
    assert _check_carried(run, 1.0e5) > 3000.0


def test_particle_thrown_at_ten_sound_speeds_slows_the_step_and_is_carried(tmp_path):
    """1e3 m/s along each axis, 9.5 times the block's P-wave speed (183 m/s): the CFL step
    (eq. 19, with the largest particle speed) shrinks to fit it, 3.8e-5 s, and the run
    carries it 35 m away in 0.02 s."""
    run = _run(tmp_path, _scene(1.0e3))
    assert _check_carried(run, 1.0e3) > 30.0


def test_thrown_particle_is_counted_in_the_summary(tmp_path):
    """Reported: summary.json counts the particles farther from the particles' initial
    bounding box than its largest side (1.8 m here), with the farthest distance, and the
    console warns; the block's own particles are not counted."""
    run = _run(tmp_path, _scene(1.0e5, time_step=3.0e-4, steps=10))
    assert run.summary["particles_outside"] == 1
    assert run.summary["farthest_outside"] > 100.0
    assert "1 particle(s) thrown farther from the domain" in run.stderr
    (tmp_path / "calm").mkdir()
    calm = _run(tmp_path / "calm", _scene(1.0))
    assert calm.summary["particles_outside"] == 0 and "thrown" not in calm.stderr
