"""The effects a scene can call for, declared once, in the order their stages run.

Each effect says when a scene calls for it (`wanted(scene)`) and which stages it adds
(`stages(model)`, from the Model of coupling/build.py: the scene, its materials, the
particles, and, built on first use, the pounder, far field and transition band).
coupling/build.py walks EFFECTS in order; the plan
(coupling/plan.py) then sorts the stages by phase, keeping this order within a phase, so
the order here is the order of the terms within each phase (supports after every other
force, the pounder's motion after the particles' leap-frog, ...).

To add an effect: write its stage (sph/stages.py for a particle term, coupling/ for one
that ties parts together), add its scene keys to coupling/scene.py's SCHEMA and their
cross-key checks to coupling/validate.py, and add one Effect line here.
"""
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from core.damping import rayleigh_coefficients
from sph import kernels, material_damping, stages
from sph.boundaries import NO_SLIP, SLIP

from .materials import Elastic, SoilAndFoam, Tait
from .validate import DAMPED_MODELS


@dataclass(frozen=True)
class Effect:
    """A term of the model: when a scene calls for it and the stages that compute it."""
    name: str
    wanted: Callable      # scene -> bool
    stages: Callable      # Model -> list of stages


def _planes(scene, kinds):
    """(points (k, dim), unit normals (k, dim), kinds (k,)) of the boundaries of kinds."""
    dim = scene.dimension
    pts, nrm, knd = [], [], []
    for bd in scene.boundaries:
        if bd.kind in kinds:
            n = np.array(bd.normal)
            pts.append(bd.point)
            nrm.append(n / np.linalg.norm(n))
            knd.append(NO_SLIP if bd.kind == "no_slip" else SLIP)
    return (np.array(pts, dtype=float).reshape(-1, dim), np.array(nrm, dtype=float).reshape(-1, dim),
            np.array(knd, dtype=np.int64))


MIRRORS = ("symmetry", "no_slip")


def _kernel(scene):
    return kernels.KERNEL_IDS[scene.sph.kernel]


def _support_ratio(scene):
    return kernels.SUPPORT_RATIO[_kernel(scene)]


def _skin(scene):
    """The Verlet skin [m] (0: the list is rebuilt every step)."""
    sph = scene.sph
    return sph.neighbour_skin * sph.smoothing_ratio * sph.spacing


def _has(kinds):
    """wanted(scene): SPH bodies and a boundary of one of kinds."""
    return lambda scene: _sph(scene) and any(bd.kind in kinds for bd in scene.boundaries)


def _sph(scene):
    return bool(scene.bodies)


def _material_stage(mat, idx):
    if isinstance(mat, Elastic):
        return stages.ElasticStress(mat.name, idx, mat.density, mat.shear_modulus, mat.bulk_modulus)
    if isinstance(mat, SoilAndFoam):
        return stages.SoilAndFoamStress(mat, idx)
    if isinstance(mat, Tait):
        return stages.TaitPressure(mat.name, idx, mat.density, mat.sound_speed, mat.exponent)
    raise AssertionError(mat)


def _lennard_jones(model):
    scene = model.scene
    sph = scene.sph
    lj = sph.lennard_jones
    points, normals, _ = _planes(scene, ("lennard_jones",))
    strength = lj.strength if lj is not None else None
    if strength is None:   # Monaghan (1994): D of the order of the square of the largest speed
        strength = max(model.materials[name].p_wave_modulus / model.materials[name].density
                       for name in model.index)
    p1 = lj.p1 if lj is not None else 12.0
    p2 = lj.p2 if lj is not None else 4.0
    return [stages.LennardJonesWalls(points, normals, sph.spacing, strength, p1, p2)]


def _supports(model):
    out = []
    x = model.particles.x
    for sup in model.scene.supports:
        lo, hi = np.array(sup.min), np.array(sup.max)
        idx = np.flatnonzero(np.all((x >= lo) & (x <= hi), axis=1)).astype(np.int64)
        vel = np.zeros(model.scene.dimension) if sup.velocity is None else np.array(sup.velocity)
        out.append(stages.PrescribedVelocity(idx, vel))
    return out


def _artificial_stress(model):
    from sph.artificial_stress import ArtificialStress
    sph = model.scene.sph
    return [ArtificialStress(_kernel(model.scene), sph.artificial_stress.epsilon,
                             sph.artificial_stress.exponent, sph.spacing)]


def _momentum_correction(model):
    from sph.corrected_momentum import CorrectedMomentum
    return [CorrectedMomentum(_kernel(model.scene))]


def _pounder_contact(model):
    from .impactor import PounderContact
    pounder, stiffness = model.pounder
    return [PounderContact(pounder, pounder.contact_radius, stiffness)]


