"""The SPH near field spread over MPI ranks (sph/halo.py), for the scenes it covers.

Under `mpirun -n N`, a scene whose stages all work on a rank's own particles and its halo
gets them distributed: after the build (every rank builds the whole set) each rank keeps
the free particles of its box and the transition band's particles in the far-field cells
it holds (they move with the far field, so they stay), the plan gains SpreadOverRanks at the head
of the neighbours phase and a HaloRefresh before each stage that reads, of its neighbours,
a field that an earlier stage of the step has changed. The loop, the records and the
outputs reduce over the ranks (Simulation.ranks); particle files are gathered on rank 0 in
the order of the particles' ids, the same files as a serial run writes.

A scene with a stage outside COVERED (`not_covered` names it; no shipped scene has one)
keeps the former scheme under MPI: every rank holds all the particles (the far field is
partitioned as always).
"""
from collections.abc import Mapping
from types import SimpleNamespace

import numpy as np

from core.fields import field_kind
from sph import material_damping, stages as sph_stages
from sph.artificial_stress import ArtificialStress
from sph.corrected_momentum import CorrectedMomentum
from sph.halo import HALO_FIELDS, STEP_HALO_FIELDS, HaloRefresh, Ranks, SpreadOverRanks

from .band import BandForcesToFarField, BandKinematics
from .far_field import FarFieldStep, FarFieldTimeStep
from .impactor import PounderContact, PounderMotion
from .plan import Plan

#: the stages whose work is the rank's own rows with halo columns (and reductions they
#: ask of ctx.ranks): the distributed plan takes these and no others
COVERED = (sph_stages.VerletSkin, sph_stages.MirrorGhosts, sph_stages.NeighbourSearch,
           sph_stages.VelocityGradient, sph_stages.KernelGradientCorrection,
           sph_stages.DensityUpdate, sph_stages.VariableSmoothingLength,
           sph_stages.ElasticStress, sph_stages.TaitPressure, sph_stages.SoilAndFoamStress,
           sph_stages.RefreshGhosts, sph_stages.CflTimeStep, sph_stages.PredictVelocity,
           sph_stages.MomentumAndEnergy, sph_stages.Gravity, sph_stages.LennardJonesWalls,
           sph_stages.LeapFrog, sph_stages.PrescribedVelocity, PounderContact, PounderMotion,
           BandForcesToFarField, BandKinematics, FarFieldStep, FarFieldTimeStep, ArtificialStress,
           material_damping.RestoreMaterialStress, material_damping.RayleighViscousStress,
           material_damping.RayleighTimeStep, material_damping.RayleighMassDamping,
           material_damping.RayleighMassWork, CorrectedMomentum)


def not_covered(sim):
    """Why the particles of sim cannot be distributed ("" when they can): the parts that
    distributed SPH does not cover yet."""
    if sim.particles is None:
        return "no particles"
    if sim.far_field is not None and _band(sim) is None:
        return "a far field without particles in it"
    others = sorted({st.name for st in sim.plan.stages if not isinstance(st, COVERED)})
    if others:
        return "the stages " + ", ".join(others)
    return ""


