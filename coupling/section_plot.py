"""The section through the impact axis (the paper's Fig. 7): effective stress over the near
and far field together, as one filled contour plot.

What is drawn, on the plane y = 0 (3-D; the model's plane in 2-D), in the deformed
configuration:
- the particles of the layer nearest the plane (by their initial y), triangulated
  (Delaunay of their current positions) without the triangles that have an edge longer
  than LONGEST spacings, so that the crater, a gap or the free surface is not bridged;
- the far field on its mesh: in 3-D the mesh faces lying on the plane (the symmetry plane
  of the quarter model), in 2-D its triangles; its von Mises stress averaged from the cells
  onto the nodes (area weights) from the run's XDMF (DG0 per cell), or the nodal
  (lumped-projection) stresses of the state in memory;
- where the two overlap (the transition band and the zones either side of it, where the
  particles move with the far field's interpolation), the particles, up to the band's outer
  edge (alpha = 1, the far field's full share), the far field beyond: the far field's
  stress inside the band is not the soil's. The cells at the near field's edge have no
  share of the band's forces (alpha = 0), so nothing holds their strain: measured on
  dr_crater at 250 mm, t = 0.42 s, 1.5 MPa in the cells at the hole's bottom against
  37 kPa in the particles there, 130 against 46 kPa at alpha = 0.45; at alpha = 1, 5.1 to
  5.6 m deep, within 4%. The far field's triangles that reach into the band take there the
  value of the nearest particle at their corners, so that no band value shows through.
  A step that remains at the band's outer edge near the surface (4 against 21 kPa at
  0.6 m depth, t = 0.42 s; 7.9 against 7.8 at t = 0) is, as far as measured, the two
  materials': the particles' MAT_005 soil (J2 <= a2 p^2, no tension) carries little
  shear where the pressure is small, the elastic far field any;
- the particles' colour reaches half a spacing past their centres at the ground surface
  and at a symmetry axis x = 0 (pad_particles), not at walls;
- one colour scale in kPa for both, from 0 in round steps to the largest value drawn (to
  the 99.5th percentile when the largest is a spike above 1.5 times that; the values above
  are magenta, the colour bar's arrow, and the title gives the largest);
- the pounder (its section at that time), the ground surface (the particles that started in
  the top layer, in their order, and the mesh's ground edges), the ground level at the start
  (dashed), the FE mesh's inner edge (dotted: the near field is inside it) and the model's
  outline; equal axes, limits fitted to the model and the pounder.

`read_section(outdir, time)` reads what a run wrote (particles.pvd and its VTUs,
far_field.xdmf/.h5, scene.json, history.csv) at the output nearest to `time`;
`simulation_section(sim, far_field)` takes the state in memory; `draw_section` writes the
PNG. `crater plot OUTDIR --time T` (coupling/cli.py) is read_section + draw_section.
"""
import csv
import json
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

#: a particle triangle with an edge longer than this many spacings is not drawn
LONGEST = 2.0
#: at most this many bands of the filled contours
LEVELS = 20


class SectionError(ValueError):
    """OUTDIR is not a run folder, lacks what the section needs, or `time` is outside it."""


@dataclass
class Section:
    """What draw_section draws, in the section's coordinates (horizontal, vertical) [m].

    particles: (xy (n, 2) now, xy0 (n, 2) at the start, von Mises (n,) [Pa], top (n,) bool:
        started in the top layer), or None;
    far_field: (xy (m, 2) now, xy0 (m, 2) at the start, triangles (k, 3), nodal von Mises
        (m,) [Pa]), or None;
    pounder: (z_bottom, height, bottom_radius, top_radius) [m], or None;
    alpha: fn(xy (k, 2) at the start) -> (k,), the far field's share in the transition band
        (0 in the near field, 1 beyond the band), or None (no band).
    """

    time: float
    dim: int
    spacing: float
    particles: tuple = None
    far_field: tuple = None
    pounder: tuple = None
    alpha: object = None


