"""What a scene costs before anything is built: refused (SceneError, one line naming the
keys) when its particles' neighbour sums, its particles or its far-field nodes could not
fit this machine's memory or any sane run (coupling/validate.py calls these)."""
import math
import os

import numpy as np

from core.errors import SceneError

from .bodies import estimate_body_particles


#: The most neighbours a particle's sums may have: the defaults give 22 (2-D) and 77
#: (3-D) within the kernel support and the Verlet skin, a Gaussian kernel with h up to
#: h_max = 2 about 2900 in 3-D; a smoothing_ratio of 1e29 put every particle in every sum
#: (smoothing_ratio = 2, 360 neighbours, took 272 s for the pounder_sph geostatic start)
NEIGHBOUR_LIMIT = 5000


def check_neighbour_count(scene):
    """Refuse a kernel reach (smoothing_ratio, neighbour_skin, h_max) that puts more than
    NEIGHBOUR_LIMIT particles in each particle's sums."""
    from sph.kernels import KERNEL_IDS, SUPPORT_RATIO
    sph, dim = scene.sph, scene.dimension
    grow = sph.h_max if sph.smoothing_length == "variable" else 1.0
    reach = (SUPPORT_RATIO[KERNEL_IDS[sph.kernel]] + sph.neighbour_skin) * sph.smoothing_ratio * grow
    count = (math.pi * reach ** 2) if dim == 2 else (4.0 / 3.0 * math.pi * reach ** 3)
    if not count <= NEIGHBOUR_LIMIT:
        raise SceneError(f"sph.smoothing_ratio, sph.neighbour_skin: each particle would sum over "
                         f"about {count:.3g} neighbours (reach {reach:.3g} spacings), more than "
                         f"{NEIGHBOUR_LIMIT}: give a smoothing_ratio near 1.2 and a skin below 1")


#: Memory a particle takes [bytes] on the first rank (or alone), at BYTES_AT particles: the
#: coupled crater scene with gravity peaks in the coupled geostatic start, which that rank
#: solves; measured beyond the interpreter's 0.14 GB: 37 kB a particle at 18,540 (0.82 GB),
#: 40 kB at 39,585 (1.74 GB), 82 kB at 208,000 (17.1 GB, 48 mm): the sparse factors and
#: blocks fill in faster than the particles grow, as n^BYTES_GROWTH (fitted to the last two);
#: with a tenth more. The SPH-only pounder takes 8.3 kB (223 MiB at 27,000).
BYTES_PER_PARTICLE = {"coupled": 45e3, "sph": 10e3}
BYTES_AT = 4e4
BYTES_GROWTH = {"coupled": 0.43, "sph": 0.0}
#: ... and on each other rank of an mpirun, which builds the whole model but takes the band
#: calibration's and the start's answers from the first: 23 kB at 39,585 (1.05 GB), 19.5
#: kB at 208,000 (4.2 GB)
BYTES_PER_PARTICLE_OTHER_RANKS = {"coupled": 25e3, "sph": 10e3}


def bytes_per_particle(kind, n):
    """The first rank's memory a particle [bytes] for n particles (BYTES_PER_PARTICLE)."""
    return BYTES_PER_PARTICLE[kind] * max(1.0, n / BYTES_AT) ** BYTES_GROWTH[kind]


#: beyond this many particles a run is refused whatever the memory (at 10 us a particle
#: and step it would take hours a step)
PARTICLE_LIMIT = 1e8


