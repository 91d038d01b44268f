"""The kernel-corrected momentum equation (sph/corrected_momentum.py, Bonet & Lok 1999)."""
import numpy as np
import pytest

from coupling.scene import SceneError
from sph.corrected_momentum import CorrectedMomentum
from sph.stages import (KernelGradientCorrection, MirrorGhosts, MomentumAndEnergy,
                        NeighbourSearch, RefreshGhosts, VelocityGradient)
from tests.helpers import simulation


def _scene(dim, boundaries=()):
    lo, hi = [0.0] * dim, [0.08] * (dim - 1) + [0.05]
    return {
        "dimension": dim, "run": {"end_time": 1.0},
        "sph": {"spacing": 0.01, "smoothing_ratio": 1.3, "kernel_correction": True,
                "momentum_correction": True, "artificial_viscosity": {"alpha": 0.0, "beta": 0.0}},
        "materials": {"m": {"model": "elastic", "density": 1000.0, "youngs_modulus": 1e6,
                            "poisson_ratio": 0.3}},
        "bodies": [{"material": "m", "shape": "box", "min": lo, "max": hi}],
        "boundaries": list(boundaries),
    }


def _rates(sim, seed=0):
    """Random velocity and stress on the block, then the state and rate stages once; returns
    (v, a, de/dt, volume, sigma, corrected L) of the real particles."""
    ps, ctx = sim.particles, sim.ctx
    n, dim = ps.n_real, ps.dim
    rng = np.random.default_rng(seed)
    ps.x[:n] += rng.uniform(-0.1, 0.1, (n, dim)) * sim.scene.sph.spacing   # no lattice symmetry
    ps.v[:n] = rng.normal(size=(n, dim))
    sym = rng.normal(size=(n, 3, 3)) * 1e3
    ps.s[:n] = 0.5 * (sym + sym.transpose(0, 2, 1))
    ps.p[:n] = rng.normal(size=n) * 1e3
    if dim == 2:
        ps.s[:n, 2, :2] = ps.s[:n, :2, 2] = 0.0
    for st in sim.plan.find((MirrorGhosts, NeighbourSearch, VelocityGradient,
                             KernelGradientCorrection, RefreshGhosts)):
        st(ctx)
    ps.v_pred[: ps.n_total] = ps.v[: ps.n_total]
    for st in sim.plan.find((MomentumAndEnergy, CorrectedMomentum)):
        st(ctx)
    sigma = ps.s[:n].copy()
    sigma[:, range(3), range(3)] -= ps.p[:n, None]
    return (ps.v[:n].copy(), ps.dv_dt[:n].copy(), ps.de_dt[:n].copy(), ps.m[:n] / ps.rho[:n],
            sigma, ps.velocity_gradient[:n].copy())


@pytest.mark.parametrize("dim", [2, 3])
def test_force_is_the_transpose_of_the_corrected_velocity_gradient(dim):
    """Variational consistency (Bonet & Lok 1999, their eq. for the corrected momentum): at one
    density the work rate of the forces, sum m v . dv/dt, equals minus the stress power of the
    corrected gradient, -sum V sigma : L, to round-off; the uncorrected momentum sum misses it
    by the surface particles' share. Momentum and total energy stay exact."""
    sim = simulation(_scene(dim))
    v, a, de, vol, sigma, L = _rates(sim)
    m = sim.particles.m[: sim.particles.n_real]
    work = np.sum(m[:, None] * v * a)
    power = np.sum(vol[:, None, None] * sigma[:, :dim, :dim] * L[:, :dim, :dim])
    assert abs(work + power) < 1e-12 * np.sum(np.abs(vol[:, None, None] * sigma[:, :dim, :dim]
                                                     * L[:, :dim, :dim]))
    scale = np.sum(m[:, None] * np.abs(a))
    assert np.abs(np.sum(m[:, None] * a, axis=0)).max() < 1e-13 * scale
    assert abs(np.sum(m * (np.sum(v * a, axis=1) + de))) < 1e-12 * np.sum(m * np.abs(de))

    plain = simulation({**_scene(dim), "sph": {**_scene(dim)["sph"], "momentum_correction": False}})
    v, a, _, vol, sigma, L = _rates(plain)
    work = np.sum(m[:, None] * v * a)
    power = np.sum(vol[:, None, None] * sigma[:, :dim, :dim] * L[:, :dim, :dim])
    assert abs(work + power) > 1e-2 * abs(power)