def band_alpha(scene):
    """fn(xy (k, 2) in the section, at the start) -> the far field's share alpha of the
    transition band (coupling/build.py, Model.band), or None for a scene without a band."""
    from .effects import band_geometry, is_coupled
    if not is_coupled(scene):
        return None
    from .band import near_field_distance
    zone, width = band_geometry(scene)
    distance = near_field_distance(scene.far_field, scene.dimension)

    def alpha(xy):
        x = np.zeros((len(xy), scene.dimension))
        x[:, 0], x[:, -1] = xy[:, 0], xy[:, 1]
        return np.clip((distance(x) - zone) / width, 0.0, 1.0)
    return alpha


# ---------------------------------------------------------------- the section's parts
def slice_particles(x, x0, vm, dim, spacing):
    """(xy, xy0, vm, top) of the particles in the section: in 3-D the layer whose initial
    y is nearest 0 (within half a spacing of it), (x, z) of them; in 2-D all. top: the
    particles that started within a spacing of the highest one (the ground surface)."""
    if dim == 3:
        y0 = x0[:, 1]
        layer = y0[np.argmin(np.abs(y0))]
        sel = np.abs(y0 - layer) < 0.5 * spacing
        x, x0, vm = x[sel][:, [0, 2]], x0[sel][:, [0, 2]], vm[sel]
    else:
        x, x0 = x[:, :2], x0[:, :2]
    top = x0[:, 1] > x0[:, 1].max() - 0.5 * spacing if len(x0) else np.zeros(0, bool)
    return x, x0, vm, top


def plane_faces(points, cells):
    """(k, 3) node indices of the section's triangles: in 2-D the cells; in 3-D the faces
    of tetrahedra whose three nodes lie on y = 0, and the cell of each (k,)."""
    if cells.shape[1] == 3:
        return cells, np.arange(len(cells))
    on = np.abs(points[:, 1]) <= 1e-9 * max(float(np.ptp(points, axis=0).max()), 1.0)
    faces, owner = [], []
    for drop in range(4):
        f = np.delete(cells, drop, axis=1)
        sel = on[f].all(axis=1)
        faces.append(f[sel])
        owner.append(np.flatnonzero(sel))
    return np.concatenate(faces), np.concatenate(owner)


def node_average(n_nodes, triangles, xy, values):
    """(n_nodes,) the triangle values averaged onto their nodes, weighted by area (NaN at a
    node of no triangle)."""
    a = triangle_areas(xy, triangles)
    num = np.zeros(n_nodes)
    den = np.zeros(n_nodes)
    for c in range(3):
        np.add.at(num, triangles[:, c], a * values)
        np.add.at(den, triangles[:, c], a)
    return np.divide(num, den, out=np.full(n_nodes, np.nan), where=den > 0)


def triangle_areas(xy, triangles):
    p = xy[triangles]
    return 0.5 * np.abs((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                        - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))


def compact(xy, xy0, triangles, values):
    """The far field's section with only the nodes of its triangles, renumbered."""
    used = np.unique(triangles)
    new = np.full(len(xy), -1, dtype=np.int64)
    new[used] = np.arange(len(used))
    return xy[used], xy0[used], new[triangles], values[used]


def triangulate_particles(xy, spacing, longest=LONGEST):
    """matplotlib Triangulation of the particles (Delaunay of xy (n, 2)), the triangles with
    an edge longer than `longest` spacings masked: a crater, a gap or the free surface is
    not bridged. A lattice's triangles have edges of 1 and 1.41 spacings."""
    import matplotlib.tri as mtri
    tri = mtri.Triangulation(xy[:, 0], xy[:, 1])
    p = xy[tri.triangles]
    edges = np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2)
    tri.set_mask(edges.max(axis=1) > longest * spacing)
    return tri


def split_band(triangles, alpha0, near):
    """(k,) bool: the triangles that one side draws: near (the particles) those with a
    corner in the near field or the band (alpha < 1), else (the far field) those with a
    corner beyond the band (alpha = 1). Both reach a triangle across the band's outer edge,
    the particles drawn on top: no gap between them. alpha0 (n,): alpha at the nodes'
    initial positions."""
    beyond = alpha0[triangles] >= 1.0 - 1e-9
    return (~beyond).any(axis=1) if near else beyond.any(axis=1)


