"""Every check of a scene that no single key can make, before anything is built.

scene.py checks each key against SCHEMA (type, unit, range, choices); this module checks
what keys say together: materials complete for their model, bodies complete for their
shape and inside their walls, vectors of the scene's dimension, gravity where an effect
needs it, a far field that fits the SPH bodies. Each failure is a SceneError whose one
line names the key. The builder (coupling/build.py) then only builds: what only a built
mesh or solver can tell (a gmsh failure, a load group a mesh file lacks, a receiver
outside the mesh in a scene without particles, a band the mesh does not cover) is raised
where that part is built, as its layer's InputError (core/errors.py).
"""
import dataclasses
import math
import re
import warnings

import numpy as np

from core.errors import MeshError, SceneError
from meshes.record import BAR_GROUPS, CRATER_GROUPS, LAMB_GROUPS, Group

from .bodies import fill_body
from .far_field import INTERFACE_GROUPS

#: the keys each body shape needs
SHAPE_KEYS = {"box": ("min", "max"), "annulus": ("center", "outer_radius"),
              "disc": ("center", "radius"), "cylinder": ("center", "radius", "length")}


def _mesh_groups(mesh, dim):
    """The groups a generated far-field mesh has (meshes/record.py); None for a file."""
    return {"crater": CRATER_GROUPS.get(dim), "lamb": LAMB_GROUPS, "bar": BAR_GROUPS}.get(mesh)


def derive(scene):
    """The scene with the values that follow other keys filled in (SI):
    far_field.element_size, when not given, is the particle spacing; a body with
    extent = "near_field" (a cylinder about the vertical axis) reaches the crater far
    field's near field plus the band margin (coupling/effects.py's band_margin), its
    radius and length rounded up to whole spacings so that its lattice meets the symmetry
    planes, its bottom (center and clipping min) at -length."""
    ffs = scene.far_field
    if ffs is not None and ffs.element_size is None:
        if not scene.bodies or scene.sph is None:
            raise SceneError("far_field.element_size: required without SPH bodies")
        ffs = dataclasses.replace(ffs, element_size=scene.sph.spacing)
        scene = dataclasses.replace(scene, far_field=ffs)
    bodies = []
    for b, body in enumerate(scene.bodies):
        if body.extent == "near_field":
            body = _near_field_body(scene, body, f"bodies.{b}")
        bodies.append(body)
    return dataclasses.replace(scene, bodies=tuple(bodies))


def _near_field_body(scene, body, where):
    from .effects import band_margin
    ffs = scene.far_field
    if ffs is None or ffs.mesh != "crater" or ffs.near_field != "cylinder":
        raise SceneError(f"{where}.extent: \"near_field\" needs a crater far field with a "
                         "cylindrical near field")
    if body.shape != "cylinder" or body.center is None or len(body.center) != 3:
        raise SceneError(f"{where}.extent: \"near_field\" is for a cylinder with a center "
                         "[x, y, z_bottom]")
    dx = scene.sph.spacing
    margin = band_margin(scene)

    def whole(length):
        return dx * math.ceil(length / dx - 1e-9)
    radius, length = whole(ffs.near_field_radius + margin), whole(ffs.near_field_depth + margin)
    lo = None if body.min is None else (*body.min[:2], -length)
    return dataclasses.replace(body, radius=radius, length=length,
                               center=(*body.center[:2], -length), min=lo)


def validate(scene):
    """Raise SceneError for the first cross-key problem of a schema-checked scene."""
    _check_materials(scene)
    _check_sections(scene)
    positions = _check_bodies(scene)
    _check_boundaries(scene, positions)
    _check_supports(scene, positions)
    _check_initial_stress(scene, positions)
    _check_impactor(scene)
    _check_damping(scene)
    if scene.far_field is not None:
        _check_far_field(scene, positions)


def _dimension(where, vector, dim, what="components"):
    if len(vector) != dim:
        raise SceneError(f"{where}: needs {dim} {what}")


def _gravity_down(scene, where):
    """Gravity must point down the last axis (the vertical)."""
    g = scene.run.gravity
    if g is None or any(abs(c) > 0 for c in g[:-1]) or g[-1] >= 0:
        raise SceneError(f"{where}: needs run.gravity pointing along -"
                         + ("y" if scene.dimension == 2 else "z"))