def available_memory():
    """Bytes of this machine's memory (os.sysconf's physical pages): a run whose estimate
    exceeds it can never run here. The memory free at the moment (MemAvailable) would
    refuse a scene because another job runs beside it, and make the check depend on it."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return float("inf")


def ranks_on_this_machine():
    """How many ranks of this MPI job share this machine's memory (1 in serial): Open MPI's
    OMPI_COMM_WORLD_LOCAL_SIZE. Every rank builds all the particles before it keeps its
    own (coupling/distributed.py), so the build needs that many times one rank's memory.
    Not a collective: a scene is validated on rank 0 alone too (the section plot reads
    scene.json)."""
    return _ranks("OMPI_COMM_WORLD_LOCAL_SIZE")


def ranks_of_this_job():
    """The ranks of this MPI job (1 in serial): OMPI_COMM_WORLD_SIZE, not a collective."""
    return _ranks("OMPI_COMM_WORLD_SIZE")


def _ranks(variable):
    try:
        return max(1, int(os.environ.get(variable, "1")))
    except ValueError:
        return 1


#: The fewest particles a rank may own when they are spread: a rank's box narrower than a
#: few kernel supports would hold a halo larger than its own particles
MIN_PARTICLES_PER_RANK = 100
#: The fewest far-field nodes a rank may own (dolfinx's partition of fewer cells than ranks
#: leaves ranks without a cell)
MIN_NODES_PER_RANK = 50


def check_rank_count(scene):
    """Refuse a rank count that the particles or the far field cannot carry (issue 14,
    bad input): each rank must own at least MIN_PARTICLES_PER_RANK particles and
    MIN_NODES_PER_RANK far-field nodes. Not a collective (ranks_of_this_job)."""
    ranks = ranks_of_this_job()
    if ranks == 1:
        return
    dim = scene.dimension
    if scene.bodies:
        dx = scene.sph.spacing
        n = sum(estimate_body_particles(body, dim, dx)[0] for body in scene.bodies)
        if n < MIN_PARTICLES_PER_RANK * ranks:
            raise SceneError(
                f"mpirun -n {ranks}: the bodies hold about {n:.0f} particles, fewer than the "
                f"{MIN_PARTICLES_PER_RANK} each of {ranks} ranks must own; run on at most "
                f"{max(1, int(n // MIN_PARTICLES_PER_RANK))} ranks, or give a finer sph.spacing")
    if scene.far_field is not None:
        nodes = estimate_far_field_nodes(scene.far_field, dim)[0]
        if nodes < MIN_NODES_PER_RANK * ranks:
            raise SceneError(
                f"mpirun -n {ranks}: the far field has about {nodes:.0f} nodes, fewer than "
                f"the {MIN_NODES_PER_RANK} each of {ranks} ranks must own; run on at most "
                f"{max(1, int(nodes // MIN_NODES_PER_RANK))} ranks, or give a finer "
                "far_field.element_size")


def _gb(n):
    return f"{n / 1e9:.3g} GB"


def check_particle_count(scene):
    """Refuse, before any lattice is allocated, bodies whose particles (or the lattice that
    fill_body cuts them from) would not fit in this machine's memory or PARTICLE_LIMIT."""
    dim, dx = scene.dimension, scene.sph.spacing
    counts = [estimate_body_particles(body, dim, dx) for body in scene.bodies]
    n = sum(c[0] for c in counts)
    lattice = max((c[1] for c in counts), default=0.0)
    kind = "coupled" if scene.far_field is not None else "sph"
    # every rank builds all the particles before it keeps its own (coupling/distributed.py)
    ranks = ranks_on_this_machine()
    lattice_bytes = lattice * dim * 8 * (dim + 2)
    first = bytes_per_particle(kind, min(n, PARTICLE_LIMIT))
    need = (max(n * first, lattice_bytes)
            + (ranks - 1) * max(n * BYTES_PER_PARTICLE_OTHER_RANKS[kind], lattice_bytes))
    have = available_memory()
    if not (n <= PARTICLE_LIMIT and need <= have):
        what = "a coupled run" if kind == "coupled" else "an SPH run"
        others = "the other rank" if ranks == 2 else f"each of the {ranks - 1} other ranks"
        each = (f" and {BYTES_PER_PARTICLE_OTHER_RANKS[kind] / 1e3:g} kB on {others} here "
                "(every rank builds all the particles)" if ranks > 1 else "")
        raise SceneError(
            f"sph.spacing: {dx:g} m would fill the bodies with about {n:.3g} particles, some "
            f"{_gb(need)} at {first / 1e3:.3g} kB a particle ({what}){each}, more "
            + (f"than the {PARTICLE_LIMIT:.0e} particles a run may have"
               if not n <= PARTICLE_LIMIT else f"than the {_gb(have)} of this machine's memory")
            + ": give a coarser spacing or smaller bodies")


#: Memory a far-field node takes [bytes], a generous bound (mesh, dolfinx function spaces,
#: the assembled stiffness with about 15 neighbour nodes of 9 entries a node in 3-D)
BYTES_PER_NODE = 20e3


def estimate_far_field_nodes(ffs, dim):
    """(nodes, the keys and size a refusal names, h_in, h_out) of a generated mesh: the
    volume over the largest element size to the power dim, plus the graded zone where
    h = h_in + g s grows from the interface (or the loaded surface) to h_out, integral
    A ds / h^dim = A (h_in^(1 - dim) - h_out^(1 - dim)) / ((dim - 1) g) over an interface
    of measure A; at most the volume over h_in^dim. The shipped scenes: 3208 for lamb's
    3342 nodes, 1441 for dr_crater's 2325."""
    h_in, g = np.float64(ffs.element_size), ffs.size_growth   # an overflow: inf, refused
    outer = ffs.outer_size if ffs.outer_size is not None else 4.0 * h_in
    if ffs.mesh == "crater":
        R, H, r, d = ffs.radius, ffs.height, ffs.near_field_radius, ffs.near_field_depth
        volume = (math.pi / 4 * (R * R * H - r * r * d)) if dim == 3 else (R * H - r * d)
        interface = math.pi / 4 * (2 * r * d + r * r) if dim == 3 else r + d
        keys, size = "far_field.radius, far_field.height", f"{R:g} m x {H:g} m"
    elif ffs.mesh == "lamb":
        volume, interface = ffs.half_width * ffs.depth, ffs.half_width
        keys, size = "far_field.half_width, far_field.depth", f"{ffs.half_width:g} m x {ffs.depth:g} m"
    else:   # bar: a uniform mesh of element_size
        volume, interface, outer = ffs.length * ffs.width, 0.0, h_in
        keys, size = "far_field.length, far_field.width", f"{ffs.length:g} m x {ffs.width:g} m"
    with np.errstate(over="ignore", divide="ignore"):
        graded = interface / ((dim - 1) * g) * (h_in ** (1 - dim) - np.float64(outer) ** (1 - dim))
        nodes = min(volume / h_in ** dim, volume / np.float64(outer) ** dim + graded)
    return nodes, keys, size, h_in, outer


def check_far_field_size(ffs, dim):
    """Refuse a generated mesh whose node count (estimate_far_field_nodes) does not fit in
    this machine's memory: a crater radius of 1e6 m asked gmsh for 1e13 nodes, a Lamb
    element_size of 1e-9 m aborted gmsh."""
    nodes, keys, size, h_in, outer = estimate_far_field_nodes(ffs, dim)
    have = available_memory()
    if not nodes * BYTES_PER_NODE <= have:
        raise SceneError(f"{keys}, far_field.element_size: a far field of {size} with elements "
                         f"of {h_in:g} m growing to {outer:g} m has at least {nodes:.3g} nodes, "
                         f"some {_gb(nodes * BYTES_PER_NODE)}, more than the {_gb(have)} of "
                         "this machine's memory")
