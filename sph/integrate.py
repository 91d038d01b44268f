"""Time integration: leap-frog (Stormer-Verlet, velocity form), paper section 3.4, and the
CFL time step, paper eq. (19).

Positions live at whole steps t_n, velocities at half steps. With dt_n = t_{n+1} - t_n and
the kick interval dt_k = (dt_{n-1} + dt_n)/2 (dt_{-1} = 0, so the first kick is a half one):

    v_{n+1/2} = v_{n-1/2} + dt_k a_n,   x_{n+1} = x_n + dt_n v_{n+1/2},   e += dt_k de_n/dt

The rates at t_n use the predicted velocity v_n ~ v_{n-1/2} + dt_k/2 a_{n-1}, which keeps
the exchange between kinetic and internal energy exact to O(dt^3) per unit time.
Density, smoothing length and stress are advanced over dt_{n-1} from the velocity
gradient of v_{n-1/2} at x_n (the central-difference stress update of explicit codes).
"""
import math

import numpy as np
from numba import njit, prange


@njit(cache=True, parallel=True)
def predict_velocity(n_real, dt_half, v, dv_dt_previous, out_v_pred):
    """out_v_pred = v + dt_half a_{n-1} for the real particles [m/s] (overwritten)."""
    dim = v.shape[1]
    for i in prange(n_real):
        for d in range(dim):
            out_v_pred[i, d] = v[i, d] + dt_half * dv_dt_previous[i, d]


#: Reductions run over this many fixed chunks, in parallel, and the chunk results are
#: combined in order: the sums are the same for any number of threads.
REDUCTION_CHUNKS = 64


@njit(cache=True, parallel=True)
def kick_drift(n_real, dt_kick, dt, dv_dt, dv_dt_external, dv_dt_mirror, mirror_power, m,
               de_dt, inout_v, inout_x, inout_e):
    """Leap-frog kick and drift of the real particles (see module docstring).

    dv_dt (n_real, dim) [m/s^2] all accelerations; dv_dt_external the part of walls and
    supports, dv_dt_mirror the ghosts' reaction; mirror_power (n_real,) [W/kg] the ghost
    pairs' energy input; m (n,) [kg]; de_dt (n_real,) [J/kg/s]. inout_v, inout_x, inout_e
    updated. Returns (impulse (3,) [N s], work [J]) of walls, supports and mirror planes
    over this kick; a wall's work uses the mid-interval velocity (v_{n-1/2} + v_{n+1/2})/2.
    """
    dim = inout_v.shape[1]
    chunk = (n_real + REDUCTION_CHUNKS - 1) // REDUCTION_CHUNKS
    partial = np.zeros((REDUCTION_CHUNKS, 4))   # impulse x, y, z, work
    for b in prange(REDUCTION_CHUNKS):
        for i in range(b * chunk, min((b + 1) * chunk, n_real)):
            for d in range(dim):
                v_old = inout_v[i, d]
                v_new = v_old + dt_kick * dv_dt[i, d]
                f_ext = m[i] * dv_dt_external[i, d]
                partial[b, d] += dt_kick * (f_ext + m[i] * dv_dt_mirror[i, d])
                partial[b, 3] += dt_kick * f_ext * 0.5 * (v_old + v_new)
                inout_v[i, d] = v_new
                inout_x[i, d] += dt * v_new
            inout_e[i] += dt_kick * de_dt[i]
            partial[b, 3] += dt_kick * m[i] * mirror_power[i]
    impulse = np.zeros(3)
    work = 0.0
    for b in range(REDUCTION_CHUNKS):
        for d in range(3):
            impulse[d] += partial[b, d]
        work += partial[b, 3]
    return impulse, work


@njit(cache=True, parallel=True)
def add_body_acceleration(n_real, g, inout_dv_dt):
    """dv/dt += g (dim,) [m/s^2], a body force per unit mass (gravity), real particles."""
    dim = inout_dv_dt.shape[1]
    for i in prange(n_real):
        for d in range(dim):
            inout_dv_dt[i, d] += g[d]


