"""The SPH particles as a structure of arrays.

Real particles (this rank's own) occupy slots 0..n_real-1; under MPI the halo follows,
n_halo copies of other ranks' particles within reach (sph/halo.py), and then the ghost
(mirror) particles, 0..n_ghost-1 after the sources (real and halo), rebuilt with the
neighbour list (sph/boundaries.py). Arrays that halo and ghosts need (the fields read by the
pair sweeps) have room for them; rates exist for real particles only. Every particle carries
a global id `pid` that survives reordering and migration between ranks.

Fields (SI): x, v (n, dim) [m, m/s]; m [kg]; rho, rho0 [kg/m^3]; h, h0 [m]; p [Pa,
compression-positive]; s (n, 3, 3) [Pa] deviatoric stress; c [m/s] sound speed; e [J/kg]
specific internal energy; material [int]; pid [int]; stress_weight [-] the share of
the particle's stress in the pair forces (1, or 1 - alpha in a transition band); free
[bool] False where the far field moves the particle.
"""
import numpy as np


class Particles:
    """Structure-of-arrays particle store; see the module docstring."""

    _with_ghosts = ("x", "v", "v_pred", "m", "rho", "h", "p", "s", "c", "stress_weight")

    def __init__(self, x, v, m, rho, h, material, reference_density, pid=None):
        x = np.ascontiguousarray(x, dtype=np.float64)
        n, dim = x.shape
        self.n_real = n
        self.dim = dim
        self.n_ghost = 0
        self.n_halo = 0
        self.capacity = n
        self.x = x.copy()
        self.v = np.ascontiguousarray(v, dtype=np.float64).reshape(n, dim).copy()
        self.v_pred = self.v.copy()
        self.m = np.ascontiguousarray(m, dtype=np.float64).copy()
        self.rho = np.ascontiguousarray(rho, dtype=np.float64).copy()
        self.rho0 = np.ascontiguousarray(reference_density, dtype=np.float64).copy()
        self.h = np.ascontiguousarray(h, dtype=np.float64).copy()
        self.h0 = self.h.copy()
        self.p = np.zeros(n)
        self.s = np.zeros((n, 3, 3))
        self.c = np.zeros(n)
        # the share (1 - alpha) of the SPH stress in a transition band (1 elsewhere)
        self.stress_weight = np.ones(n)
        # particles the leap-frog moves; False for those slaved to the far field
        self.free = np.ones(n, dtype=bool)
        self.e = np.zeros(n)
        self.material = np.ascontiguousarray(material, dtype=np.int64).copy()
        self.pid = np.arange(n, dtype=np.int64) if pid is None else np.asarray(pid, np.int64).copy()
        # rates and per-step products, real particles only
        self.dv_dt = np.zeros((n, dim))
        self.dv_dt_external = np.zeros((n, dim))   # Lennard-Jones walls and supports
        self.dv_dt_mirror = np.zeros((n, dim))     # the ghosts' reaction (mirror planes)
        self.mirror_power = np.zeros(n)            # [W/kg] energy the ghost pairs bring in
        self.de_dt = np.zeros(n)
        self.drho_dt = np.zeros(n)
        self.velocity_gradient = np.zeros((n, 3, 3))
        # CSR neighbours of the real particles (columns include ghosts)
        self.nbr_start = np.zeros(n + 1, dtype=np.int64)
        self.nbr_index = np.zeros(0, dtype=np.int32)
        # per row, how many columns j > i lead it (sph.neighbours.order_rows_upper_first)
        self.nbr_upper = np.zeros(n, dtype=np.int32)
        # ghost bookkeeping
        self.ghost_source = np.zeros(0, dtype=np.int64)
        self.ghost_reflection = np.zeros((0, 3, 3))
        self.ghost_offset = np.zeros((0, 3))
        self.ghost_velocity_map = np.zeros((0, 3, 3))
        self.ghost_stress_map = np.zeros((0, 3, 3))
        # fields that only some stages need, allocated by them (require()), and the names
        # of those among them that are work space (scratch()), not per-particle state
        self.extra = {}
        self.scratch_names = set()

    @property
    def n_sources(self):
        """The points mirror ghosts are made of: the real particles and the halo."""
        return self.n_real + self.n_halo

    @property
    def n_total(self):
        return self.n_real + self.n_halo + self.n_ghost

    # per-particle state of the real particles besides the ghost-carrying fields and extra
    _per_particle = ("rho0", "h0", "free", "e", "material", "pid", "dv_dt", "dv_dt_external",
                     "dv_dt_mirror", "mirror_power", "de_dt", "drho_dt", "velocity_gradient")

    def state_of(self, index):
        """{name: rows} of every per-particle field of the real particles `index` (a copy):
        what a particle takes with it to another rank (sph/halo.py). The ghost-carrying
        fields, the rates, and the extra fields of n_real rows that are not work space."""
        out = {}
        for name in self._with_ghosts + self._per_particle:
            out[name] = getattr(self, name)[index]
        for name, arr in self.extra.items():
            if name not in self.scratch_names and arr.shape[0] == self.n_real:
                out["extra:" + name] = arr[index]
        return out

    def keep_and_add(self, keep, incoming):
        """Keep the real particles `keep` (in that order) and append `incoming` (a dict as
        state_of returns, or None); halo and ghosts are dropped (rebuilt with the neighbour
        list), work space freed, the neighbour list emptied."""
        added = 0 if incoming is None else int(incoming["pid"].shape[0])
        n_new = keep.shape[0] + added
        for name in self._with_ghosts + self._per_particle:
            old = getattr(self, name)
            new = np.zeros((n_new,) + old.shape[1:], dtype=old.dtype)
            new[: keep.shape[0]] = old[keep]
            if added:
                new[keep.shape[0]:] = incoming[name]
            setattr(self, name, new)
        for name in list(self.extra):
            arr = self.extra[name]
            if name in self.scratch_names or arr.shape[0] != self.n_real:
                del self.extra[name]
                continue
            new = np.zeros((n_new,) + arr.shape[1:], dtype=arr.dtype)
            new[: keep.shape[0]] = arr[keep]
            if added:
                new[keep.shape[0]:] = incoming["extra:" + name]
            self.extra[name] = new
        self.scratch_names.clear()
        self.n_real = self.capacity = n_new
        self.n_halo = self.n_ghost = 0
        self.nbr_start = np.zeros(n_new + 1, dtype=np.int64)
        self.nbr_index = np.zeros(0, dtype=np.int32)
        self.nbr_upper = np.zeros(n_new, dtype=np.int32)

    def ensure_capacity(self, n_total):
        """Grow the ghost-carrying arrays to hold n_total points; the ghost part grows by
        at least half (amortised), the real part not at all (a 1.5x growth of the whole
        capacity had left 2.4 ghost slots per ghost in a 97k-particle block)."""
        if n_total <= self.capacity:
            return
        ghost_room = self.capacity - self.n_real
        new_cap = max(n_total, self.n_real + int(1.5 * ghost_room) + 16)
        for name in self._with_ghosts:
            old = getattr(self, name)
            grown = np.zeros((new_cap,) + old.shape[1:], dtype=old.dtype)
            grown[: old.shape[0]] = old
            setattr(self, name, grown)
        self.capacity = new_cap

    def require(self, name, tail_shape=(), fill=0.0, dtype=np.float64):
        """Per-real-particle field `name`, allocated on first request (by the stage that
        needs it) and returned."""
        if name not in self.extra:
            self.extra[name] = np.full((self.n_real,) + tuple(tail_shape), fill, dtype=dtype)
        return self.extra[name]

    def scratch(self, name, tail_shape=()):
        """A work array `name` with a row for every slot (real and ghost, up to capacity),
        kept between steps and regrown with the capacity; its contents are the caller's."""
        arr = self.extra.get(name)
        if arr is None or arr.shape[0] < self.capacity:
            arr = np.empty((self.capacity,) + tuple(tail_shape))
            self.extra[name] = arr
            self.scratch_names.add(name)
        return arr