def _pounder_motion(model):
    from .impactor import PounderMotion
    return [PounderMotion(model.pounder[0], -model.scene.run.gravity[-1])]


def _band_forces(model):
    from .band import BandForcesToFarField
    return [BandForcesToFarField(model.band)]


def _band_kinematics(model):
    from .band import BandKinematics
    return [BandKinematics(model.band)]


def _far_field_time_step(model):
    from .far_field import FarFieldTimeStep
    return [FarFieldTimeStep(model.far_field)]


def _surface_load(model):
    from .far_field import SurfaceLoad
    load = model.scene.far_field.load
    far_field = model.far_field
    if load.group not in model.mesh.group_names:   # a mesh file: validation could not tell
        from core.errors import MeshError
        raise MeshError(f"load.group: the mesh file has no group '{load.group}' "
                        f"(it has {', '.join(model.mesh.group_names)})")
    direction = np.array(load.direction, dtype=float)
    return [SurfaceLoad(far_field, load.group, direction / np.linalg.norm(direction),
                        load.amplitude, load.shape, load.duration)]


def _far_field_step(model):
    from .far_field import FarFieldStep
    scene = model.scene
    names = list(scene.receivers)
    probe, inside = None, {}
    if names:
        points = np.array([scene.receivers[n] for n in names], dtype=float)
        probe = model.far_field.create_probe(points)
        inside = {n: k for k, n in enumerate(names) if probe.inside[k]}
        if model.band is not None:
            # where alpha = 0 the far field's cells carry none of the soil: their nodes that
            # no band particle lends its mass to are massless and held, so the mesh reads
            # zero there. The slaved particles carry that ground: the nearest one reads it.
            share = model.band.far_field_share(points)
            inside = {n: k for n, k in inside.items() if share[k] > 0.0}
        outside = [n for n in names if n not in inside]
        if outside and model.particles is None:   # else the nearest particle takes it
            from core.errors import FarFieldError
            raise FarFieldError(f"receivers.{outside[0]}: the point is outside the far-field "
                                "mesh (and the scene has no particles)")
    coupled = is_coupled(scene)
    return [FarFieldStep(model.far_field, inside, probe, coupled=coupled,
                         subcycle=coupled and scene.far_field.subcycle)]


def rayleigh_damping(scene):
    """(a0 [1/s], a1 [s]) of the scene's [damping] (core/damping.py); (0, 0) without it."""
    dmp = scene.damping
    return (0.0, 0.0) if dmp is None else rayleigh_coefficients(dmp.ratio, *dmp.frequencies)


def _damped(part):
    """wanted(scene): SPH bodies of a solid (DAMPED_MODELS) and a damping whose part
    (0: mass, 1: stiffness) is not zero."""
    return lambda s: (_sph(s) and rayleigh_damping(s)[part] > 0
                      and any(s.materials[b.material].model in DAMPED_MODELS for b in s.bodies))


def _damped_index(model):
    """The particles of the elastic and MAT_005 materials, sorted."""
    idx = [i for name, i in model.index.items() if isinstance(model.materials[name], (Elastic, SoilAndFoam))]
    return np.sort(np.concatenate(idx)).astype(np.int64)


def is_coupled(scene):
    """SPH bodies and a far field: a transition band ties them."""
    return bool(scene.bodies) and scene.far_field is not None


def _far_field_on_common_step(scene):
    """The far field limits the common step unless it is coupled and subcycled."""
    return scene.far_field is not None and not (is_coupled(scene) and scene.far_field.subcycle)


