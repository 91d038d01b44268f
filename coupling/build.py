"""From a validated Scene to a ready Simulation: the model's parts, the effects' stages, the
plan.

The data's way: scene (coupling/scene.py) -> validation (coupling/validate.py) -> Model
(the particles, then the pounder, far field and transition band, each built when an
effect first asks for it) -> the stages of the effects the scene calls for (coupling/effects.py, in
their declared order) -> the plan (coupling/plan.py) -> the loop (coupling/loop.py) ->
outputs (coupling/outputs.py). Building writes nothing (the far-field mesh is generated in
memory); given a `report` callable it says one line per stage of the build, with its wall
time and the process's peak memory so far (`build: particles 18,540, geostatic stress (0.1 s,
peak 0.21 GB)`, the far-field mesh, the band, the coupled geostatic start, the stages), which
the CLI prints on stderr.
"""
import time
from functools import cached_property

import numpy as np

from core.stages import StepContext

from .bodies import build_particles, ground_level
from .distributed import not_covered, spread_over_ranks
from .effects import CALIBRATION_EFFECTS, band_geometry, is_coupled, wanted_effects
from .geostatic import apply_geostatic_stress
from .materials import resolve_materials


class Model:
    """What the effects build their stages from: the scene, its materials, the particles,
    and, on first use, the pounder, the far field and the transition band."""

    def __init__(self, scene, materials, report=None):
        self.scene = scene
        self.materials = materials
        self.report = report
        self.reported = 0.0        # the seconds reported so far (done)
        self.particles, self.index = None, {}
        if scene.bodies:
            t0 = time.perf_counter()
            self.particles, self.index = build_particles(scene, materials)
            if scene.initial_stress is not None:
                apply_geostatic_stress(scene, self.particles, materials, self.index)
            self.done(f"particles {self.particles.n_real:,}"
                      + (", geostatic stress" if scene.initial_stress is not None else ""), t0)
        self.mesh = None           # the far field's MeshRecord, once built
        self.band_report = None    # the band calibration's CalibrationReport, once built

    def done(self, what, t0):
        """Report `build: WHAT (T s, peak M GB)`, T the wall time since t0 and M this
        process's peak resident memory so far (nothing without report)."""
        from .outputs import peak_memory_mib
        seconds = time.perf_counter() - t0
        self.reported += seconds
        if self.report is not None:
            self.report(f"build: {what} ({seconds:.1f} s, peak {peak_memory_mib() / 1024:.2f} GB)")

    @cached_property
    def pounder(self):
        """(Pounder, contact stiffness [N/m]) of [impactor] (coupling/impactor.py)."""
        from .impactor import build_pounder
        # the soil it strikes: materials with particles, not the far field's (a stiffer far
        # field would make the penalty spring too stiff for the step)
        modulus = max(self.materials[name].p_wave_modulus for name in self.index)
        return build_pounder(self.scene, ground_level(self.particles, self.scene.sph.spacing),
                             modulus)

    @cached_property
    def band(self):
        """The TransitionBand tying the particles to the far field, or None without both."""
        if not is_coupled(self.scene):
            return None
        from .band import near_field_distance
        from .calibration import couple_far_field
        from .far_field import (INTERFACE_GROUPS, far_field_material, far_field_mesh,
                                far_field_options)
        scene, ffs = self.scene, self.scene.far_field
        zone, width = band_geometry(scene)
        distance = near_field_distance(ffs, scene.dimension)

        def alpha(x):
            return np.clip((distance(x) - zone) / width, 0.0, 1.0)

        def inside(x):
            return distance(x) > 0.0

        gravity = np.zeros(scene.dimension) if scene.run.gravity is None else np.array(scene.run.gravity)
        material = far_field_material(scene, self.materials)
        t0 = time.perf_counter()
        self.mesh = far_field_mesh(scene)
        self.done(f"far-field mesh {len(self.mesh.points):,} nodes, {len(self.mesh.cells):,} "
                  "cells", t0)
        t0 = time.perf_counter()
        calibration_stages = [st for e in wanted_effects(scene, CALIBRATION_EFFECTS)
                              for st in e.stages(self)]
        ff, band, self.band_report = couple_far_field(
            StepContext(particles=self.particles), calibration_stages, self.mesh, material,
            far_field_options(scene), alpha, inside, gravity,
            interface_groups=INTERFACE_GROUPS[ffs.mesh], calibrate=ffs.calibrate_band)
        self.done("far field and transition band"
                  + (", calibrated" if ffs.calibrate_band else ""), t0)
        if scene.run.gravity is not None:
            # the far field's prestress, and the coupled model at rest made an equilibrium
            # of its discrete equations (coupling/coupled_geostatic.py)
            from .coupled_geostatic import start_coupled_geostatic
            t0 = time.perf_counter()
            start_coupled_geostatic(scene, self.particles, self.materials, self.index, band,
                                    self.mesh, material, gravity)
            self.done("coupled geostatic start", t0)
        return band

    @cached_property
    def far_field(self):
        """The fem FarField: the band's when coupled, else the far field alone."""
        if self.band is not None:
            return self.band.far_field
        from .far_field import build_far_field
        t0 = time.perf_counter()
        ff, self.mesh = build_far_field(self.scene, self.materials)
        self.done(f"far field {len(self.mesh.points):,} nodes, {len(self.mesh.cells):,} cells",
                  t0)
        return ff


