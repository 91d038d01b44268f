"""The far field in a scene: the [far_field] section, its mesh, and its stages.

Stages (phases of sph/stages.py):
    timestep  FarFieldTimeStep   dt <= the mesh's critical step (fem/elastodynamics.py)
    to_fe     SurfaceLoad        a prescribed load on a mesh group (Lamb's problem)
    fe_step   FarFieldStep       one central-difference step with the forces added this step

The far field is partitioned by dolfinx over the MPI ranks; every rank runs the same loop.
"""
import math
from dataclasses import dataclass

import numpy as np

from sph.stages import Stage

from .scene import SceneError


def far_field_material(scene, materials):
    """The fem ElasticMaterial of [far_field].material, or SceneError."""
    from fem.errors import MaterialError
    from fem.material import ElasticMaterial
    ffs = scene.far_field
    if ffs.material not in materials:
        raise SceneError(f"far_field.material: unknown material '{ffs.material}'")
    mat = materials[ffs.material]
    if mat.__class__.__name__ != "Elastic":
        raise SceneError(f"far_field.material: '{ffs.material}' is {type(mat).__name__}; the far "
                         "field is linear elastic (model = \"elastic\")")
    try:
        return ElasticMaterial.from_shear_bulk(mat.density, mat.shear_modulus, mat.bulk_modulus)
    except MaterialError as err:
        raise SceneError(f"far_field.material: {err}") from None


def far_field_options(scene):
    from fem.elastodynamics import FarFieldOptions
    return FarFieldOptions(absorbing=None if scene.far_field.absorbing else ())


def build_far_field(scene, materials):
    """FarField of the scene (dolfinx imported only here), or SceneError."""
    from fem.elastodynamics import FarField
    from fem.errors import FarFieldError, MaterialError
    from meshes.errors import MeshError
    ffs = scene.far_field
    where = "far_field"
    material = far_field_material(scene, materials)
    try:
        record = far_field_mesh(scene)
        ff = FarField(record, material, far_field_options(scene))
        if scene.run.gravity is not None and ffs.gravity_preload:
            ff.apply_gravity_preload(gravity=-scene.run.gravity[-1])
    except (MeshError, FarFieldError, MaterialError) as err:
        raise SceneError(f"{where}: {err}") from None
    return ff, record


def far_field_mesh(scene):
    """The MeshRecord of [far_field] (generated in memory or read)."""
    import meshes
    from meshes.io import read_mesh
    ffs = scene.far_field
    size = ffs.element_size
    outer = ffs.outer_size if ffs.outer_size is not None else 4.0 * size
    if ffs.mesh == "file":
        if not ffs.mesh_file:
            raise SceneError("far_field.mesh_file: required with mesh = \"file\"")
        return read_mesh(ffs.mesh_file)
    if ffs.mesh == "lamb":
        if scene.dimension != 2:
            raise SceneError("far_field.mesh: lamb is a 2-D mesh")
        return meshes.build_lamb_mesh(half_width=ffs.half_width, depth=ffs.depth, size=size,
                                      outer_size=outer, size_growth=ffs.size_growth)
    return meshes.build_crater_mesh(dim=scene.dimension, radius=ffs.radius, height=ffs.height,
                                    near_field=ffs.near_field, near_field_radius=ffs.near_field_radius,
                                    near_field_depth=ffs.near_field_depth, interface_size=size,
                                    outer_size=outer, size_growth=ffs.size_growth)


def load_history(shape, amplitude, duration, t):
    """Amplitude [N] of the load at time t [s]: 'sin2' = A sin^2(pi t/T) for t < T, else 0;
    'step' = A for t >= 0."""
    if shape == "sin2":
        return amplitude * math.sin(math.pi * t / duration) ** 2 if t < duration else 0.0
    if shape == "step":
        return amplitude
    raise AssertionError(shape)


@dataclass
class FarFieldTimeStep(Stage):
    """The far field's explicit step limit (element CFL, fem.FarField.critical_time_step)."""
    far_field: object
    phase = "timestep"
    reads = ()
    writes = ("dt",)

    def __call__(self, ctx):
        ctx.dt_limits["fem_cfl"] = self.far_field.critical_time_step()


@dataclass
class SurfaceLoad(Stage):
    """A load F(t) (total over the group, along `direction`) on the nodes of a mesh group,
    shared equally between them [N; per metre of thickness in 2-D]."""
    far_field: object
    group: str
    direction: np.ndarray
    amplitude: float
    shape: str
    duration: float
    phase = "to_fe"
    reads = ()
    writes = ("fe_forces",)

    def describe(self):
        return (f"SurfaceLoad: {self.shape} {self.amplitude:g} N on '{self.group}' along "
                f"{list(self.direction)}, duration {self.duration:g} s")

    def __call__(self, ctx):
        ff = self.far_field
        nodes = ff.nodes(self.group)
        total = ff.comm.allreduce(nodes.local.size)
        if total == 0:
            return
        amp = load_history(self.shape, self.amplitude, self.duration, ctx.time)
        if nodes.local.size:
            ff.add_nodal_forces(nodes, np.tile(amp / total * self.direction, (nodes.local.size, 1)))