@njit(cache=True, parallel=True)
def update_density(n_real, dt, drho_dt, inout_rho):
    """rho += dt drho/dt (continuity, eq. 9) [kg/m^3]."""
    for i in prange(n_real):
        inout_rho[i] += dt * drho_dt[i]


@njit(cache=True, parallel=True)
def update_smoothing_length(n_real, dim, rho, rho0, h0, hmin, hmax, out_h):
    """h = h0 (rho0/rho)^(1/dim), bounded to [hmin, hmax] h0 (LS-DYNA's HMIN/HMAX) [m]."""
    for i in prange(n_real):
        ratio = (rho0[i] / rho[i]) ** (1.0 / dim)
        out_h[i] = h0[i] * min(max(ratio, hmin), hmax)


@njit(cache=True, parallel=True)
def largest_speed(n_real, v):
    """max_i |v_i| [m/s] over the real particles (0 for none)."""
    dim = v.shape[1]
    chunk = (n_real + REDUCTION_CHUNKS - 1) // REDUCTION_CHUNKS
    speed2 = np.zeros(REDUCTION_CHUNKS)
    for b in prange(REDUCTION_CHUNKS):
        for i in range(b * chunk, min((b + 1) * chunk, n_real)):
            s2 = 0.0
            for d in range(dim):
                s2 += v[i, d] * v[i, d]
            speed2[b] = max(speed2[b], s2)
    return math.sqrt(speed2.max())


@njit(cache=True, parallel=True)
def cfl_time_step(n_real, h, c, smax, cfl):
    """dt = C_cfl min_i h_i / (c_i + smax) [s], eq. (19), smax [m/s] the largest speed (of
    all ranks' particles, when they are spread)."""
    chunk = (n_real + REDUCTION_CHUNKS - 1) // REDUCTION_CHUNKS
    dt_chunk = np.full(REDUCTION_CHUNKS, np.inf)
    for b in prange(REDUCTION_CHUNKS):
        for i in range(b * chunk, min((b + 1) * chunk, n_real)):
            dt_chunk[b] = min(dt_chunk[b], cfl * h[i] / (c[i] + smax))
    return dt_chunk.min()


@njit(cache=True)
def apply_prescribed_velocity(index, value, dt_kick, v, inout_dv_dt, inout_dv_dt_external):
    """Hold the particles `index` at velocity `value` (dim,) [m/s] (a support, e.g. a clamp).

    The support's force is the acceleration that brings v to `value` over the kick:
    dv_dt = (value - v)/dt_kick; the difference to the old dv_dt is added to the
    external part, so the leap-frog records the support's impulse and work.
    """
    dim = v.shape[1]
    for k in range(index.shape[0]):
        i = index[k]
        for d in range(dim):
            a_new = (value[d] - v[i, d]) / dt_kick
            inout_dv_dt_external[i, d] += a_new - inout_dv_dt[i, d]
            inout_dv_dt[i, d] = a_new


@njit(cache=True, parallel=True)
def compute_sound_speed(index, modulus, rho, out_c):
    """c = sqrt(M / rho) with M the P-wave (constrained) modulus K + 4G/3 [m/s]."""
    for k in prange(index.shape[0]):
        i = index[k]
        out_c[i] = math.sqrt(modulus / rho[i])


@njit(cache=True, parallel=True)
def max_displacement(x, x_ref, h, h_ref, support_ratio):
    """2 max |x - x_ref| + support_ratio max |h - h_ref| [m]: how far a pair can have
    closed in on the list's reach since the list was built."""
    n, dim = x.shape
    chunk = (n + REDUCTION_CHUNKS - 1) // REDUCTION_CHUNKS
    moved2 = np.zeros(REDUCTION_CHUNKS)
    grown = np.zeros(REDUCTION_CHUNKS)
    for b in prange(REDUCTION_CHUNKS):
        for i in range(b * chunk, min((b + 1) * chunk, n)):
            d2 = 0.0
            for a in range(dim):
                d2 += (x[i, a] - x_ref[i, a]) ** 2
            moved2[b] = max(moved2[b], d2)
            grown[b] = max(grown[b], abs(h[i] - h_ref[i]))
    return 2.0 * math.sqrt(moved2.max()) + support_ratio * grown.max()