def nearest_values(points, sources, values, chunk=2048):
    """(k,) the value of the nearest of `sources` (n, 2) at each of `points` (k, 2)."""
    out = np.empty(len(points))
    for i in range(0, len(points), chunk):
        d = ((points[i:i + chunk, None, :] - sources[None, :, :]) ** 2).sum(axis=2)
        out[i:i + chunk] = values[np.argmin(d, axis=1)]
    return out


def boundary_edges(triangles):
    """(k, 2) the edges of one triangle only (the outline, holes included)."""
    e = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                triangles[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    return uniq[count == 1]


def colour_top(values):
    """The colour scale's top [same unit]: the largest value, or the 99.5th percentile when
    the largest is a spike above 1.5 times it."""
    values = values[np.isfinite(values)]
    if not len(values):
        return 1.0
    top, p = float(values.max()), float(np.percentile(values, 99.5))
    top = p if top > 1.5 * p > 0 else top
    return top if top > 0 else 1.0


def nice_levels(top, most=LEVELS):
    """Contour levels 0, step, ..., a round step (1, 2, 2.5 or 5 x 10^k) giving at most
    `most` bands, the last level above `top` (a value equal to it is filled)."""
    raw = top / most
    mag = 10.0 ** np.floor(np.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw * (1 - 1e-12))
    n = int(np.floor(top / step + 1e-9)) + 1
    return step * np.arange(n + 1)


# ---------------------------------------------------------------- drawing
def pad_particles(xy, xy0, vm, top, spacing):
    """The particles with points added so that their colour reaches the soil's edges, not
    only their centres: above each particle that started in the top layer, half a spacing
    up (the ground surface; at the crater's bottom the pounder's face); and, when the model
    has a symmetry axis x = 0 (every particle started at x > 0), the particles within 1.5
    spacings of it mirrored (x -> -x; draw_section cuts the picture at x = 0).
    Returns (xy, xy0, vm) extended."""
    up = np.array([0.0, 0.5 * spacing])
    parts = [(xy, xy0, vm), (xy[top] + up, xy0[top] + up, vm[top])]
    if len(xy0) and xy0[:, 0].min() > 0.0:
        near = xy0[:, 0] < 1.5 * spacing
        flip = np.array([-1.0, 1.0])
        near_top = near & top
        parts += [(xy[near] * flip, xy0[near] * flip, vm[near]),
                  ((xy[near_top] + up) * flip, (xy0[near_top] + up) * flip, vm[near_top])]
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))


