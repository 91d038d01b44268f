"""numba kernels of the explicit far-field step (plain arrays, no allocation).

Central differences with lumped mass M (diagonal), stiffness K and Lysmer-Kuhlemeyer
dashpots C (a dim x dim block per boundary node). With h = (dt_prev + dt) / 2 the step from
(u^n, v^{n-1/2}) is

    M (v^{n+1/2} - v^{n-1/2}) / h = f_c + f_ext^n - K u^n - C (v^{n+1/2} + v^{n-1/2}) / 2,
    u^{n+1} = u^n + dt v^{n+1/2},

the dashpot term being centred at t^n (trapezoidal, unconditionally stable for the damper).
Constrained components (rollers, clamps) have zero inverse mass and keep v = 0.

Energies (exact balance for constant dt, Hughes 1987 sec. 9.1):
    E^{n+1/2} = 1/2 v^{n+1/2} M v^{n+1/2} + 1/2 w^{n+1} . K w^n,   w = u - u_ref,
    E^{n+1/2} - E^{n-1/2} = h vbar . f_ext^n - h vbar C vbar,  vbar = (v^{n+1/2} + v^{n-1/2}) / 2.

Rayleigh damping C_R = a0 M + a1 K (the ``*_damped`` kernels; the others are the undamped
step, unchanged): the mass part is centred like the dashpots, the stiffness part lagged,

    M (v^{n+1/2} - v^{n-1/2}) / h = ... - a0 M vbar - a1 K v^{n-1/2},
    K v^{n-1/2} = (K u^n - K u^{n-1}) / dt_prev   (no extra mat-vec),

and the work of these forces, h vbar . (a0 M vbar + a1 K v^{n-1/2}), is the damped energy:
E^{n+1/2} - E^{n-1/2} = h vbar . f_ext^n - h vbar C vbar - that work (docs/far_field.md).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def _solve_small_spd(a, b):
    """b <- a^-1 b for a small SPD a (d, d), Gaussian elimination without pivoting; a is
    overwritten by its factor."""
    d = a.shape[0]
    for p in range(d):
        piv = a[p, p]
        for q in range(p + 1, d):
            fct = a[q, p] / piv
            for c in range(p, d):
                a[q, c] -= fct * a[p, c]
            b[q] -= fct * b[p]
    for p in range(d - 1, -1, -1):
        s = b[p]
        for c in range(p + 1, d):
            s -= a[p, c] * b[c]
        b[p] = s / a[p, p]


@njit(cache=True)
def advance_dashpot_nodes(h, nodes, c_blocks, free, mass, v, ku, f_const, f_ext,
                          work_a, work_b, out_sums):
    """Update v at dashpot nodes: (M/h + C/2) v+ = (M/h - C/2) v- + f_c + f_ext - K u.

    h [s]; nodes (k,) local node ids; c_blocks (k, d, d) dashpot matrices [N s/m];
    free (k, d) 1.0 for a free component, 0.0 for a constrained one; mass (k,) [kg];
    v (n*d,) [m/s] overwritten at these nodes; ku, f_const, f_ext (n*d,) [N];
    work_a (d, d), work_b (d,) scratch; out_sums (4,): [2] += absorbed energy h vbar C vbar [J],
    [3] += external work h vbar . f_ext [J].
    """
    d = c_blocks.shape[1]
    absorbed = 0.0
    work = 0.0
    for k in range(nodes.shape[0]):
        base = nodes[k] * d
        mh = mass[k] / h
        for a in range(d):
            if free[k, a] == 0.0:
                for b in range(d):
                    work_a[a, b] = 0.0
                work_a[a, a] = 1.0
                work_b[a] = 0.0
                continue
            r = f_const[base + a] + f_ext[base + a] - ku[base + a] + mh * v[base + a]
            for b in range(d):
                r -= 0.5 * c_blocks[k, a, b] * v[base + b] * free[k, b]
                work_a[a, b] = 0.5 * c_blocks[k, a, b] * free[k, b]
            work_a[a, a] += mh
            work_b[a] = r
        _solve_small_spd(work_a, work_b)  # M/h + C/2 is SPD (C >= 0)
        # work_b = v+ ; energy terms with vbar = (v- + v+)/2
        for a in range(d):
            vbar_a = 0.5 * (v[base + a] + work_b[a])
            cv = 0.0
            for b in range(d):
                cv += c_blocks[k, a, b] * free[k, b] * 0.5 * (v[base + b] + work_b[b])
            absorbed += h * vbar_a * cv * free[k, a]
            work += h * vbar_a * f_ext[base + a]
        for a in range(d):
            v[base + a] = work_b[a]
    out_sums[2] += absorbed
    out_sums[3] += work


@njit(cache=True)
def advance_free_dofs(h, dt, inv_m, mass, u, v, ku, ku_ref, u_ref, f_const, f_ext, out_sums):
    """Velocity update at dofs with inv_m > 0, then u += dt v, energy sums, f_ext cleared.

    h, dt [s]; inv_m (n,) 1/m [1/kg], 0 for constrained and dashpot dofs; mass (n,) [kg];
    u (n,) [m] and v (n,) [m/s] overwritten; ku = K u^n, ku_ref = K u_ref, f_const, f_ext (n,)
    [N]; u_ref (n,) [m]. out_sums (4,) overwritten at [0] kinetic 1/2 m v+^2 and [1] strain
    1/2 (u^{n+1} - u_ref)(K u^n - K u_ref), incremented at [3] by the work h vbar f_ext [J].
    Owned dofs only (n = owned count times block size).
    """
    ke = 0.0
    se = 0.0
    work = 0.0
    for i in range(u.shape[0]):
        if inv_m[i] > 0.0:
            v_old = v[i]
            v[i] = v_old + h * inv_m[i] * (f_const[i] + f_ext[i] - ku[i])
            work += h * 0.5 * (v_old + v[i]) * f_ext[i]
        u[i] += dt * v[i]
        ke += 0.5 * mass[i] * v[i] * v[i]
        se += 0.5 * (u[i] - u_ref[i]) * (ku[i] - ku_ref[i])
        f_ext[i] = 0.0
    out_sums[0] = ke
    out_sums[1] = se
    out_sums[3] += work


@njit(cache=True)
def compute_stiffness_rate(ku, dt_prev, out_ku_prev, out_kv):
    """K v^{n-1/2} = (K u^n - K u^{n-1}) / dt_prev, from the mat-vec the step does anyway.

    ku (n,) = K u^n [N]; dt_prev [s] > 0; out_ku_prev (n,) K u^{n-1} on entry, overwritten
    by K u^n; out_kv (n,) overwritten [N/s]. u^n - u^{n-1} = dt_prev v^{n-1/2} is the
    update of the last step, so this is K v^{n-1/2} up to the rounding of u (relative
    error ~ eps |u| / (dt |v|), 1e-10 for a 5 mm preload settlement moved by 10 nm a step).
    """
    for i in range(ku.shape[0]):
        out_kv[i] = (ku[i] - out_ku_prev[i]) / dt_prev
        out_ku_prev[i] = ku[i]


@njit(cache=True)
def advance_dashpot_nodes_damped(h, a0, a1, nodes, c_blocks, free, mass, v, ku, kv, f_const,
                                 f_ext, work_a, work_b, out_sums):
    """advance_dashpot_nodes with Rayleigh damping: (M/h + C/2 + a0 M/2) v+ =
    (M/h - C/2 - a0 M/2) v- + f_c + f_ext - K u - a1 K v-.

    As advance_dashpot_nodes, and a0 [1/s], a1 [s], kv (n*d,) = K v^{n-1/2} [N/s];
    out_sums (5,): [4] += damped energy h vbar . (a0 M vbar + a1 K v-) [J] (free components).
    """
    d = c_blocks.shape[1]
    absorbed = 0.0
    work = 0.0
    damped = 0.0
    for k in range(nodes.shape[0]):
        base = nodes[k] * d
        mh = mass[k] / h
        ma = 0.5 * a0 * mass[k]
        for a in range(d):
            if free[k, a] == 0.0:
                for b in range(d):
                    work_a[a, b] = 0.0
                work_a[a, a] = 1.0
                work_b[a] = 0.0
                continue
            r = (f_const[base + a] + f_ext[base + a] - ku[base + a] - a1 * kv[base + a]
                 + (mh - ma) * v[base + a])
            for b in range(d):
                r -= 0.5 * c_blocks[k, a, b] * v[base + b] * free[k, b]
                work_a[a, b] = 0.5 * c_blocks[k, a, b] * free[k, b]
            work_a[a, a] += mh + ma
            work_b[a] = r
        _solve_small_spd(work_a, work_b)  # M/h + C/2 + a0 M/2 is SPD
        for a in range(d):
            vbar_a = 0.5 * (v[base + a] + work_b[a])
            cv = 0.0
            for b in range(d):
                cv += c_blocks[k, a, b] * free[k, b] * 0.5 * (v[base + b] + work_b[b])
            absorbed += h * vbar_a * cv * free[k, a]
            damped += h * vbar_a * (2.0 * ma * vbar_a + a1 * kv[base + a]) * free[k, a]
            work += h * vbar_a * f_ext[base + a]
        for a in range(d):
            v[base + a] = work_b[a]
    out_sums[2] += absorbed
    out_sums[3] += work
    out_sums[4] += damped


@njit(cache=True)
def advance_free_dofs_damped(h, dt, a0, a1, inv_m, mass, u, v, ku, kv, ku_ref, u_ref, f_const,
                             f_ext, out_sums):
    """advance_free_dofs with Rayleigh damping: at dofs with inv_m > 0,
    (1 + h a0 / 2) v+ = (1 - h a0 / 2) v- + h inv_m (f_c + f_ext - K u - a1 K v-).

    As advance_free_dofs, and a0 [1/s], a1 [s], kv (n,) = K v^{n-1/2} [N/s];
    out_sums (5,): [4] += damped energy h vbar (a0 m vbar + a1 K v-) [J]. Held, dashpot and
    massless dofs (inv_m = 0) get no damping force here, so none is counted.
    """
    ke = 0.0
    se = 0.0
    work = 0.0
    damped = 0.0
    c = 0.5 * h * a0
    for i in range(u.shape[0]):
        if inv_m[i] > 0.0:
            v_old = v[i]
            v[i] = ((1.0 - c) * v_old
                    + h * inv_m[i] * (f_const[i] + f_ext[i] - ku[i] - a1 * kv[i])) / (1.0 + c)
            vbar = 0.5 * (v_old + v[i])
            work += h * vbar * f_ext[i]
            damped += h * vbar * (a0 * mass[i] * vbar + a1 * kv[i])
        u[i] += dt * v[i]
        ke += 0.5 * mass[i] * v[i] * v[i]
        se += 0.5 * (u[i] - u_ref[i]) * (ku[i] - ku_ref[i])
        f_ext[i] = 0.0
    out_sums[0] = ke
    out_sums[1] = se
    out_sums[3] += work
    out_sums[4] += damped


@njit(cache=True)
def add_nodal_forces(nodes, forces, dim, out_f):
    """out_f[nodes[k]*dim + a] += forces[k, a]; nodes (k,) local node ids, forces (k, dim) [N]."""
    for k in range(nodes.shape[0]):
        base = nodes[k] * dim
        for a in range(dim):
            out_f[base + a] += forces[k, a]


@njit(cache=True)
def gather_nodal(values, nodes, dim, out):
    """out[k, a] = values[nodes[k]*dim + a] (overwritten); values flat blocked array."""
    for k in range(nodes.shape[0]):
        base = nodes[k] * dim
        for a in range(dim):
            out[k, a] = values[base + a]


@njit(cache=True)
def interpolate_points(values, dim, nodes, weights, out):
    """out[p, a] = sum_j weights[p, j] values[nodes[p, j]*dim + a] (P1 point evaluation)."""
    for p in range(nodes.shape[0]):
        for a in range(dim):
            s = 0.0
            for j in range(nodes.shape[1]):
                s += weights[p, j] * values[nodes[p, j] * dim + a]
            out[p, a] = s
