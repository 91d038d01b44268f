"""The far field in a scene: the [far_field] section's mesh, material and options, and its
stages.

Stages (phases of core/stages.py):
    timestep  FarFieldTimeStep   dt <= the mesh's critical step (fem.FarField)
    to_fe     SurfaceLoad        a prescribed load on a mesh group (Lamb's problem)
    fe_step   FarFieldStep       one central-difference step with the forces added this step

The far field is partitioned by dolfinx over the MPI ranks; every rank runs the same loop.
The scene has been validated (coupling/validate.py); what only the built mesh or solver
can tell they raise as their own InputError (core/errors.py).
"""
import math
from dataclasses import dataclass

import numpy as np

from core.stages import Stage
from meshes.record import ROLLER_AXIS, Group
#: the mesh's boundary inside the SPH region, where the transition band starts
INTERFACE_GROUPS = {"crater": (Group.INTERFACE,), "bar": (Group.RIGHT_END,)}


def far_field_material(scene, materials):
    """The fem ElasticMaterial of [far_field].material (an elastic material)."""
    from fem import ElasticMaterial
    mat = materials[scene.far_field.material]
    return ElasticMaterial.from_shear_bulk(mat.density, mat.shear_modulus, mat.bulk_modulus)


def far_field_options(scene):
    """fem.FarFieldOptions of [far_field]: dashpots on the outer boundary unless
    absorbing = false, rollers on the groups named (default: the mesh's symmetry planes),
    the safety factor on the critical step, the Rayleigh damping of [damping]."""
    from fem import FarFieldOptions

    from .effects import rayleigh_damping
    ffs = scene.far_field
    a0, a1 = rayleigh_damping(scene)
    options = {"absorbing": None if ffs.absorbing else (), "rayleigh_mass": a0,
               "rayleigh_stiffness": a1}
    if ffs.rollers is not None:
        options["rollers"] = tuple((g, ROLLER_AXIS[g]) for g in ffs.rollers)
    if ffs.cfl_safety is not None:
        options["cfl_safety"] = ffs.cfl_safety
    return FarFieldOptions(**options)


def build_far_field(scene, materials):
    """(FarField, MeshRecord) of a far field alone (dolfinx imported only here)."""
    from fem import FarField
    record = far_field_mesh(scene)
    ff = FarField(record, far_field_material(scene, materials), far_field_options(scene))
    if scene.run.gravity is not None and scene.far_field.gravity_preload:
        ff.apply_gravity_preload(gravity=-scene.run.gravity[-1])
    return ff, record


def far_field_mesh(scene):
    """The MeshRecord of [far_field] (generated in memory or read)."""
    import meshes
    ffs = scene.far_field
    size = ffs.element_size
    outer = ffs.outer_size if ffs.outer_size is not None else 4.0 * size
    if ffs.mesh == "file":
        return meshes.read_mesh(ffs.mesh_file)
    if ffs.mesh == "lamb":
        return meshes.build_lamb_mesh(half_width=ffs.half_width, depth=ffs.depth, size=size,
                                      outer_size=outer, size_growth=ffs.size_growth)
    if ffs.mesh == "bar":
        return meshes.build_bar_mesh(length=ffs.length, width=ffs.width, size=size,
                                     structured=False)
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
    """One central-difference step of the far field (fem.FarField.step), or, subcycled,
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
        row["damped_energy"] += e.damped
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
