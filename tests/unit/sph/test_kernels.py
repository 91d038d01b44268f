"""Kernels: normalisation (paper eq. 2), compact support (eq. 4), and the SPH
interpolation of linear fields and their constant gradients on a lattice (consistency)."""
import math

import numpy as np
import pytest
from numba import njit

from sph.kernels import (CUBIC_SPLINE, GAUSSIAN, SUPPORT_RATIO, WENDLAND_C2, kernel_derivative,
                         kernel_gradient_factor, kernel_value)

KERNELS = [CUBIC_SPLINE, GAUSSIAN, WENDLAND_C2]


@njit
def _values(kernel, dim, r, h):
    out = np.empty((2, r.size))
    for k in range(r.size):
        out[0, k] = kernel_value(kernel, dim, r[k], h)
        out[1, k] = kernel_derivative(kernel, dim, r[k], h)
    return out


def _lattice(dim, dx, half_width):
    axis = np.arange(-half_width, half_width + 1) * dx
    grid = np.meshgrid(*([axis] * dim), indexing="ij")
    return np.stack([g.ravel() for g in grid], axis=1)


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_kernel_integrates_to_one(kernel, dim):
    """Normalisation, paper eq. (2): int W dV = 1 (radial quadrature, analytic measure)."""
    h = 0.7
    r = np.linspace(0.0, SUPPORT_RATIO[kernel] * h, 200001)
    w = _values(kernel, dim, r, h)[0]
    measure = {1: 2.0, 2: 2 * math.pi * r, 3: 4 * math.pi * r ** 2}[dim]
    integral = np.trapz(w * measure, r)
    tol = 5e-4 if kernel == GAUSSIAN else 1e-8   # Gaussian truncated at 3h
    assert abs(integral - 1.0) < tol


@pytest.mark.parametrize("kernel", KERNELS)
def test_derivative_matches_finite_difference_and_support(kernel):
    """dW/dr is the derivative of W (central differences), and W = 0 beyond kappa h, eq. (4)."""
    h = 0.3
    r = np.linspace(0.01, SUPPORT_RATIO[kernel] * h * 0.999, 400)
    for dim in (1, 2, 3):
        w, dw = _values(kernel, dim, r, h)
        eps = 1e-6
        fd = (_values(kernel, dim, r + eps, h)[0] - _values(kernel, dim, r - eps, h)[0]) / (2 * eps)
        assert np.allclose(dw, fd, rtol=1e-5, atol=1e-6 * np.abs(dw).max())
        beyond = _values(kernel, dim, np.array([SUPPORT_RATIO[kernel] * h * 1.0001, 5 * h]), h)
        assert np.all(beyond == 0.0)


@njit
def _gradient_factors(kernel, dim, r, h):
    out = np.empty(r.size)
    for k in range(r.size):
        out[k] = kernel_gradient_factor(kernel, dim, r[k] * r[k], 1.0 / h)
    return out


@pytest.mark.parametrize("kernel", KERNELS)
def test_gradient_factor_is_the_radial_derivative_over_r(kernel):
    """The pair sweeps' form, F(r^2, 1/h) = (dW/dr)/r, equals kernel_derivative / r to
    round-off inside the support (across the cubic spline's q = 1 seam too), is finite at
    r = 0 and is 0 beyond kappa h, eq. (4)."""
    h = 0.3
    kappa = SUPPORT_RATIO[kernel]
    r = np.concatenate([np.linspace(1e-3, kappa * h * 0.9999, 997), [h * (1 - 1e-12), h]])
    for dim in (1, 2, 3):
        expected = _values(kernel, dim, r, h)[1] / r
        got = _gradient_factors(kernel, dim, r, h)
        assert np.allclose(got, expected, rtol=1e-12, atol=1e-13 * np.abs(expected).max())
        assert np.all(np.isfinite(_gradient_factors(kernel, dim, np.array([0.0]), h)))
        beyond = _gradient_factors(kernel, dim, np.array([kappa * h * 1.0001, 5 * h]), h)
        assert np.all(beyond == 0.0)


# Lattice consistency depends on h/dx. Measured max |B - I| (B = sum V x_ji (x) grad W):
# cubic spline 1e-2 at h/dx = 1.2-1.3 but 1e-3 (2-D), 5e-5 (3-D), exact (1-D) at 2.0;
# Wendland C2 4e-5 at 2.5 (1-3e-2 at 1.2); Gaussian (support 3.5 h) 3e-4 at 1.1, 2e-4 at 1.3.
LATTICE_RATIO = {CUBIC_SPLINE: 2.0, GAUSSIAN: 1.3, WENDLAND_C2: 2.5}


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_lattice_reproduces_linear_field_and_gradient(kernel, dim):
    """Consistency on a lattice: sum_j V_j f_j W_ij = f_i and sum_j V_j (f_j - f_i) grad W_ij
    = grad f for a linear f, to 1e-3 at an interior particle (h/dx of LATTICE_RATIO)."""
    dx = 0.1
    h = LATTICE_RATIO[kernel] * dx
    half = int(math.ceil(SUPPORT_RATIO[kernel] * h / dx)) + 1
    x = _lattice(dim, dx, half) + 0.0123   # interior point at the lattice centre, offset origin
    centre = x[len(x) // 2]
    grad = np.array([1.5, -0.7, 0.4][:dim])
    f = 2.0 + x @ grad
    xij = centre - x
    r = np.linalg.norm(xij, axis=1)
    w, dw = _values(kernel, dim, r, h)
    vol = dx ** dim
    interp = np.sum(vol * f * w)
    assert abs(interp - (2.0 + centre @ grad)) < 1e-3 * abs(2.0 + centre @ grad)
    mask = r > 0
    g = (dw[mask] / r[mask])[:, None] * xij[mask]
    grad_est = np.sum(vol * (f[mask] - (2.0 + centre @ grad))[:, None] * g, axis=0)
    assert np.allclose(grad_est, grad, rtol=1e-3, atol=1e-3 * np.abs(grad).max())
    assert abs(np.sum(vol * w) - 1.0) < 1e-3   # Shepard sum
