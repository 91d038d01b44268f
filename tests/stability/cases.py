"""What the stability tests share (issue 12, part 4): a scene run through the `crater` command
at a coarse spacing, its outputs read back (summary.json, history.csv, the particle VTUs,
scene.json), and the checks each hard case must pass:

- finite: every number of history.csv and summary.json and every particle field of every
  output is finite;
- budget: summary.json's energy_error, the largest |E(t) - E(0) - W_ext(t)| over the run's
  energy scale (coupling/diagnostics.py), below a bound each test states;
- density: rho / rho0 of every particle at every output within bounds each test states;
- contact: no particle centre ever deeper inside the pounder than half a spacing (history's
  impactor_max_penetration, the deepest over every step);
- walls: no particle centre beyond a boundary plane (mirror or wall) at any output;
- interface: no free particle (one that starts in the far field's near-field hole) more
  than half a spacing into the far field at any output;
- crater: the crater depth finite (and positive where the pounder hit).

Runs go to a folder of the test's tmp_path; the CLI's exit code and stderr are kept, so
that a case that must stop (exit 3) can assert its message.
"""
import csv
import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tests.helpers import crater, set_args

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"
#: The energy budget's bound: the pounder tests' (tests/coupled/test_pounder_sph.py, from
#: the issue); the sound runs here measure 1.3e-3 to 9.3e-3
BUDGET = 0.02
#: rho / rho0 bounds. Below: a particle that leaves all its neighbours loses, by eq. (9),
#: d ln rho = sum_j V_j dW_ij, the kernel sum it leaves, at most 1 - V_i W_ii (the Shepard
#: sum less its own term), so rho >= rho0 / e; lattice values at h = 1.2 dx: 0.61 from the
#: surface (rho0 exp(-0.61) = 0.54 rho0, what the ejecta of these runs keep: 0.52-0.57),
#: 0.82 from inside. Above: compaction to the grains at most doubles a soil's density if
#: its porosity is at most one half (rho_grains / rho0 = 1 / (1 - n)).
DENSITY_BOUNDS = (math.exp(-1.0), 2.0)
#: no particle centre deeper inside the pounder than this many spacings (the issue)
CONTACT_DEPTH = 0.5
#: nor a free particle this many spacings into the far field (its centre still inside its
#: own half-spacing cell at the interface)
INTERFACE_DEPTH = 0.5

#: the shipped soil's pressure curve [MPa] (scenes/pounder_sph.toml, scenes/dr_crater.toml)
SOIL_PRESSURE = (0.0, 0.05, 0.12, 0.30, 0.52, 0.78, 1.08)


def soil_scaled(factor, material="soil"):
    """--set overrides that make Table 1's soil `factor` times stiffer: shear modulus,
    unloading bulk modulus and loading curve scaled, density and yield surface kept (the
    scenes' units: MPa)."""
    curve = ", ".join(repr(p * factor) for p in SOIL_PRESSURE)
    return [f"materials.{material}.shear_modulus={34.474 * factor!r}",
            f"materials.{material}.unloading_bulk_modulus={15.024 * factor!r}",
            f"materials.{material}.pressure=[{curve}]"]


@dataclass
class Run:
    """A finished `crater run`: its exit code and stderr, and its output folder."""
    returncode: int
    stderr: str
    outdir: Path

    @property
    def summary(self):
        with open(self.outdir / "summary.json") as f:
            return json.load(f)

    @property
    def scene(self):
        """The resolved scene (SI), scene.json."""
        with open(self.outdir / "scene.json") as f:
            return json.load(f)

    @property
    def history(self):
        """history.csv as {column: float array}."""
        with open(self.outdir / "history.csv") as f:
            rows = list(csv.DictReader(f))
        return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}

    def frames(self):
        """The particle outputs in time order: (points (n, 3) [m], {field: array})."""
        import meshio
        folder = self.outdir / "particles"
        for name in sorted(os.listdir(folder)):
            mesh = meshio.read(folder / name)
            yield mesh.points, mesh.point_data


def run_scene(scene, outdir, overrides=(), timeout=900):
    """`crater run SCENE -o OUTDIR --set ...` from the checkout; scene: a shipped scene's
    name or a path. Returns the Run (whatever its exit code)."""
    path = str(SCENES / f"{scene}.toml") if not str(scene).endswith(".toml") else str(scene)
    r = crater("run", path, "-o", str(outdir), "--quiet", *set_args(overrides), cwd=ROOT)
    return Run(r.returncode, r.stderr, Path(outdir))