EFFECTS = (
    # neighbours
    Effect("verlet_skin", lambda s: _sph(s) and _skin(s) > 0,
           lambda m: [stages.VerletSkin(_skin(m.scene), _support_ratio(m.scene))]),
    Effect("mirror_ghosts", _has(MIRRORS),
           lambda m: [stages.MirrorGhosts(*_planes(m.scene, MIRRORS),
                                          support_ratio=_support_ratio(m.scene),
                                          skin=_skin(m.scene))]),
    Effect("neighbour_search", _sph,
           lambda m: [stages.NeighbourSearch(_support_ratio(m.scene), _skin(m.scene))]),
    # state: continuity (9), the stress of each material, ghosts refreshed
    Effect("velocity_gradient", _sph, lambda m: [stages.VelocityGradient(_kernel(m.scene))]),
    Effect("kernel_correction", lambda s: _sph(s) and s.sph.kernel_correction,
           lambda m: [stages.KernelGradientCorrection(_kernel(m.scene))]),
    Effect("density", _sph, lambda m: [stages.DensityUpdate()]),
    Effect("variable_smoothing_length", lambda s: _sph(s) and s.sph.smoothing_length == "variable",
           lambda m: [stages.VariableSmoothingLength(m.scene.sph.h_min, m.scene.sph.h_max)]),
    # Rayleigh damping (docs/damping.md): the material's stress back before it advances,
    # its viscous stress added after, so that ghosts and eq. (18), (11) see the total
    Effect("material_damping_restore", _damped(1),
           lambda m: [material_damping.RestoreMaterialStress(_damped_index(m))]),
    Effect("material_stress", _sph,
           lambda m: [_material_stage(m.materials[name], idx) for name, idx in m.index.items()]),
    Effect("material_damping_stiffness", _damped(1),
           lambda m: [material_damping.RayleighViscousStress(_damped_index(m),
                                                             rayleigh_damping(m.scene)[1])]),
    Effect("refresh_ghosts", _has(MIRRORS), lambda m: [stages.RefreshGhosts()]),
    # timestep
    Effect("cfl_time_step", _sph, lambda m: [stages.CflTimeStep(m.scene.run.cfl)]),
    Effect("material_damping_time_step", _damped(1),
           lambda m: [material_damping.RayleighTimeStep(_damped_index(m), *rayleigh_damping(m.scene),
                                                        m.scene.run.cfl)]),
    Effect("far_field_time_step", _far_field_on_common_step, _far_field_time_step),
    # rates: momentum (18) and energy (11), corrections, body and wall forces, supports last
    Effect("predict_velocity", _sph, lambda m: [stages.PredictVelocity()]),
    Effect("momentum_and_energy", _sph,
           lambda m: [stages.MomentumAndEnergy(_kernel(m.scene),
                                               m.scene.sph.artificial_viscosity.alpha,
                                               m.scene.sph.artificial_viscosity.beta,
                                               m.scene.sph.artificial_viscosity.eps0)]),
    Effect("momentum_correction", lambda s: _sph(s) and s.sph.momentum_correction,
           _momentum_correction),
    Effect("artificial_stress", lambda s: _sph(s) and s.sph.artificial_stress is not None,
           _artificial_stress),
    Effect("material_damping_mass", _damped(0),
           lambda m: [material_damping.RayleighMassDamping(_damped_index(m),
                                                           rayleigh_damping(m.scene)[0])]),
    Effect("gravity", lambda s: _sph(s) and s.run.gravity is not None,
           lambda m: [stages.Gravity(np.array(m.scene.run.gravity))]),
    Effect("lennard_jones_walls", _has(("lennard_jones",)), _lennard_jones),
    Effect("pounder_contact", lambda s: s.impactor is not None, _pounder_contact),
    Effect("supports", lambda s: _sph(s) and bool(s.supports), _supports),
    # to_fe and fe_step: the band's forces and loads onto the far field, its step
    Effect("band_forces", is_coupled, _band_forces),
    Effect("surface_load", lambda s: s.far_field is not None and s.far_field.load is not None,
           _surface_load),
    Effect("far_field_step", lambda s: s.far_field is not None, _far_field_step),
    # integrate
    Effect("leap_frog", _sph, lambda m: [stages.LeapFrog()]),
    Effect("material_damping_mass_work", _damped(0),   # the kick's work: after the leap-frog
           lambda m: [material_damping.RayleighMassWork(_damped_index(m),
                                                        rayleigh_damping(m.scene)[0])]),
    Effect("pounder_motion", lambda s: s.impactor is not None, _pounder_motion),
    Effect("band_kinematics", is_coupled, _band_kinematics),   # after the leap-frog it overrides
)

#: the SPH effects whose stages the band calibration runs (neighbours and eq. (18))
CALIBRATION_EFFECTS = ("verlet_skin", "mirror_ghosts", "neighbour_search", "momentum_and_energy")


def wanted_effects(scene, names=None):
    """The effects this scene calls for, in order (of those named, if names is given)."""
    return [e for e in EFFECTS if e.wanted(scene) and (names is None or e.name in names)]


def band_geometry(scene):
    """(zone, band) [m]: alpha, the far field's share, is 0 for a zone of a kernel support
    (rounded up to whole spacings, plus half a spacing) beyond the near field, then rises
    to 1 over band (far_field.band_width, default 6 spacings) (docs/coupling.md)."""
    sph, dx = scene.sph, scene.sph.spacing
    reach = _support_ratio(scene) * sph.smoothing_ratio * dx
    zone = math.ceil(reach / dx + 0.5) * dx
    band = scene.far_field.band_width if scene.far_field.band_width is not None else 6.0 * dx
    return zone, band


def band_margin(scene):
    """How far beyond the near field the SPH bodies must reach [m]: a zone of slaved
    particles at full weight, the band, and a zone completing the band's supports."""
    zone, band = band_geometry(scene)
    return 2.0 * zone + band
