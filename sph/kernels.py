"""Smoothing kernels W(r, h) and their radial derivative dW/dr, in 1, 2 and 3 dimensions.

- Cubic B-spline of Monaghan & Lattanzio (1985), paper eq. (6): support 2h,
  C = 2/3, 10/(7 pi), 1/pi for d = 1, 2, 3.
- Gaussian, paper eq. (5): W = exp(-q^2) / (pi^(d/2) h^d), truncated at q = 3.5 (the mass
  beyond is 2e-5 in 3-D; at q = 3 the truncation alone spoils lattice gradients by 3e-3;
  eq. (4) allows any support kappa h, kappa >= 1).
- Wendland C2 (Wendland 1995; Dehnen & Aly 2012): no pairing instability, support 2h;
  d = 1: 5/(8h) (1 - q/2)^3 (1.5 q + 1); d = 2, 3: C/h^d (1 - q/2)^4 (2 q + 1),
  C = 7/(4 pi), 21/(16 pi).

q = r / h. The kernel is chosen by an integer id (a compile-time-cheap switch; a run uses one
kernel throughout). grad_i W_ij = dW/dr(r_ij) x_ij / r_ij.

These are plain @njit functions, not inline="always": LLVM inlines them into the sweeps all
the same (the sweeps ran no slower), while numba's own IR inlining had cost 10 s of a 42 s
first compile (and the stress kernels' another 15 s).
"""
import math

from numba import njit

CUBIC_SPLINE = 0
GAUSSIAN = 1
WENDLAND_C2 = 2

KERNEL_IDS = {"cubic_spline": CUBIC_SPLINE, "gaussian": GAUSSIAN, "wendland_c2": WENDLAND_C2}
#: kappa of eq. (4): the support radius is kappa * h
SUPPORT_RATIO = {CUBIC_SPLINE: 2.0, GAUSSIAN: 3.5, WENDLAND_C2: 2.0}


@njit(cache=True)
def kernel_support(kernel):
    """kappa of eq. (4) for kernel id `kernel` (SUPPORT_RATIO, for numba)."""
    return 3.5 if kernel == GAUSSIAN else 2.0


@njit(cache=True)
def _normalisation_constant(kernel, dim):
    """C of W = C/h^dim f(q)."""
    if kernel == CUBIC_SPLINE:
        return 2.0 / 3.0 if dim == 1 else (10.0 / (7.0 * math.pi) if dim == 2 else 1.0 / math.pi)
    if kernel == GAUSSIAN:
        if dim == 1:
            return 1.0 / math.sqrt(math.pi)
        return 1.0 / math.pi if dim == 2 else 1.0 / (math.pi * math.sqrt(math.pi))
    return 5.0 / 8.0 if dim == 1 else (7.0 / (4.0 * math.pi) if dim == 2 else 21.0 / (16.0 * math.pi))


@njit(cache=True)
def _normalisation(kernel, dim, h):
    # products, not h ** dim: a pow call per pair cost a third of a sweep
    hinv = 1.0 / h
    hd = hinv if dim == 1 else (hinv * hinv if dim == 2 else hinv * hinv * hinv)
    return _normalisation_constant(kernel, dim) * hd


@njit(cache=True)
def kernel_value(kernel, dim, r, h):
    """W(r, h) [1/m^dim] for kernel id `kernel` in `dim` dimensions; r, h [m]."""
    q = r / h
    c = _normalisation(kernel, dim, h)
    if kernel == CUBIC_SPLINE:
        if q < 1.0:
            return c * (1.0 - 1.5 * q * q + 0.75 * q * q * q)
        if q < 2.0:
            t = 2.0 - q
            return c * 0.25 * t * t * t
        return 0.0
    if kernel == GAUSSIAN:
        if q < 3.5:
            return c * math.exp(-q * q)
        return 0.0
    if q < 2.0:
        t = 1.0 - 0.5 * q
        if dim == 1:
            return c * t * t * t * (1.5 * q + 1.0)
        return c * t * t * t * t * (2.0 * q + 1.0)
    return 0.0


@njit(cache=True)
def kernel_derivative(kernel, dim, r, h):
    """dW/dr (r, h) [1/m^(dim+1)] for kernel id `kernel`; r, h [m]."""
    q = r / h
    c = _normalisation(kernel, dim, h) / h
    if kernel == CUBIC_SPLINE:
        if q < 1.0:
            return c * (-3.0 * q + 2.25 * q * q)
        if q < 2.0:
            t = 2.0 - q
            return -c * 0.75 * t * t
        return 0.0
    if kernel == GAUSSIAN:
        if q < 3.5:
            return -2.0 * q * c * math.exp(-q * q)
        return 0.0
    if q < 2.0:
        t = 1.0 - 0.5 * q
        if dim == 1:
            # d/dq [t^3 (1.5q+1)] = -1.5 t^2 (1.5 q + 1) + 1.5 t^3 (= -3 q t^2)
            return c * (-1.5 * t * t * (1.5 * q + 1.0) + 1.5 * t * t * t)
        # d/dq [t^4 (2q+1)] = -2 t^3 (2q+1) + 2 t^4 = -5 q t^3
        return c * (-5.0 * q * t * t * t)
    return 0.0


@njit(cache=True)
def kernel_gradient_factor(kernel, dim, r2, h_inv):
    """F = (dW/dr) / r [1/m^(dim+2)] from r^2 [m^2] and 1/h [1/m], so that
    grad_i W_ij = F x_ij; 0 beyond the support.

    The form the pair sweeps use: one square root and, for the cubic spline's outer shell
    only, one division (dW/dr / r is a polynomial in q for the Wendland kernel and the
    cubic spline's core, an exponential times a constant for the Gaussian). Inside the
    support it equals kernel_derivative(kernel, dim, r, h) / r to round-off.
    """
    q2 = r2 * h_inv * h_inv
    hd = h_inv if dim == 1 else (h_inv * h_inv if dim == 2 else h_inv * h_inv * h_inv)
    c = _normalisation_constant(kernel, dim) * hd * h_inv * h_inv
    if kernel == CUBIC_SPLINE:
        if q2 >= 4.0:
            return 0.0
        q = math.sqrt(q2)
        if q < 1.0:
            return c * (-3.0 + 2.25 * q)
        t = 2.0 - q
        return -0.75 * c * t * t / q
    if kernel == GAUSSIAN:
        if q2 >= 12.25:
            return 0.0
        return -2.0 * c * math.exp(-q2)
    if q2 >= 4.0:
        return 0.0
    q = math.sqrt(q2)
    t = 1.0 - 0.5 * q
    if dim == 1:
        # dW/dq = -1.5 t^2 (1.5 q + 1) + 1.5 t^3 = -3 q t^2
        return -3.0 * c * t * t
    return -5.0 * c * t * t * t