# ------------------------------------------------------------------ materials
def _check_materials(scene):
    for name, t in scene.materials.items():
        where = f"materials.{name}"
        if t.model == "elastic":
            if not ({"shear_modulus", "bulk_modulus"} <= _given(t)
                    or {"youngs_modulus", "poisson_ratio"} <= _given(t)):
                raise SceneError(f"{where}: elastic needs youngs_modulus and poisson_ratio, "
                                 "or shear_modulus and bulk_modulus")
        elif t.model == "tait":
            if t.sound_speed is None:
                raise SceneError(f"{where}.sound_speed: required for model tait")
        else:
            _check_soil_and_foam(where, t)


def _given(record):
    return set(record.to_dict())


def _check_soil_and_foam(where, t):
    from sph.soil_and_foam import check_loading_curve
    for key in ("shear_modulus", "unloading_bulk_modulus"):
        if getattr(t, key) is None:
            raise SceneError(f"{where}.{key}: required for model soil_and_foam")
    if t.friction_angle is not None and any((t.a0, t.a1, t.a2)):
        raise SceneError(f"{where}: give friction_angle (and cohesion) or a0, a1, a2, not both")
    if (t.volumetric_strain is None) != (t.pressure is None):
        raise SceneError(f"{where}: the loading curve needs both volumetric_strain and pressure")
    if t.volumetric_strain is not None:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                check_loading_curve(np.array(t.volumetric_strain, dtype=float),
                                    np.array(t.pressure, dtype=float), t.unloading_bulk_modulus)
            for w in caught:
                warnings.warn(f"{where}.pressure: {w.message}", stacklevel=3)
        except ValueError as err:
            raise SceneError(f"{where}.pressure: {err}") from None


# ------------------------------------------------------------------ sections
def _check_sections(scene):
    dim = scene.dimension
    if scene.run.gravity is not None:
        _dimension("run.gravity", scene.run.gravity, dim)
    for name, pt in scene.receivers.items():
        _dimension(f"receivers.{name}", pt, dim, "coordinates")
    if scene.sph is None:
        if scene.bodies:
            raise SceneError("sph: required when the scene has bodies (sph.spacing)")
        if scene.far_field is None:
            raise SceneError("scene: needs SPH bodies or a [far_field]")
        return
    if scene.sph.h_min > 1 or scene.sph.h_max < 1:
        raise SceneError("sph.h_min/h_max: need h_min <= 1 <= h_max")
    if scene.sph.momentum_correction and not scene.sph.kernel_correction:
        raise SceneError("sph.momentum_correction: needs sph.kernel_correction = true "
                         "(it uses the gradient correction's B)")


# ------------------------------------------------------------------ bodies
def _check_bodies(scene):
    """Check each body and return the positions of all its particles (k, dim)."""
    dim = scene.dimension
    known = list(scene.materials)
    positions = []
    for b, body in enumerate(scene.bodies):
        where = f"bodies.{b}"
        if body.material not in known:
            raise SceneError(f"{where}.material: unknown material '{body.material}'"
                             + (f" (known: {', '.join(known)})" if known else ""))
        for name in SHAPE_KEYS[body.shape]:
            if getattr(body, name) is None:
                raise SceneError(f"{where}.{name}: required for shape {body.shape}")
        if body.shape in ("annulus", "disc") and dim != 2:
            raise SceneError(f"{where}.shape: {body.shape} is 2-D only")
        if body.shape == "cylinder" and dim != 3:
            raise SceneError(f"{where}.shape: cylinder is 3-D only")
        if body.shape == "box":
            lo, hi = np.array(body.min), np.array(body.max)
            if lo.size != dim or hi.size != dim or np.any(hi <= lo):
                raise SceneError(f"{where}: min and max need {dim} coordinates with max > min")
        else:
            _dimension(f"{where}.center", body.center, 3 if body.shape == "cylinder" else 2,
                       "coordinates" if body.shape != "cylinder" else "coordinates [x, y, z_bottom]")
            for name in ("min", "max"):
                if getattr(body, name) is not None and len(getattr(body, name)) < dim:
                    raise SceneError(f"{where}.{name}: needs {dim} coordinates")
        if body.shape == "annulus" and body.inner_radius >= body.outer_radius:
            raise SceneError(f"{where}.inner_radius: must be smaller than outer_radius")
        if body.velocity is not None:
            _dimension(f"{where}.velocity", body.velocity, dim)
        if body.velocity_profile == "cantilever_first_mode" and body.length is None:
            raise SceneError(f"{where}.length: required for the cantilever_first_mode profile")
        x, _ = fill_body(body, dim, scene.sph.spacing)
        if len(x) == 0:
            raise SceneError(f"{where}: the body holds no particle at spacing "
                             f"{scene.sph.spacing:g} m")
        positions.append(x)
    return np.concatenate(positions) if positions else np.zeros((0, dim))


