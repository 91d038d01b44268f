"""The unit-stress force's sensitivity to the stress weights and the lattice traction factor
(sph/stress_weights.py), against eq. (18) as the momentum sweep evaluates it."""
import numpy as np
import pytest
from scipy import sparse

from coupling.calibration import build_neighbours
from sph.kernels import CUBIC_SPLINE, KERNEL_IDS
from sph.stages import MomentumAndEnergy
from sph.stress_weights import compute_stress_weight_sensitivity, lattice_traction_factor
from tests.helpers import simulation


def _block(dim, spacing=0.02, side=0.3, kernel="cubic_spline", smoothing_ratio=1.2):
    """An elastic block on symmetry planes x = 0 and y = 0 (mirror ghosts), free elsewhere."""
    return {
        "dimension": dim, "run": {"end_time": 1.0},
        "sph": {"spacing": spacing, "kernel": kernel, "smoothing_ratio": smoothing_ratio},
        "materials": {"m": {"model": "elastic", "density": 1000.0, "youngs_modulus": 1e6,
                            "poisson_ratio": 0.3}},
        "bodies": [{"material": "m", "shape": "box", "min": [0.0] * dim,
                    "max": [side] * (dim - 1) + [0.8 * side]}],
        "boundaries": [{"kind": "symmetry", "point": [0.0] * dim, "normal": list(n)}
                       for n in np.eye(dim)[:2]],
    }


@pytest.mark.parametrize("dim,kernel", [(2, "cubic_spline"), (2, "wendland_c2"),
                                        (3, "cubic_spline")])
def test_sensitivity_times_the_weights_is_the_unit_stress_force(dim, kernel):
    """dG/dw @ w = m dv/dt of the momentum sweep for sigma = I (p = -1, s = 0) at rest, with
    random weights (a ghost takes its source's) and densities: eq. (18) is linear in w."""
    sim = simulation(_block(dim, spacing=0.02 if dim == 2 else 0.05, kernel=kernel))
    ps, ctx = sim.particles, sim.ctx
    n = ps.n_real
    rng = np.random.default_rng(1)
    ps.x[:n] += rng.uniform(-0.1, 0.1, (n, dim)) * sim.scene.sph.spacing
    ps.x[:n] = np.abs(ps.x[:n])                      # stay on the real side of the planes
    ps.stress_weight[:n] = rng.uniform(0.3, 1.2, n)
    ps.rho[:n] *= rng.uniform(0.95, 1.05, n)
    ps.p[:n] = -1.0
    ps.s[:n] = 0.0
    ps.v[:n] = 0.0
    build_neighbours(sim.ctx, sim.plan.stages)
    assert ps.n_ghost > 0
    ps.v_pred[:] = 0.0
    sim.plan.first(MomentumAndEnergy)(ctx)
    G = ps.m[:n, None] * ps.dv_dt[:n, :dim]

    nt = ps.n_total
    cap = 2 * dim * int(ps.nbr_start[n])
    rows, cols, vals = np.zeros(cap, np.int64), np.zeros(cap, np.int64), np.zeros(cap)
    cnt = compute_stress_weight_sensitivity(KERNEL_IDS[kernel], ps.x[:nt], ps.m[:nt],
                                            ps.rho[:nt], ps.h[:nt], ps.nbr_start, ps.nbr_index,
                                            n, ps.ghost_source, rows, cols, vals)
    assert 0 < cnt <= cap and cnt % (2 * dim) == 0
    assert cols[:cnt].max() < n
    dG = sparse.csr_matrix((vals[:cnt], (rows[:cnt], cols[:cnt])), shape=(n * dim, n))
    w = ps.stress_weight[:n]
    scale = np.abs(dG) @ np.abs(w)
    assert np.abs(G).max() > 1e-3 * scale.max()
    assert np.allclose(dG @ w, G.ravel(), rtol=0, atol=1e-13 * scale.max())


def test_lattice_traction_factor_of_the_cubic_spline_at_1_2_dx():
    """b = tr(B)/dim of a 2-D square lattice is 0.9908 for the cubic spline at h = 1.2 dx (1
    would be an exact lattice sum), a figure of h/dx alone: the same at half the spacing."""
    b = []
    for spacing, side in ((0.02, 0.4), (0.01, 0.2)):
        sim = simulation(_block(2, spacing=spacing, side=side))
        build_neighbours(sim.ctx, sim.plan.stages)
        b.append(lattice_traction_factor(CUBIC_SPLINE, sim.particles))
    assert b[0] == pytest.approx(0.9908, abs=5e-5)
    assert b[1] == pytest.approx(b[0], rel=1e-12)
