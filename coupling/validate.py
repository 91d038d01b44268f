"""Every check of a scene that no single key can make, before anything is built.

scene.py checks each key against SCHEMA (type, unit, range, choices); this module checks
what keys say together: materials complete for their model, bodies complete for their
shape and inside their walls, vectors of the scene's dimension, gravity where an effect
needs it, a far field that fits the SPH bodies, receivers on the model. It also refuses
what no run could answer: a density or sound speed beyond any material's (a unit slip), a
soil its own weight would crush, more particles or far-field nodes than this machine's
memory holds (estimated before anything is allocated,
coupling/capacity.py). Each failure is a SceneError whose
one line names the key. The builder (coupling/build.py) then only builds: what only a built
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
from .capacity import (check_far_field_size, check_neighbour_count, check_particle_count,
                       check_rank_count)
from .far_field import INTERFACE_GROUPS

#: the keys each body shape needs
SHAPE_KEYS = {"box": ("min", "max"), "annulus": ("center", "outer_radius"),
              "disc": ("center", "radius"), "cylinder": ("center", "radius", "length")}


def _mesh_groups(mesh, dim):
    """The groups a generated far-field mesh has (meshes/record.py); None for a file."""
    return {"crater": CRATER_GROUPS.get(dim), "lamb": LAMB_GROUPS, "bar": BAR_GROUPS}.get(mesh)


#: list keys that are no point or vector of the scene's space (a loading curve's values,
#: the two damping frequencies): their lengths are checked where they are used
NOT_VECTORS = ("volumetric_strain", "pressure", "frequencies")


def check_keys(scene):
    """What derive() relies on, before it runs: every point and vector of the scene's
    dimension (bodies.0.min = [0, 0] on a cylinder was completed with the body's bottom,
    [] was a traceback), [sph] for bodies, something to fill or mesh, and SPH soil under
    an impactor."""
    from .scene import SCHEMA
    for b, body in enumerate(scene.bodies):
        if body.shape in ("annulus", "disc") and scene.dimension != 2:
            raise SceneError(f"bodies.{b}.shape: {body.shape} is 2-D only")
        if body.shape == "cylinder" and scene.dimension != 3:
            raise SceneError(f"bodies.{b}.shape: cylinder is 3-D only")
    _check_vector_lengths("", scene, SCHEMA, scene.dimension)
    if scene.sph is None and scene.bodies:
        raise SceneError("sph: required when the scene has bodies (sph.spacing)")
    if not scene.bodies and scene.far_field is None:
        raise SceneError("bodies: the scene has no bodies to fill with particles and no "
                         "[far_field]: there is nothing to run" if scene.sph is not None
                         else "scene: needs SPH bodies or a [far_field]")
    if scene.impactor is not None and not scene.bodies:
        raise SceneError("impactor: the pounder needs SPH bodies (soil particles) to hit, and "
                         "bodies is empty (the far field alone has no contact)")


def _check_vector_lengths(path, record, spec, dim):
    """Raise for the first list key of a point or vector whose length is not dim."""
    for name, key in spec.items():
        value = getattr(record, name)
        where = f"{path}.{name}" if path else name
        if value is None or name in NOT_VECTORS:
            continue
        if isinstance(key, dict):
            _check_vector_lengths(where, value, key, dim)
        elif isinstance(key, tuple):
            form, sub = key
            if form == "points":
                for n, pt in value.items():
                    _dimension(f"{where}.{n}", pt, dim, "coordinates")
            else:
                items = value.items() if form == "table_of" else enumerate(value)
                for n, table in items:
                    _check_vector_lengths(f"{where}.{n}", table, sub, dim)
        elif key.kind is list:
            _dimension(where, value, dim, "coordinates" if key.unit == "length" else "components")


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
    _check_impactor(scene, positions)
    _check_damping(scene)
    if scene.far_field is not None:
        _check_far_field(scene, positions)
    _check_receivers(scene, positions)
    check_rank_count(scene)


def _dimension(where, vector, dim, what="components"):
    if len(vector) != dim:
        raise SceneError(f"{where}: needs {dim} {what} (the scene's dimension), got "
                         f"{len(vector)}")


def _gravity_down(scene, where):
    """Gravity must point down the last axis (the vertical)."""
    g = scene.run.gravity
    if g is None or any(abs(c) > 0 for c in g[:-1]) or g[-1] >= 0:
        raise SceneError(f"{where}: needs run.gravity pointing along -"
                         + ("y" if scene.dimension == 2 else "z"))


# ------------------------------------------------------------------ materials
#: No material is denser (osmium: 22,590 kg/m^3): above it a density is a unit slip, in
#: mm-s-tonne most often (tonne/mm^3: soil 2.35e-9, 2.35e-6 is 1000 times that)
DENSITY_LIMIT = 3.0e4
#: No solid carries sound faster (diamond: about 18 km/s): above it the moduli and the
#: density do not belong together (MPa given as Pa in mm-s-tonne, a density in kg/m^3
#: read in tonne/mm^3 ...), and the CFL step of eq. (19) would stall the run
SOUND_SPEED_LIMIT = 2.0e4
#: the largest volumetric strain the soil's own weight may give at the bottom of the
#: bodies in a geostatic start (the shipped scenes: 1.8% at most); beyond it the start's
#: density feedback diverges (an overflow, then eq. (18) of NaN)
GEOSTATIC_STRAIN_LIMIT = 0.25


def _unit_hint(scene):
    if scene.units != "mm-s-tonne":
        return "moduli in Pa, a density in kg/m^3"
    return "in mm-s-tonne moduli are in MPa, a density in tonne/mm^3: 2.35e-9 for 2350 kg/m^3"


def _check_material_range(scene, name, t):
    """Density and sound speed within what any soil, rock, metal or fluid has."""
    from .materials import resolve_material
    where = f"materials.{name}"
    factor = 1e-12 if scene.units == "mm-s-tonne" else 1.0
    if t.density > DENSITY_LIMIT:
        raise SceneError(f"{where}.density: {t.density * factor:g} ({t.density:.3g} kg/m^3) is "
                         f"denser than any material (at most {DENSITY_LIMIT:g} kg/m^3): a "
                         f"unit slip? ({_unit_hint(scene)})")
    mat = resolve_material(name, t)
    c = math.sqrt(mat.p_wave_modulus / mat.density)
    if not c <= SOUND_SPEED_LIMIT:
        keys = [k for k in ("sound_speed", "youngs_modulus", "shear_modulus", "bulk_modulus",
                            "unloading_bulk_modulus") if getattr(t, k) is not None]
        raise SceneError(f"{where}.{'/'.join(keys)}: with density {t.density:.3g} kg/m^3 the "
                         f"sound speed is {c:.3g} m/s, faster than in any solid (at most "
                         f"{SOUND_SPEED_LIMIT:g} m/s): a unit slip? ({_unit_hint(scene)})")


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
        _check_material_range(scene, name, t)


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
    if scene.sph is None:   # (check_keys: no bodies then, and a far field)
        return
    if scene.sph.h_min > 1 or scene.sph.h_max < 1:
        raise SceneError("sph.h_min/h_max: need h_min <= 1 <= h_max")
    if scene.sph.momentum_correction and not scene.sph.kernel_correction:
        raise SceneError("sph.momentum_correction: needs sph.kernel_correction = true "
                         "(it uses the gradient correction's B)")
    check_neighbour_count(scene)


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
        # (check_keys: each point and vector has dim coordinates, a cylinder's center
        # [x, y, z_bottom] too)
        if body.shape == "box" and np.any(np.array(body.max) <= np.array(body.min)):
            raise SceneError(f"{where}: min and max need max > min")
        if body.shape == "annulus" and body.inner_radius >= body.outer_radius:
            raise SceneError(f"{where}.inner_radius: must be smaller than outer_radius")
        if body.velocity_profile == "cantilever_first_mode" and body.length is None:
            raise SceneError(f"{where}.length: required for the cantilever_first_mode profile")
    if scene.bodies:
        check_particle_count(scene)
    for b, body in enumerate(scene.bodies):
        x, _ = fill_body(body, dim, scene.sph.spacing)
        if len(x) == 0:
            raise SceneError(f"bodies.{b}: the body holds no particle at spacing "
                             f"{scene.sph.spacing:g} m")
        positions.append(x)
    return np.concatenate(positions) if positions else np.zeros((0, dim))


def _check_boundaries(scene, x):
    dx = scene.sph.spacing if scene.sph is not None else 0.0
    for b, bd in enumerate(scene.boundaries):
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
    if len(x):
        _check_self_weight(scene, ist.surface - float(x[:, -1].min()))


def _check_self_weight(scene, depth):
    """The geostatic start compresses each body's material by its weight: at the deepest
    particle (the vertical stress rho g depth, an upper bound of the mean stress for K0 <=
    1) the volumetric strain must stay within GEOSTATIC_STRAIN_LIMIT. A density 1000 times
    too high (mm-s-tonne's 2.35e-6 for 2.35e-9) or a curve in Pa read as MPa gave an
    overflow and 'the weight sensitivity does not reproduce eq. (18)'."""
    from .materials import SoilAndFoam, Tait, resolve_material
    g = -scene.run.gravity[-1]
    for name in dict.fromkeys(b.material for b in scene.bodies):
        t = scene.materials[name]
        mat = resolve_material(name, t)
        p = t.density * g * depth
        if isinstance(mat, SoilAndFoam):
            strain = float(mat.strain_on_curve(p))
        elif isinstance(mat, Tait):
            strain = math.log1p(p * mat.exponent / mat.bulk_modulus) / mat.exponent
        else:
            strain = p / mat.bulk_modulus
        if strain > GEOSTATIC_STRAIN_LIMIT:
            stiff = {"soil_and_foam": "pressure" if t.pressure is not None
                     else "unloading_bulk_modulus", "tait": "sound_speed"}.get(
                         t.model, "bulk_modulus" if t.bulk_modulus is not None else "youngs_modulus")
            curve = "the loading curve" if stiff == "pressure" else f"its {stiff}"
            raise SceneError(
                f"materials.{name}.density, materials.{name}.{stiff}: its own weight "
                f"({t.density:.3g} kg/m^3, {p:.3g} Pa "
                f"at {depth:.3g} m below initial_stress.surface) would compress {name} by "
                f"{100 * strain:.3g}% on {curve} (at most {100 * GEOSTATIC_STRAIN_LIMIT:g}%): "
                f"a unit slip in the density or the stiffness? ({_unit_hint(scene)})")


def _check_impactor(scene, x):
    imp = scene.impactor
    if imp is not None:
        _gravity_down(scene, "impactor")
        # on the vertical axis (coupling/impactor.py): wider than the particles reach from
        # it, it would rest on the far field or on nothing, where it has no contact
        reach = float(np.linalg.norm(x[:, :-1], axis=1).max())
        radius = max(imp.bottom_radius, imp.top_radius)
        if radius >= reach:
            key = "bottom_radius" if imp.bottom_radius >= imp.top_radius else "top_radius"
            raise SceneError(f"impactor.{key}: the pounder ({radius:g} m) is wider than the SPH "
                             f"soil under it, which reaches {reach:.3g} m from its axis")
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


def _far_field_distance(ffs, dim, pt):
    """How far [m] a point lies outside a generated far field's domain (the crater mesh
    with its near-field hole, which the particles fill); None for a mesh file."""
    p = np.asarray(pt, dtype=float)
    if ffs.mesh == "crater":
        if dim == 3:
            r = math.hypot(max(p[0], 0.0), max(p[1], 0.0))
            out = [-p[0], -p[1], r - ffs.radius, p[2], -ffs.height - p[2]]
        else:
            out = [-p[0], p[0] - ffs.radius, p[1], -ffs.height - p[1]]
    elif ffs.mesh == "lamb":
        out = [-p[0], p[0] - ffs.half_width, p[1], -ffs.depth - p[1]]
    elif ffs.mesh == "bar":
        out = [-p[0], p[0] - ffs.length, -p[1], p[1] - ffs.width]
    else:
        return None
    return float(np.linalg.norm(np.maximum(out, 0.0)))


def _check_receivers(scene, x):
    """Each receiver within about a spacing of a particle, or an element size of the far
    field's domain: one farther off was read at the nearest particle ([1e6, 0, 0] in the
    crater scene read a particle 1e6 m away). A mesh file is checked when it is built."""
    ffs = scene.far_field
    for name, pt in scene.receivers.items():
        near = float(np.linalg.norm(x - np.array(pt), axis=1).min()) if len(x) else math.inf
        if scene.sph is not None and near <= scene.sph.spacing:
            continue
        if ffs is not None:
            off = _far_field_distance(ffs, scene.dimension, pt)
            if off is None or off <= ffs.element_size:   # a mesh file: its probe tells
                continue
        where = "" if ffs is None else f"{off:.3g} m outside the far field and "
        raise SceneError(f"receivers.{name}: {list(pt)} m is {where}"
                         + (f"{near:.3g} m from the nearest particle" if len(x) else
                            "the scene has no particles")
                         + ": it lies outside the model")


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
        raise SceneError(f"materials.{ffs.material}.shear_modulus: must be positive for the "
                         f"far field's material (far_field.material = '{ffs.material}'), got "
                         f"{mat.shear_modulus:g}")
    if ffs.mesh == "file" and not ffs.mesh_file:
        raise SceneError("far_field.mesh_file: required with mesh = \"file\"")
    if ffs.mesh in ("lamb", "bar") and dim != 2:
        raise SceneError(f"far_field.mesh: {ffs.mesh} is a 2-D mesh")
    if ffs.mesh == "bar" and (ffs.length is None or ffs.width is None):
        raise SceneError("far_field.length, far_field.width: required with mesh = \"bar\"")
    if ffs.mesh == "crater":
        from meshes.crater import check_crater_parameters
        outer = ffs.outer_size if ffs.outer_size is not None else 4.0 * ffs.element_size
        if outer < ffs.element_size:
            raise SceneError(f"far_field.outer_size: {outer:g} m is smaller than the elements at "
                             f"the interface (far_field.element_size {ffs.element_size:g} m), "
                             f"which grow to it: give at least {ffs.element_size:g} m")
        try:
            check_crater_parameters(dim, ffs.radius, ffs.height, ffs.near_field,
                                    ffs.near_field_radius, ffs.near_field_depth,
                                    ffs.element_size, outer, ffs.size_growth)
        except MeshError as err:   # "mesh parameter 'near_field_radius'" -> its scene key
            raise SceneError(re.sub(r"mesh parameter '(\w+)'", lambda m: "far_field." + {
                "interface_size": "element_size"}.get(m[1], m[1]), str(err))) from None
    if ffs.mesh != "file":
        check_far_field_size(ffs, dim)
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
        if not np.linalg.norm(direction) > 0:
            raise SceneError("far_field.load.direction: must not be zero")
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