def _check_boundaries(scene, x):
    dim, dx = scene.dimension, scene.sph.spacing if scene.sph is not None else 0.0
    for b, bd in enumerate(scene.boundaries):
        if len(bd.point) != dim or len(bd.normal) != dim:
            raise SceneError(f"boundaries.{b}: point and normal need {dim} components")
        n = np.array(bd.normal)
        if np.linalg.norm(n) == 0:
            raise SceneError(f"boundaries.{b}.normal: must not be zero")
        if not len(x):
            continue
        dist = (x - np.array(bd.point)) @ (n / np.linalg.norm(n))
        if dist.min() < 0.5 * dx * (1 - 1e-6):
            i = int(np.argmin(dist))
            raise SceneError(f"boundaries.{b}: a particle at {np.round(x[i], 6).tolist()} "
                             f"overlaps the {bd.kind} wall (distance {dist[i]:.3g} m < half a "
                             "spacing)")


def _check_supports(scene, x):
    for k, sup in enumerate(scene.supports):
        lo, hi = np.array(sup.min), np.array(sup.max)
        if lo.size != scene.dimension or hi.size != scene.dimension:
            raise SceneError(f"supports.{k}: min and max need {scene.dimension} coordinates")
        if sup.velocity is not None:
            _dimension(f"supports.{k}.velocity", sup.velocity, scene.dimension)
        if not np.any(np.all((x >= lo) & (x <= hi), axis=1)):
            raise SceneError(f"supports.{k}: the box holds no particle")


def _check_initial_stress(scene, x):
    ist = scene.initial_stress
    if ist is None:
        return
    _gravity_down(scene, "initial_stress: geostatic")
    if len(x) and (ist.surface - x[:, -1]).min() < 0:
        raise SceneError(f"initial_stress.surface: particles lie above the ground surface "
                         f"{ist.surface:g} m")


def _check_impactor(scene):
    imp = scene.impactor
    if imp is not None:
        if not scene.bodies:
            raise SceneError("impactor: needs SPH bodies to hit")
        _gravity_down(scene, "impactor")
        # it starts the gap above the ground and falls it under gravity (coupling/impactor.py)
        gap = imp.gap if imp.gap is not None else 0.5 * scene.sph.spacing
        fall = math.sqrt(2.0 * -scene.run.gravity[-1] * gap)
        if imp.velocity < fall * (1.0 - 1e-9):
            raise SceneError(f"impactor.velocity: {imp.velocity:g} m/s at first contact is less "
                             f"than the fall from rest over the gap gives ({fall:.3g} m/s); "
                             f"give a smaller impactor.gap (now {gap:g} m)")
        if (imp.pull_time is None) != (imp.pull_velocity is None):
            given, missing = (("pull_time", "pull_velocity") if imp.pull_velocity is None
                              else ("pull_velocity", "pull_time"))
            raise SceneError(f"impactor.{given}: needs impactor.{missing} (the pull-out is "
                             "given by both)")


# ------------------------------------------------------------------ damping
#: the material models the Rayleigh damping acts on (a Tait fluid has no stiffness to damp)
DAMPED_MODELS = ("elastic", "soil_and_foam")


def _check_damping(scene):
    """[damping]: two frequencies 0 <= f1 < f2 and a solid to damp."""
    dmp = scene.damping
    if dmp is None:
        return
    f = dmp.frequencies
    if len(f) != 2:
        raise SceneError(f"damping.frequencies: needs two frequencies [f1, f2] in Hz, got {len(f)}")
    if not 0.0 <= f[0] < f[1]:
        raise SceneError(f"damping.frequencies: needs 0 <= f1 < f2, got [{f[0]:g}, {f[1]:g}] Hz")
    solids = [b.material for b in scene.bodies
              if scene.materials[b.material].model in DAMPED_MODELS]
    if not solids and scene.far_field is None:
        raise SceneError("damping: the scene has no elastic or soil_and_foam body and no far "
                         "field to damp")