def spread_over_ranks(sim, comm, report=None):
    """Distribute sim's particles over comm's ranks (module docstring); sim is changed in
    place. report: the build's line printer, or None."""
    ps, scene = sim.particles, sim.scene
    from .effects import _kernel, _planes, _skin, MIRRORS
    from sph.kernels import SUPPORT_RATIO
    points, normals, _ = _planes(scene, MIRRORS)
    ranks = Ranks(comm)
    spread = SpreadOverRanks(SUPPORT_RATIO[_kernel(scene)], _skin(scene), points, normals)
    holders = [st for st in sim.plan.stages if isinstance(getattr(st, "index", None), np.ndarray)]
    if sim.crater is not None:
        holders.append(sim.crater)
        sim.crater.ranks = ranks
    band = _band(sim)
    pinned = None
    if band is not None:
        # a band particle stays with the rank of its first box for good (it moves with the
        # far field); the rank that holds its cell interpolates it (BandSpread)
        holders.append(band)
        n = ps.n_real
        pinned = ~ps.free[:n]
        former, mass = band.index.copy(), ps.m[:n].copy()
    if sim.near_field is not None:
        sim.near_field.ranks = ranks
    codes = {name: int(ps_material_code(sim, name)) for name in sim.index}
    owner = spread.distribute(ps, ranks, holders, pinned)
    sim.index = MaterialIndex(ps, codes)
    if band is not None:
        localise_band(band, comm, owner[former], former, mass)
    sim.plan = distributed_plan(sim.plan, spread)
    sim.pre, sim.post = sim.plan.before_step_size(), sim.plan.after_step_size()
    sim.stage_seconds = {st.name: 0.0 for st in sim.plan.stages}
    sim.ctx.ranks = sim.ranks = ranks
    sim.comm = comm
    sim.spread = spread
    if report is not None:
        counts = comm.gather(ps.n_real, root=0)
        if comm.rank == 0:
            report(f"build: particles spread over {comm.size} ranks ({', '.join(f'{c:,}' for c in counts)})")


def _band(sim):
    from .band import BandForcesToFarField
    st = sim.plan.first(BandForcesToFarField)
    return st.band if st is not None else None


def localise_band(band, comm, owner, former_index, mass):
    """Make the TransitionBand of a rank of spread particles (BandSpread): owner (k,) the
    rank that owns each band particle (band id order), former_index (k,) their slots
    before the particles spread, mass (n,) every particle's mass [kg]. band.index is
    already this rank's own band particles (ascending slots, the spread's reindex)."""
    from .band import BandSpread
    me, size = comm.rank, comm.size
    holder = np.empty(former_index.size, dtype=np.int64)
    for r, held in enumerate(comm.allgather(band.held)):
        holder[held] = r
    # the holder's side: its cells' particles sorted by (owner, band id)
    held = np.asarray(band.held, dtype=np.int64)
    sort = np.lexsort((held, owner[held]))
    held = held[sort]
    band.rows = np.ascontiguousarray(band.rows[sort])
    band.weights = np.ascontiguousarray(band.weights[sort])
    band._alpha_held = band.alpha[held]
    to_owners = np.bincount(owner[held], minlength=size).astype(np.int64)
    # the owner's side: its band particles in slot order (= their former order)
    own = np.flatnonzero(owner == me)
    own = own[np.argsort(former_index[own], kind="stable")]
    if own.size != band.index.size:
        raise AssertionError("the band particles of this rank's box are not the ones it has")
    order = np.lexsort((own, holder[own])).astype(np.int64)
    from_holders = np.bincount(holder[own], minlength=size).astype(np.int64)
    band.alpha = band.alpha[own]
    band.reference = band.reference[own]
    band._v_previous = band._v_previous[own]
    band.held = np.arange(held.size, dtype=np.int64)
    band._kinematics = np.zeros((held.size, band._kinematics.shape[1]))
    band.spread = BandSpread(comm, mass[former_index[held]], to_owners, from_holders, order)


def ps_material_code(sim, name):
    """The particles' material id of the material `name` (before the particles spread)."""
    idx = sim.index[name]
    return sim.particles.material[idx[0]] if len(idx) else -1


class MaterialIndex(Mapping):
    """{material name: the slots of this rank's particles of it}, as the build's index is
    for all of them, kept true as particles move between ranks."""

    def __init__(self, particles, codes):
        self.particles = particles
        self.codes = codes

    def __getitem__(self, name):
        ps = self.particles
        return np.flatnonzero(ps.material[: ps.n_real] == self.codes[name]).astype(np.int64)

    def __iter__(self):
        return iter(self.codes)

    def __len__(self):
        return len(self.codes)