def build_simulation(scene, report=None, comm=None):
    """Scene (validated) -> Simulation: the model, the stages of its effects, the plan.
    report: None, or a callable given one line per stage of the build (Model.done); comm:
    the ranks of a run without a far field (None: MPI.COMM_WORLD; COMM_SELF keeps all the
    particles in this process under mpirun)."""
    from .loop import Simulation
    from .plan import build_plan
    model = Model(scene, resolve_materials(scene), report)
    effects = wanted_effects(scene)
    t0, before = time.perf_counter(), model.reported
    stage_list = [st for effect in effects for st in effect.stages(model)]
    far_field = model.far_field if scene.far_field is not None else None
    sim = Simulation(scene, build_plan(stage_list), model.particles, model.materials,
                     model.index, far_field=far_field, effects=[e.name for e in effects],
                     comm=comm)
    sim.mesh_quality = model.mesh.quality if model.mesh is not None else None
    sim.far_field_mesh = model.mesh   # its MeshRecord (the section plot's triangles)
    sim.band_report = model.band_report
    if scene.impactor is not None:
        from .crater import CraterDiagnostics
        from .guards import PounderWatch
        pounder = model.pounder[0]
        sim.crater = CraterDiagnostics(model.particles, scene.sph.spacing,
                                       ground_level(model.particles, scene.sph.spacing), pounder)
        sim.recorders.append(sim.crater)
        sim.watchers.append(PounderWatch(pounder, model.particles, scene.sph.spacing,
                                         is_coupled(scene)))
    sim.near_field = _near_field_watch(model)
    if sim.near_field is not None:
        sim.recorders.append(sim.near_field)
        sim.watchers.append(sim.near_field)
    if sim.comm.size > 1 and not not_covered(sim):
        spread_over_ranks(sim, sim.comm, report)
    elif sim.comm.size > 1 and sim.particles is not None and report is not None \
            and sim.comm.rank == 0:
        report(f"build: every rank holds all {sim.particle_count:,} particles: distributed "
               f"SPH does not cover {not_covered(sim)}")
    # the stages' own time: less the parts they built on first use (band, far field)
    model.done(f"stages {len(stage_list)}, plan built", t0 + model.reported - before)
    return sim


def _near_field_watch(model):
    """The NearFieldWatch of a coupled scene whose bodies include a plastic soil (MAT_005),
    else None: an elastic body's energy gain is its stored strain energy, no yield."""
    from .materials import SoilAndFoam
    scene = model.scene
    if model.band is None or not any(isinstance(model.materials[b.material], SoilAndFoam)
                                     for b in scene.bodies):
        return None
    from .band import near_field_distance
    from .near_field_watch import NearFieldWatch
    zone, _ = band_geometry(scene)
    return NearFieldWatch(model.particles, near_field_distance(scene.far_field, scene.dimension),
                          zone, scene.sph.spacing)