# ------------------------------------------------------------------ far field
def _check_far_field(scene, x):
    ffs, dim = scene.far_field, scene.dimension
    known = list(scene.materials)
    if ffs.material not in known:
        raise SceneError(f"far_field.material: unknown material '{ffs.material}'")
    mat = scene.materials[ffs.material]
    if mat.model != "elastic":
        raise SceneError(f"far_field.material: '{ffs.material}' is {mat.model}; the far "
                         "field is linear elastic (model = \"elastic\")")
    if mat.shear_modulus is not None and not mat.shear_modulus > 0:
        raise SceneError(f"far_field.material: '{ffs.material}' needs a positive shear modulus")
    if ffs.mesh == "file" and not ffs.mesh_file:
        raise SceneError("far_field.mesh_file: required with mesh = \"file\"")
    if ffs.mesh in ("lamb", "bar") and dim != 2:
        raise SceneError(f"far_field.mesh: {ffs.mesh} is a 2-D mesh")
    if ffs.mesh == "bar" and (ffs.length is None or ffs.width is None):
        raise SceneError("far_field.length, far_field.width: required with mesh = \"bar\"")
    if ffs.mesh == "crater":
        from meshes.crater import check_crater_parameters
        outer = ffs.outer_size if ffs.outer_size is not None else 4.0 * ffs.element_size
        try:
            check_crater_parameters(dim, ffs.radius, ffs.height, ffs.near_field,
                                    ffs.near_field_radius, ffs.near_field_depth,
                                    ffs.element_size, outer, ffs.size_growth)
        except MeshError as err:   # "mesh parameter 'near_field_radius'" -> its scene key
            raise SceneError(re.sub(r"mesh parameter '(\w+)'", lambda m: "far_field." + {
                "interface_size": "element_size"}.get(m[1], m[1]), str(err))) from None
    groups = _mesh_groups(ffs.mesh, dim)
    if (not scene.bodies and scene.run.gravity is not None and ffs.gravity_preload):
        _gravity_down(scene, "far_field.gravity_preload")
        if groups is not None and Group.OUTER_BOUNDARY not in groups:
            raise SceneError(f"far_field.gravity_preload: the {ffs.mesh} mesh has no outer "
                             "boundary to hold the preload (set it false)")
    if ffs.rollers is not None:
        for g in ffs.rollers:
            if groups is not None and g not in groups:
                raise SceneError(f"far_field.rollers: the {ffs.mesh} mesh has no group '{g}'")
    load = ffs.load
    if load is not None:
        if groups is not None and load.group not in groups:
            raise SceneError(f"far_field.load.group: the mesh has no group '{load.group}' "
                             f"(it has {', '.join(groups)})")
        direction = np.array(load.direction, dtype=float)
        if direction.size != dim or not np.linalg.norm(direction) > 0:
            raise SceneError(f"far_field.load.direction: needs {dim} components, not all zero")
    if scene.bodies:
        _check_band(scene, x)


def _check_band(scene, x):
    """SPH bodies with a far field: a mesh with a near field, elements near the spacing, and
    SPH bodies that reach a band and two kernel supports into the far field."""
    from .band import near_field_distance
    from .effects import band_margin
    ffs = scene.far_field
    ratio = ffs.element_size / scene.sph.spacing
    if not 0.5 <= ratio <= 2.0:
        raise SceneError(f"far_field.element_size: {ffs.element_size:g} m is {ratio:.2g} times "
                         f"the particle spacing {scene.sph.spacing:g} m (the interface needs "
                         "them within a factor of two)")
    if ffs.mesh not in INTERFACE_GROUPS:
        raise SceneError(f"far_field.mesh: SPH bodies with a far field need a mesh with a near "
                         f"field where the transition band starts ({', '.join(INTERFACE_GROUPS)})")
    need = band_margin(scene)
    reach = float(near_field_distance(ffs, scene.dimension)(x).max())
    if reach < need - scene.sph.spacing:
        where = (f"near_field_radius {ffs.near_field_radius:g} m, near_field_depth "
                 f"{ffs.near_field_depth:g} m" if ffs.mesh == "crater" else f"length {ffs.length:g} m")
        raise SceneError(f"bodies: the SPH region must reach {need:g} m into the far field "
                         f"beyond its interface ({where}); it reaches {max(reach, 0.0):g} m")
