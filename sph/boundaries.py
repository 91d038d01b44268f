"""Boundaries of the SPH region (paper section 3.3).

- Mirror (ghost) particles (Libersky & Petschek, the paper's section 3.3): for each plane,
  every point (real or an earlier ghost, which gives the corner ghosts) within the kernel
  support of the plane is reflected across it. A ghost has the density, mass and smoothing
  length of its source, the reflected velocity Q v and stress Q s Q (Q = I - 2 n n^T) at a
  symmetry plane (free slip), or the velocity -v and the stress s at a no-slip wall (which
  then takes shear). The real particles then have a full support at the plane.
- A ghost's pressure is its source's plus the hydrostatic lift rho g . (x_ghost - x_source)
  (the wall pressure of Adami, Hu & Adams 2012, J. Comput. Phys. 231:7057, eq. 27, at a
  wall at rest). At a plane that gravity crosses, equilibrium needs d sigma_nn/dn = -rho g_n
  (sigma_nt vanishes on a symmetry plane); a plain mirror gives the stress an even, kinked
  profile instead, and the eq. (18) sum of the row next to the floor saw half the gradient:
  the bottom row of scenes/soil_column.toml started at -0.53 g. With the lift the ghosts
  carry the linear continuation of the geostatic stress, and that row starts as the
  interior does (docs/sph.md, section 3). The lift makes the pairs across a floor no
  longer mirror images, so the floor's booked work is no longer zero in sum; it falls at
  second order in dx (docs/sph.md, section 3). At a plane parallel to gravity the lift is
  zero.
- Lennard-Jones repulsion (Monaghan 1994): an acceleration along the wall normal
  a = D [(r0/r)^p1 - (r0/r)^p2] / r for r < r0, stopping particles that approach a wall.
Both are walls at rest; their forces on the particles are external and recorded as such.
"""
import numpy as np
from numba import njit, prange

SLIP = 0
NO_SLIP = 1


@njit(cache=True)
def build_mirror_ghosts(n_real, reach, plane_point, plane_normal, plane_kind,
                        out_x, out_source, out_reflection, out_offset, out_velocity_map,
                        out_stress_map):
    """Create the ghosts of all planes; returns their number (or -needed if out_* is short).

    reach [m]: points closer to a plane than this are mirrored (the largest pair support);
    out_x (cap, dim) holds the real positions in slots 0..n_real-1; plane_point, plane_normal
    (planes, dim) with unit normals pointing into the particles; plane_kind (planes,)
    SLIP/NO_SLIP. out_x receives the ghost positions from slot n_real on;
    out_source (cap_g,) the real source; out_reflection, out_velocity_map (cap_g, 3, 3)
    the composed reflection Q and velocity map of each ghost, out_offset (cap_g, 3) its
    translation: x_ghost = Q x_source + offset; out_stress_map (cap_g, 3, 3) S with
    s_ghost = S s S^T: Q for a symmetry plane (its shear stress flips sign and the pairs
    across the plane pass no shear: free slip), I for a no-slip wall (the stress is even
    across it, so the wall takes shear; measured in the column collapse: with Q there the
    wall let the whole column slump).
    """
    dim = out_x.shape[1]
    cap_g = min(out_source.shape[0], out_x.shape[0] - n_real)
    count = 0
    needed = 0
    for k in range(plane_point.shape[0]):
        n_before = n_real + count
        for i in range(n_before):
            src = i if i < n_real else out_source[i - n_real]
            dist = 0.0
            for d in range(dim):
                dist += (out_x[i, d] - plane_point[k, d]) * plane_normal[k, d]
            if dist < 0.0 or dist >= reach:
                continue
            needed += 1
            if count >= cap_g:
                continue
            g = n_real + count
            for d in range(dim):
                out_x[g, d] = out_x[i, d] - 2.0 * dist * plane_normal[k, d]
            q = np.eye(3)
            for a in range(dim):
                for b in range(dim):
                    q[a, b] -= 2.0 * plane_normal[k, a] * plane_normal[k, b]
            vm = q.copy() if plane_kind[k] == SLIP else -np.eye(3)
            sm = q.copy() if plane_kind[k] == SLIP else np.eye(3)
            shift = np.zeros(3)
            pn = 0.0
            for d in range(dim):
                pn += plane_point[k, d] * plane_normal[k, d]
            for d in range(dim):
                shift[d] = 2.0 * pn * plane_normal[k, d]
            if i < n_real:
                out_reflection[count] = q
                out_velocity_map[count] = vm
                out_stress_map[count] = sm
                out_offset[count] = shift
            else:
                out_reflection[count] = q @ out_reflection[i - n_real]
                out_velocity_map[count] = vm @ out_velocity_map[i - n_real]
                out_stress_map[count] = sm @ out_stress_map[i - n_real]
                out_offset[count] = q @ out_offset[i - n_real] + shift
            out_source[count] = src
            count += 1
    if needed > cap_g:
        return -needed
    return count