def write_scene(raw, path):
    """Write a scene dictionary as TOML (inline tables, so any nesting) and return path."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}"
        raise TypeError(v)
    Path(path).write_text("".join(f"{k} = {value(v)}\n" for k, v in raw.items()))
    return str(path)


# ------------------------------------------------------------------ checks
def assert_done(run):
    """Exit 0 and a summary that says so."""
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.summary["status"] == "done"


def assert_finite(run):
    """Every number the run wrote is finite: history.csv, summary.json (the numbers in it)
    and every particle field of every output."""
    for name, col in run.history.items():
        assert np.isfinite(col).all(), f"history.csv {name} not finite"
    summary = run.summary
    for key in ("final_time", "crater_depth", "energy_error"):
        assert math.isfinite(summary[key]), key
    for name, v in summary["ppv"].items():
        assert math.isfinite(v), f"ppv {name}"
    count = 0
    for points, fields in run.frames():
        assert np.isfinite(points).all()
        for name, a in fields.items():
            assert np.isfinite(a).all(), f"particle field {name} not finite"
        count += 1
    assert count > 1


def density_range(run):
    """(least, largest) rho / rho0 of any particle at any output (rho0 of its material)."""
    materials = list(run.scene["materials"].values())
    rho0 = np.array([m["density"] for m in materials])
    lo, hi = np.inf, -np.inf
    for _, fields in run.frames():
        ratio = fields["density"] / rho0[fields["material"].astype(int)]
        lo, hi = min(lo, float(ratio.min())), max(hi, float(ratio.max()))
    return lo, hi


def deepest_in_pounder(run):
    """The deepest any particle centre went inside the pounder over every step [m]."""
    return float(run.history["impactor_max_penetration"].max())


def spacing(run):
    return run.scene["sph"]["spacing"]


def beyond_walls(run):
    """The farthest any particle centre went beyond a boundary plane at an output [m]
    (<= 0: none crossed; the lattice starts half a spacing inside)."""
    planes = [(np.array(b["point"]), np.array(b["normal"]) / np.linalg.norm(b["normal"]))
              for b in run.scene.get("boundaries", [])]
    dim = run.scene["dimension"]
    worst = -np.inf
    for points, _ in run.frames():
        x = points[:, :dim]
        for p, n in planes:
            worst = max(worst, float(np.max(-(x - p) @ n)))
    return worst


def into_far_field(run):
    """The farthest a free particle (one that starts inside the far field's cylindrical
    near-field hole, about the vertical axis) went into the far field at an output [m]:
    max(r - R, -D - z) over them (<= 0: none left the hole)."""
    ff = run.scene["far_field"]
    radius, depth = ff["near_field_radius"], ff["near_field_depth"]

    def distance(x):
        return np.maximum(np.hypot(x[:, 0], x[:, 1]) - radius, -depth - x[:, 2])
    free, worst = None, -np.inf
    for points, fields in run.frames():
        order = np.argsort(fields["id"])
        x = points[order]
        if free is None:
            free = distance(x) < 0.0
        worst = max(worst, float(distance(x[free]).max()))
    return worst


def least_neighbour_distance(points):
    """The smallest distance between two particle centres [m] (clumping: pairs drawn
    together by tension)."""
    from scipy.spatial import cKDTree
    d, _ = cKDTree(points).query(points, k=2)
    return float(d[:, 1].min())


def assert_crater(run, least=0.0):
    """The crater depth finite at every output and at the end deeper than `least` [m]."""
    depth = run.history["crater_depth"]
    assert np.isfinite(depth).all()
    assert run.summary["crater_depth"] > least


#: what a run stopped for instability must say (DESIGN.md: step, time, where and what):
#: "crater: run unstable: step 12, t = 0.0104 s: particle 5 has non-finite v ...", or a
#: node, a receiver, the pounder, the energy balance or the fixed run.time_step
#: (coupling/guards.py)
UNSTABLE_MESSAGE = (r"run unstable: step \d+, t = \S+ s: .*((particle|node) \d+|receiver \S+|"
                    r"pounder|energy balance|run\.time_step).*")


def assert_stable_or_stopped(run, **checks):
    """A case that may truly not run stably: either it stops with exit 3 and a message
    naming step, time, particle (or node) and quantity, or it passes assert_stable(run,
    **checks). Returns None when stopped, else what assert_stable measured."""
    if run.returncode == 3:
        assert re.search(UNSTABLE_MESSAGE, run.stderr), run.stderr[-2000:]
        assert run.summary["status"] == "unstable"
        return None
    return assert_stable(run, **checks)


def assert_stable(run, budget=BUDGET, pounder=True, crater=0.0):
    """Every check of the module docstring; returns what was measured (for the test's
    message and the report): energy_error, density (least, largest rho/rho0), and in
    spacings the deepest particle in the pounder, the farthest beyond a wall and into the
    far field."""
    assert_done(run)
    assert_finite(run)
    dx = spacing(run)
    got = {"energy_error": run.summary["energy_error"], "density": density_range(run),
           "beyond_walls": beyond_walls(run) / dx}
    assert got["energy_error"] < budget, got
    lo, hi = got["density"]
    assert DENSITY_BOUNDS[0] < lo and hi < DENSITY_BOUNDS[1], got
    assert got["beyond_walls"] <= 0.0, got
    if pounder:
        got["in_pounder"] = deepest_in_pounder(run) / dx
        assert got["in_pounder"] < CONTACT_DEPTH, got
        assert_crater(run, crater)
    if run.scene.get("far_field"):
        got["into_far_field"] = into_far_field(run) / dx
        assert got["into_far_field"] < INTERFACE_DEPTH, got
    return got