def test_ghosts_of_a_symmetry_plane_act_as_the_mirrored_block():
    """A block on a symmetry plane (ghosts with B = R B_source R^T) gets the forces of the block
    doubled by its mirror image with mirrored velocity and stress."""
    half = simulation(_scene(2, [{"kind": "symmetry", "point": [0.0, 0.0], "normal": [1.0, 0.0]}]))
    whole = _scene(2)
    whole["bodies"][0]["min"] = [-0.08, 0.0]
    full = simulation(whole)
    ph, pf = half.particles, full.particles
    rng = np.random.default_rng(3)
    nh = ph.n_real
    mirror = np.diag([-1.0, 1.0, 1.0])
    # match the half's particles to the whole block's right half and the left half to their images
    right = np.flatnonzero(pf.x[: pf.n_real, 0] > 0)
    order = np.lexsort((pf.x[right, 1], pf.x[right, 0]))
    right = right[order]
    order_h = np.lexsort((ph.x[:nh, 1], ph.x[:nh, 0]))
    assert np.allclose(pf.x[right], ph.x[order_h])
    left = np.array([np.flatnonzero(np.all(np.isclose(pf.x[: pf.n_real], p * [-1, 1]), axis=1))[0]
                     for p in pf.x[right]])
    dxy = rng.uniform(-0.1, 0.1, (nh, 2)) * 0.01
    dxy[:, 0] = np.abs(dxy[:, 0])            # stay on the real side of the plane
    v = rng.normal(size=(nh, 2))
    sym = rng.normal(size=(nh, 3, 3)) * 1e3
    s = 0.5 * (sym + sym.transpose(0, 2, 1))
    s[:, 2, :2] = s[:, :2, 2] = 0.0
    p = rng.normal(size=nh) * 1e3
    for ps, idx, sign in ((ph, order_h, None), (pf, right, None), (pf, left, mirror)):
        refl = np.eye(3) if sign is None else sign
        ps.x[idx] += dxy @ refl[:2, :2]
        ps.v[idx] = v @ refl[:2, :2]
        ps.s[idx] = refl @ s @ refl
        ps.p[idx] = p
    out = []
    for sim in (half, full):
        ps, ctx = sim.particles, sim.ctx
        for st in sim.plan.stages:
            if st.phase in ("neighbours", "state") and st.name not in (
                    "DensityUpdate", "ElasticStress", "VerletSkin"):
                st(ctx)
        ps.v_pred[: ps.n_total] = ps.v[: ps.n_total]
        sim.plan.first(MomentumAndEnergy)(ctx)
        sim.plan.first(CorrectedMomentum)(ctx)
        out.append(ps.dv_dt.copy())
    assert np.allclose(out[0][order_h], out[1][right], rtol=0, atol=1e-10 * np.abs(out[1]).max())


@pytest.mark.parametrize("kind", ["symmetry", "no_slip"])
def test_ghost_pairs_are_booked_as_the_walls_work(kind):
    """Energy bookkeeping with walls: sum m (v . dv/dt + de/dt) over the real particles equals
    sum m mirror_power (the ghost pairs' work, sph.rates) to round-off, with the correction's
    ghost pairs included, and dv_dt_mirror holds exactly the ghost pairs' force (with the
    ghosts' mass set to zero, dv_dt loses dv_dt_mirror). A symmetry plane's ghost pairs bring in
    nothing in sum (the mirrored system conserves energy); a no-slip wall's do."""
    sim = simulation(_scene(2, [{"kind": kind, "point": [0.0, 0.0], "normal": [1.0, 0.0]},
                                {"kind": kind, "point": [0.0, 0.0], "normal": [0.0, 1.0]}]))
    v, a, de, _, _, _ = _rates(sim, seed=5)
    ps = sim.particles
    n = ps.n_real
    m = ps.m[:n]
    power = np.sum(m * ps.mirror_power[:n])
    scale = np.sum(m * np.abs(de))
    assert (abs(power) < 1e-12 * scale) if kind == "symmetry" else (abs(power) > 1e-3 * scale)
    balance = np.sum(m * (np.sum(v * a, axis=1) + de)) - power
    assert abs(balance) < 1e-12 * scale
    with_ghosts, mirror = a.copy(), ps.dv_dt_mirror[:n].copy()
    ps.m[n: ps.n_total] = 0.0
    for st in sim.plan.stages:
        if st.name in ("MomentumAndEnergy", "CorrectedMomentum"):
            st(sim.ctx)
    assert np.abs(mirror).max() > 0
    assert np.allclose(with_ghosts - mirror, ps.dv_dt[:n], rtol=0,
                       atol=1e-12 * np.abs(with_ghosts).max())


def test_momentum_correction_needs_the_gradient_correction():
    raw = _scene(2)
    raw["sph"]["kernel_correction"] = False
    with pytest.raises(SceneError, match="sph.momentum_correction"):
        simulation(raw)