@njit(cache=True, parallel=True)
def move_mirror_ghosts(n_real, n_ghost, source, reflection, offset, inout_x):
    """x_ghost = Q x_source + offset: the ghosts follow their sources between rebuilds."""
    dim = inout_x.shape[1]
    for g in prange(n_ghost):
        i = source[g]
        for a in range(dim):
            acc = offset[g, a]
            for b in range(dim):
                acc += reflection[g, a, b] * inout_x[i, b]
            inout_x[n_real + g, a] = acc


@njit(cache=True, parallel=True)
def refresh_mirror_ghosts(n_real, n_ghost, source, stress_map, velocity_map, x, gravity,
                          inout_v, inout_m, inout_rho, inout_h, inout_p, inout_s, inout_c,
                          inout_w):
    """Copy the fields of each ghost's source into the ghost (mirrored where a tensor or
    vector), the pressure with its hydrostatic increment rho_source g . (x_ghost - x_source).
    x (n_total, dim) [m] the positions, ghosts included; gravity (3,) [m/s^2]. All arrays are
    the ghost-carrying (n_total, ...) ones; ghosts at n_real.."""
    dim = inout_v.shape[1]
    for g in prange(n_ghost):
        i = source[g]
        t = n_real + g
        inout_m[t] = inout_m[i]
        inout_rho[t] = inout_rho[i]
        inout_h[t] = inout_h[i]
        lift = 0.0
        for d in range(dim):
            lift += gravity[d] * (x[t, d] - x[i, d])
        inout_p[t] = inout_p[i] + inout_rho[i] * lift
        inout_c[t] = inout_c[i]
        inout_w[t] = inout_w[i]
        for a in range(dim):
            acc = 0.0
            for b in range(dim):
                acc += velocity_map[g, a, b] * inout_v[i, b]
            inout_v[t, a] = acc
        q = stress_map[g]
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for k in range(3):
                    for m in range(3):
                        acc += q[a, k] * inout_s[i, k, m] * q[b, m]
                inout_s[t, a, b] = acc


@njit(cache=True, parallel=True)
def mirror_vector_to_ghosts(n_real, n_ghost, source, velocity_map, inout_vec):
    """inout_vec[ghost] = velocity_map . inout_vec[source] (for the predicted velocity)."""
    dim = inout_vec.shape[1]
    for g in prange(n_ghost):
        i = source[g]
        for a in range(dim):
            acc = 0.0
            for b in range(dim):
                acc += velocity_map[g, a, b] * inout_vec[i, b]
            inout_vec[n_real + g, a] = acc


@njit(cache=True, parallel=True)
def add_lennard_jones_wall_acceleration(x, n_real, plane_point, plane_normal, r0, strength,
                                        p1, p2, inout_dv_dt, inout_dv_dt_external):
    """Add a = D [(r0/r)^p1 - (r0/r)^p2] / r n for each wall within r < r0 (Monaghan 1994).

    x (n, dim) [m]; r0 [m]; strength D [m^2/s^2]; both out arrays (n_real, dim)
    incremented [m/s^2]. Particles behind a wall (r <= 0) get the force at r = r0/100.
    """
    dim = x.shape[1]
    for i in prange(n_real):
        for k in range(plane_point.shape[0]):
            r = 0.0
            for d in range(dim):
                r += (x[i, d] - plane_point[k, d]) * plane_normal[k, d]
            if r >= r0:
                continue
            r = max(r, 0.01 * r0)
            f = strength * ((r0 / r) ** p1 - (r0 / r) ** p2) / r
            for d in range(dim):
                inout_dv_dt[i, d] += f * plane_normal[k, d]
                inout_dv_dt_external[i, d] += f * plane_normal[k, d]
