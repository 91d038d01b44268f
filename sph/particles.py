"""The SPH particles as a structure of arrays.

Real particles occupy slots 0..n_real-1; ghost (mirror) particles follow, 0..n_ghost-1 after
them, rebuilt every step (sph/boundaries.py). Arrays that ghosts need (the fields read by the
pair sweeps) have room for them; rates exist for real particles only. Every particle carries
a global id `pid` that survives reordering and, later, distribution over ranks.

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
        # fields that only some stages need, allocated by them (require())
        self.extra = {}

    @property
    def n_total(self):
        return self.n_real + self.n_ghost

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
        return arr