@dataclass
class FarFieldStep(Stage):
    """One central-difference step of the far field (fem/elastodynamics.py), or, subcycled,
    n equal substeps of at most its own stable step, the band's forces held on each.

    Subcycled, the far field's kicks cover the SPH kick's interval, [t^n - dt_prev / 2,
    t^n + dt / 2]: n substeps delta with (delta_prev + delta) / 2 + (n - 1) delta = dt_kick.
    Its impulse is then exactly the SPH side's, F dt_kick (momentum), centred on t^n where
    F was computed (no lag, so no energy gain), and a force balancing the far field's
    stays balanced on every substep. The far field's velocity ends at t^{n+1/2}, with the
    SPH velocities; its displacement (dt - delta) / 2 behind t^{n+1} (BandKinematics
    carries it there). One substep is the plain step (docs/coupling.md)."""
    far_field: object
    receivers: dict          # name -> index into the probe
    probe: object
    coupled: bool = False    # its external forces come from a transition band (internal)
    subcycle: bool = False   # substeps of the far field's own stable step
    phase = "fe_step"
    reads = ("dt",)
    writes = ("fe_state",)

    def describe(self):
        ff = self.far_field
        o = ff.options
        return (f"FarFieldStep: {ff.num_global_nodes} nodes, central differences"
                f"{', subcycled to its own stable step' if self.subcycle else ''}, rollers "
                f"{[g for g, _ in o.rollers]}, dashpots on {list(o.absorbing) or 'nothing'}")

    def __call__(self, ctx):
        ff = self.far_field
        if not self.subcycle:
            ff.step(ctx.dt)
            return
        # the kicks (delta_prev + delta) / 2 + (n - 1) delta cover dt_kick: from step sizes,
        # not from absolute times, whose rounding grows with t (momentum to round-off)
        cover = ctx.dt_kick - 0.5 * ff.last_time_step
        n = max(1, math.ceil(cover / ff.critical_time_step() + 0.5 - 1e-9))
        ff.advance(cover / (n - 0.5), n)

    def receiver_values(self):
        if self.probe is None:
            return None
        return self.far_field.evaluate(self.probe)

    def record(self, ctx, row):
        e = self.far_field.energies
        row["fem_kinetic_energy"] += e.kinetic
        row["fem_strain_energy"] += e.strain
        row["absorbed_energy"] += e.absorbed
        if not self.coupled:
            row["external_work"] += e.external_work
        mom = self.far_field.momentum()
        for a, axis in enumerate("xyz"[: mom.size]):
            row[f"momentum_{axis}"] += float(mom[a])
        vals = self.receiver_values()
        if vals is None:
            return
        dim = self.far_field.dim
        for name, k in self.receivers.items():
            for a, axis in enumerate("xyz"[:dim]):
                row[f"{name}_u{axis}"] = float(vals.displacement[k, a])
            for a, axis in enumerate("xyz"[:dim]):
                row[f"{name}_v{axis}"] = float(vals.velocity[k, a])


def build_far_field_stages(scene, materials, coupled=None):
    """(far field, stages, {receiver: probe index}, mesh quality) for the [far_field] section;
    coupled: (far field, mesh record, band stages) of a transition band already built."""
    if coupled is None:
        ff, record = build_far_field(scene, materials)
        band_stages = []
    else:
        ff, record, band_stages = coupled
    subcycle = coupled is not None and scene.far_field.subcycle
    stages = ([] if subcycle else [FarFieldTimeStep(ff)]) + band_stages
    load = scene.far_field.load
    if load is not None:
        if load.group not in record.group_names:
            raise SceneError(f"far_field.load.group: the mesh has no group '{load.group}' "
                             f"(it has {', '.join(record.group_names)})")
        direction = np.array(load.direction, dtype=float)
        if direction.size != scene.dimension or not np.linalg.norm(direction) > 0:
            raise SceneError(f"far_field.load.direction: needs {scene.dimension} components, not all zero")
        stages.append(SurfaceLoad(ff, load.group, direction / np.linalg.norm(direction),
                                  load.amplitude, load.shape, load.duration))
    names = [n for n, _ in scene.receivers.items()]
    probe, inside = None, {}
    if names:
        pts = np.array([scene.receivers.get(n) for n in names], dtype=float)
        probe = ff.create_probe(pts)
        inside = {n: k for k, n in enumerate(names) if probe.inside[k]}
    stages.append(FarFieldStep(ff, inside, probe, coupled=coupled is not None,
                               subcycle=subcycle))
    return ff, stages, inside, record.quality
