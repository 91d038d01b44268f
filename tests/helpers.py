"""Shared by the tests: build and run scenes given as dictionaries."""
import copy
import math
import os
import subprocess
import sys

import numpy as np

from coupling.build import build_simulation
from coupling.scene import validate_scene


ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def crater(*args, cwd):
    """Run `python -m coupling *args` (the `crater` command) in cwd; CompletedProcess."""
    return subprocess.run([sys.executable, "-m", "coupling", *args], cwd=cwd, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": ROOT}, timeout=600)


def crater_overrides(spacing=250.0):
    """`--set` values (key=value) for scenes/dr_crater.toml at a coarser spacing [mm]: the
    far field's elements the same size, the SPH cylinder a kernel support, the band and a
    kernel support (12 spacings) beyond the 1200 mm x 1500 mm near field, in whole spacings."""
    radius = spacing * math.ceil((1200 + 12 * spacing) / spacing)
    depth = spacing * math.ceil((1500 + 12 * spacing) / spacing)
    return [f"sph.spacing={spacing}", f"far_field.element_size={spacing}",
            f"bodies.0.radius={radius}", f"bodies.0.length={depth}",
            f"bodies.0.center=[0,0,{-depth}]", f"bodies.0.min=[0,0,{-depth}]"]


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


def run_until(sim, t_end, every=None, probe=None):
    """Step sim to t_end; call probe(sim) after each step; returns the list of probe values."""
    out = []
    while sim.ctx.time < t_end:
        sim.step()
        if probe is not None:
            out.append(probe(sim))
    return out