def draw_section(section, path):
    """Write the PNG of `section` (module docstring)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri
    ps, ff, dx, alpha = section.particles, section.far_field, section.spacing, section.alpha
    # what each side draws (split at the band's outer edge), before the colour scale
    ftr = ptr = None
    shown = []   # the values drawn (the colour scale's)
    band = alpha is not None and ps is not None and len(ps[0]) >= 3 and ff is not None
    if ff is not None and len(ff[2]):
        fxy, fxy0, ftri, fvm = ff
        ftr = mtri.Triangulation(fxy[:, 0], fxy[:, 1], ftri)
        if band:
            a = alpha(fxy0)
            ftr.set_mask(~split_band(ftri, a, near=False))
            # the far field's triangles reaching into the band take the particles' values
            # at their corners there, not their own (module docstring)
            fvm = fvm.copy()
            fvm[a < 1.0] = nearest_values(fxy0[a < 1.0], ps[1], ps[2])
        shown.append(fvm)
    if ps is not None and len(ps[0]) >= 3:
        pxy, pxy0, pvm = pad_particles(*ps, dx)
        ptr = triangulate_particles(pxy, dx)
        if band:
            ptr.set_mask(ptr.mask | ~split_band(ptr.triangles, alpha(pxy0), near=True))
            shown.append(ps[2][alpha(ps[1]) < 1.0])
        else:
            shown.append(ps[2])
    values = np.concatenate(shown) / 1e3 if shown else np.zeros(0)
    largest = float(np.nanmax(values)) if len(values) else 0.0
    levels = nice_levels(colour_top(values))
    top = levels[-1]
    extend = "max" if largest > top * (1 + 1e-9) else "neither"
    cmap = plt.get_cmap("jet").copy()
    cmap.set_over("magenta")   # above the scale (extend="max"): apart from its top red

    pts = [a for a in ((ps[0] if ps is not None else None), (ff[0] if ff is not None else None))
           if a is not None and len(a)]
    allxy = np.concatenate(pts) if pts else np.zeros((1, 2))
    lo, hi = allxy.min(axis=0), allxy.max(axis=0)
    if ps is not None and len(ps[0]):
        hi[1] = max(hi[1], ps[0][:, 1].max() + 0.5 * dx)
    if section.pounder is not None:
        zb, h, rb, rt = section.pounder
        hi[1] = max(hi[1], zb + h)
        hi[0] = max(hi[0], rt)
    pad = 0.02 * float((hi - lo).max())
    axis = -1e-9 <= lo[0] <= max(dx, 1e-9)   # the model starts at a symmetry axis x = 0
    lo, hi = lo - pad, hi + pad
    if axis:
        lo[0] = 0.0
    width = 7.5
    height = min(max(0.8 * width * (hi[1] - lo[1]) / (hi[0] - lo[0]), 3.0), 11.0)
    fig, ax = plt.subplots(figsize=(width, height + 0.7))

    filled = None
    if ftr is not None:
        filled = ax.tricontourf(ftr, np.nan_to_num(fvm) / 1e3, levels=levels, cmap=cmap,
                                extend=extend)
        edges = boundary_edges(ftri)
        x0, z0 = fxy0[:, 0], fxy0[:, 1]
        tol = 1e-6 * max(float(np.ptp(fxy0, axis=0).max()), 1.0)

        def at(v, c):
            return (np.abs(v[edges] - c) < tol).all(axis=1)
        ground = at(z0, z0.max())
        outer = at(x0, x0.min()) | at(x0, x0.max()) | at(z0, z0.min())
        _edges(ax, fxy, edges[outer & ~ground], color="k", lw=0.8)
        _edges(ax, fxy, edges[ground], color="k", lw=1.2)
        inner = edges[~(outer | ground)]
        if len(inner):
            _edges(ax, fxy, inner, color="w", lw=1.0, ls=(0, (1, 2)))
            ax.plot([], [], color="0.5", lw=1.0, ls=(0, (1, 2)),
                    label="FE mesh edge (near field inside)")
    if ptr is not None and (~ptr.mask).any():
        filled = ax.tricontourf(ptr, pvm / 1e3, levels=levels, cmap=cmap, extend=extend)
        xy, xy0, _, is_top = ps
        if is_top.any():
            s = xy[is_top][np.argsort(xy0[is_top, 0])] + [0.0, 0.5 * dx]
            if axis:
                s = np.vstack([[0.0, s[0, 1]], s])
            ax.plot(s[:, 0], s[:, 1], "k-", lw=1.2, label="ground surface")
            ax.axhline(xy0[is_top, 1].max() + 0.5 * dx, color="k", lw=0.6, ls="--",
                       label="ground at the start")
    if section.pounder is not None:
        zb, h, rb, rt = section.pounder
        ax.fill([0, rb, rt, 0], [zb, zb, zb + h, zb + h], facecolor="0.75", edgecolor="k",
                lw=1.2, label="pounder", zorder=3)
    if axis:
        ax.axvline(0.0, color="k", lw=0.8, ls="-.", zorder=4)
    if filled is not None:
        ticks = levels[::2] if len(levels) > 11 else levels
        cb = fig.colorbar(filled, ax=ax, ticks=ticks, shrink=0.85, pad=0.02)
        cb.set_label("effective (von Mises) stress [kPa]")
        cb.ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%.0f"))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x, distance from the axis [m]" if axis else "x [m]")
    ax.set_ylabel("z [m]" if section.dim == 3 else "y [m]")
    ax.set_title(f"Effective stress at t = {section.time:.3f} s (largest {largest:.0f} kPa)",
                 fontsize=11)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _edges(ax, xy, edges, **style):
    from matplotlib.collections import LineCollection
    if len(edges):
        ax.add_collection(LineCollection(xy[edges], **style))


# ---------------------------------------------------------------- from memory
def simulation_section(sim, far_field=None, particles=None):
    """The Section of the state in memory (rank 0). far_field: (positions, von Mises, ids)
    of coupling.outputs.far_field_section(sim, ids=True), with sim.far_field_mesh (the
    MeshRecord, the same on every rank) for its triangles; particles: the particles'
    fields with x0 (coupling.distributed.gathered_particles; None: sim's own)."""
    from .impactor import PounderMotion
    from .outputs import von_mises
    scene, dx = sim.scene, sim.scene.sph.spacing
    dim = sim.scene.dimension
    if particles is None and sim.particles is not None:
        from .distributed import gathered_particles
        particles = gathered_particles(sim)
    ps, particles = particles, None
    if ps is not None:
        n = ps.n_real
        particles = slice_particles(ps.x[:n], ps.x0[:n], von_mises(ps.s[:n]), dim, dx)
    ff = None
    record = getattr(sim, "far_field_mesh", None)
    if far_field is not None and len(far_field) == 3 and record is not None:
        xy_now, vm, ids = far_field
        pts = record.points
        faces, _ = plane_faces(pts, record.cells)
        cols = [0, 2] if dim == 3 else [0, 1]
        xy = pts[:, cols].copy()
        xy[ids] = xy_now
        node_vm = np.full(len(pts), np.nan)
        node_vm[ids] = vm
        ff = compact(xy, pts[:, cols], faces, node_vm)
    pounder = None
    motion = sim.plan.first(PounderMotion)
    if motion is not None:
        p = motion.pounder
        pounder = (p.z_bottom, p.height, p.bottom_radius, p.top_radius)
    return Section(sim.ctx.time, dim, dx, particles, ff, pounder, band_alpha(scene))


# ---------------------------------------------------------------- from a run's folder
def output_times(outdir):
    """The field output times of the run in outdir (the particles' .pvd, else the far
    field's XDMF); raises SectionError when outdir holds no run's field output."""
    if not os.path.isdir(outdir):
        raise SectionError(f"{outdir} is not a folder")
    if not os.path.exists(os.path.join(outdir, "scene.json")):
        raise SectionError(f"{outdir} is not a crater run folder (no scene.json)")
    pvd = _pvd(outdir)
    if pvd:
        return [t for t, _ in pvd]
    xdmf = _xdmf_series(outdir, "von_mises")
    if xdmf:
        return [t for t, _ in xdmf]
    raise SectionError(f"{outdir} holds no field output (particles.pvd, far_field.xdmf): "
                       "was it run with run.field_output = false?")


def nearest_output(times, time=None):
    """Index of the output nearest to `time` (None: the last); SectionError when time is
    outside the run (before its first or after its last output by more than half the
    interval between outputs)."""
    if time is None:
        return len(times) - 1
    t = np.asarray(times)
    gap = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    slack = 0.5 * gap + 1e-9 * max(abs(t[-1]), 1.0)
    if not (t[0] - slack <= time <= t[-1] + slack):
        raise SectionError(f"t = {time:g} s is outside the run's outputs ({t[0]:g} to "
                           f"{t[-1]:g} s)")
    return int(np.argmin(np.abs(t - time)))


def read_section(outdir, time=None):
    """The Section of the output in outdir nearest to `time` (None: the last)."""
    times = output_times(outdir)
    k = nearest_output(times, time)
    t = times[k]
    with open(os.path.join(outdir, "scene.json")) as f:
        scene = json.load(f)
    dim = int(scene["dimension"])
    dx = float(scene.get("sph", {}).get("spacing", 0.0))
    particles = None
    pvd = _pvd(outdir)
    if pvd:
        import meshio
        path = os.path.join(outdir, _nearest(pvd, t))
        try:
            mesh = meshio.read(path)
        except Exception as err:   # noqa: BLE001 - a missing or truncated file: one line
            raise SectionError(f"cannot read {path}: {err}") from None
        x = mesh.points[:, :dim]
        x0 = x - mesh.point_data["displacement"][:, :dim]
        particles = slice_particles(x, x0, mesh.point_data["von_mises"], dim, dx)
    far_field = _read_far_field(outdir, t, dim)
    pounder = None
    imp = scene.get("impactor")
    if imp:
        zb = _history_value(outdir, t, "impactor_z")
        if zb is not None:
            pounder = (zb, float(imp["height"]), float(imp["bottom_radius"]),
                       float(imp["top_radius"]))
    return Section(t, dim, dx, particles, far_field, pounder, _scene_alpha(scene))


def _scene_alpha(raw):
    """band_alpha of scene.json's scene (SI, as the run resolved it), or None when it has
    no band or cannot be read back (then the far field is drawn over the whole band)."""
    if not raw.get("far_field") or not raw.get("bodies"):
        return None
    from .scene import validate_scene
    raw = {k: v for k, v in raw.items() if k != "units"}   # its values are SI already
    try:
        return band_alpha(validate_scene(raw))
    except (KeyError, TypeError, ValueError):   # InputError among them
        return None


def _xml_root(path):
    """The root element of an XML output of the run, None when there is no such file."""
    if not os.path.exists(path):
        return None
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as err:
        raise SectionError(f"cannot read {path}: {err}") from None


def _pvd(outdir):
    root = _xml_root(os.path.join(outdir, "particles.pvd"))
    if root is None:
        return []
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def _xdmf_series(outdir, name):
    """[(time, HDF5 dataset path)] of function `name` in far_field.xdmf ([] without it)."""
    root = _xml_root(os.path.join(outdir, "far_field.xdmf"))
    if root is None:
        return []
    series = []
    for grid in root.iter("Grid"):
        if grid.get("Name") == name and grid.get("GridType") == "Uniform":
            when = grid.find("Time")
            item = grid.find("Attribute/DataItem")
            if when is not None and item is not None:
                series.append((float(when.get("Value")), item.text.strip().split(":", 1)[1]))
    return series


def _nearest(series, t):
    times = np.array([s[0] for s in series])
    return series[int(np.argmin(np.abs(times - t)))][1]


def _read_far_field(outdir, t, dim):
    """The far field's section (Section.far_field) at the output nearest t, or None."""
    vm_series = _xdmf_series(outdir, "von_mises")
    if not vm_series:
        return None
    import h5py
    path = os.path.join(outdir, "far_field.h5")
    try:
        with h5py.File(path, "r") as h5:
            pts = h5["/Mesh/mesh/geometry"][...]
            cells = h5["/Mesh/mesh/topology"][...].astype(np.int64)
            cell_vm = h5[_nearest(vm_series, t)][...].reshape(-1)
            u_series = _xdmf_series(outdir, "displacement")
            u = h5[_nearest(u_series, t)][...] if u_series else np.zeros_like(pts)
    except (OSError, KeyError) as err:
        raise SectionError(f"cannot read {path}: {err}") from None
    pts = pts[:, :dim]
    faces, owner = plane_faces(pts, cells)
    if not len(faces):
        return None
    cols = [0, 2] if dim == 3 else [0, 1]
    xy0 = pts[:, cols]
    xy = xy0 + u[:, cols]
    vm = node_average(len(pts), faces, xy0, cell_vm[owner])
    return compact(xy, xy0, faces, vm)


def _history_value(outdir, t, column):
    """history.csv's `column` in the row nearest time t, or None."""
    path = os.path.join(outdir, "history.csv")
    if not os.path.exists(path):
        return None
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get(column) not in (None, "")]
    if not rows:
        return None
    times = np.array([float(r["time"]) for r in rows])
    return float(rows[int(np.argmin(np.abs(times - t)))][column])