def distributed_plan(plan, spread):
    """plan with SpreadOverRanks after the Verlet skin (else first) and a HaloRefresh of
    the changed halo fields before each stage that reads them of its neighbours (a stage
    with `own_rows_only` reads only its own rows); spread.step_fields: the fields the step
    leaves changed, which SpreadOverRanks sends at the next step's head."""
    out, placed = [], False
    stages = list(plan.stages)
    skin_at = next((k for k, st in enumerate(stages) if isinstance(st, sph_stages.VerletSkin)), -1)
    if skin_at < 0:
        out.append(spread)
        placed = True
    changed = set()
    for k, st in enumerate(stages):
        if placed and not getattr(st, "own_rows_only", False):
            need = sorted(f for f in st.reads if f in changed)
            if need:
                out.append(HaloRefresh(spread, tuple(need), st.phase))
                changed -= set(need)
        out.append(st)
        if k == skin_at:
            out.append(spread)
            placed = True
        changed |= {f for f in st.writes
                    if f in HALO_FIELDS + STEP_HALO_FIELDS and field_kind(f) is not None}
    # what the step leaves changed goes at the next one's head; x and v always (the
    # leap-frog's and the band's, and a halo particle's images follow its x)
    spread.step_fields = tuple(f for f in HALO_FIELDS if f in changed | {"x", "v"})
    return Plan(out)


#: the particles' fields the outputs read (gathered_particles)
_FIELDS = ("x", "v", "m", "rho", "p", "s", "e", "material", "pid", "free")


def gathered_particles(sim):
    """The particles' fields for the outputs: in a serial run (or with every rank holding
    all of them) the Particles themselves with x0; distributed, gathered on rank 0 in the
    order of their ids (None on the other ranks). An object with n_real, dim, x, v, m,
    rho, p, s, e, material, pid, free and x0."""
    ps = sim.particles
    if getattr(sim, "spread", None) is None:
        return SimpleNamespace(**{k: getattr(ps, k) for k in _FIELDS}, n_real=ps.n_real,
                               dim=ps.dim, x0=sim.x0)
    n = ps.n_real
    mine = {k: getattr(ps, k)[:n] for k in _FIELDS}
    mine["x0"] = sim.x0
    parts = sim.comm.gather(mine, root=0)
    if sim.comm.rank != 0:
        return None
    whole = {k: np.concatenate([p[k] for p in parts]) for k in mine}
    order = np.argsort(whole["pid"], kind="stable")
    whole = {k: v[order] for k, v in whole.items()}
    return SimpleNamespace(**whole, n_real=int(order.size), dim=ps.dim)


def distribution_summary(sim):
    """summary.json's `distributed` (collective; None unless the particles are spread): the
    particles each rank owns (of them in the transition band), the halo it holds and the
    bytes all ranks send per exchange of every halo field, the particle moves between ranks
    and the repartitions of the run, each rank's box at the end ({"min", "max"} [m],
    null for an open side) and each rank's peak resident memory [MiB] (the build's, where
    every rank builds the whole model, is in it)."""
    from .outputs import peak_memory_mib
    spread = getattr(sim, "spread", None)
    if spread is None:
        return None
    ps, comm = sim.particles, sim.comm
    owned = comm.allgather(int(ps.n_real))
    halo = comm.allgather(int(ps.n_halo))
    band = comm.allgather(int(np.count_nonzero(~ps.free[: ps.n_real])))
    boxes = [{"min": [float(v) if np.isfinite(v) else None for v in spread.lo[r]],
              "max": [float(v) if np.isfinite(v) else None for v in spread.hi[r]]}
             for r in range(comm.size)]
    return {"ranks": comm.size, "owned": owned, "band_owned": band, "halo": halo,
            "boxes": boxes, "peak_memory_mib": comm.allgather(peak_memory_mib()),
            "halo_bytes_per_exchange": int(comm.allreduce(spread.halo_bytes)),
            "migrations": int(spread.migrations), "repartitions": int(spread.repartitions)}
