"""Shared by the tests: build and run scenes given as dictionaries."""
import copy
import subprocess
import sys


from coupling.build import build_simulation
from coupling.scene import validate_scene


#: The paper's Table 1 soil (MAT_005) in SI, with the illustrative loading curve of
#: scenes/soil_column.toml
TABLE1_SOIL = {"model": "soil_and_foam", "density": 2350.0, "shear_modulus": 34.474e6,
               "unloading_bulk_modulus": 15.024e6, "a2": 0.602,
               "volumetric_strain": [0.0, 0.01, 0.02, 0.04, 0.06, 0.08, 0.10],
               "pressure": [0.0, 0.05e6, 0.12e6, 0.30e6, 0.52e6, 0.78e6, 1.08e6]}


def crater(*args, cwd):
    """Run `python -m coupling *args` (the `crater` command) in cwd; CompletedProcess
    (tests/conftest.py puts this checkout on the subprocess's path)."""
    return subprocess.run([sys.executable, "-m", "coupling", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


def set_args(overrides):
    """["--set", o1, "--set", o2, ...] for the command line."""
    return [a for o in overrides for a in ("--set", o)]


def simulation(raw):
    return build_simulation(validate_scene(copy.deepcopy(raw)))


def elastic_box(lo, hi, spacing, density=1000.0, youngs=1.0e7, poisson=0.25,
                boundaries=(), **sph):
    """A 2-D elastic box [lo, hi] of particles (material "m") with the given boundaries."""
    return {
        "dimension": 2,
        "run": {"end_time": 1.0, "cfl": 0.3},
        "sph": {"spacing": spacing, **sph},
        "materials": {"m": {"model": "elastic", "density": density,
                            "youngs_modulus": youngs, "poisson_ratio": poisson}},
        "bodies": [{"material": "m", "shape": "box", "min": list(lo), "max": list(hi)}],
        "boundaries": list(boundaries),
    }


def elastic_column(length, width, spacing, density=1000.0, youngs=1.0e7, poisson=0.25, **sph):
    """A 2-D column along y between rollers (slip mirror planes) at x = 0 and x = width."""
    return elastic_box([0.0, 0.0], [width, length], spacing, density, youngs, poisson,
                       [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [1.0, 0.0]},
                        {"kind": "symmetry", "point": [width, 0.0], "normal": [-1.0, 0.0]}],
                       **sph)


def band_column_scene(width, sph_start, sph_end, fe_length, rollers, subcycle=False,
                      fe_safety=0.5, boundaries=None, spacing=0.02, density=2000.0,
                      youngs=5.0e7, poisson=0.25):
    """A 2-D strip along x: an elastic SPH body over [sph_start, sph_end] x [0, width] on
    a bar far field [0, fe_length] x [0, width] of the same material, overlapping in a
    transition band; no gravity, no dissipation (artificial viscosity off), the neighbour
    list rebuilt every step. boundaries: the SPH side's (default: symmetry planes at
    y = 0 and y = width, as rollers on the far field's sides)."""
    if boundaries is None:
        boundaries = [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [0.0, 1.0]},
                      {"kind": "symmetry", "point": [0.0, width], "normal": [0.0, -1.0]}]
    raw = elastic_box([sph_start, 0.0], [sph_end, width], spacing, density, youngs, poisson,
                      list(boundaries), neighbour_skin=0.0,
                      artificial_viscosity={"alpha": 0.0, "beta": 0.0})
    raw["far_field"] = {"mesh": "bar", "length": fe_length, "width": width, "material": "m",
                        "element_size": spacing, "absorbing": False, "rollers": list(rollers),
                        "cfl_safety": fe_safety, "subcycle": subcycle}
    return raw


def run_until(sim, t_end, probe=None):
    """Step sim to t_end; call probe(sim) after each step; returns the list of probe values."""
    out = []
    while sim.ctx.time < t_end:
        sim.step()
        if probe is not None:
            out.append(probe(sim))
    return out
