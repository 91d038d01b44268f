"""The shape matrix's small-matrix algebra (sph/pairs.py): the cofactor determinant and the
adjugate inverse of 1 x 1, 2 x 2 and 3 x 3 blocks, and a ghost's R B R^T by explicit loops.
Reference: numpy's LAPACK determinant, inverse and matrix products, to round-off."""
import numpy as np
import pytest

from sph.pairs import point_shape_matrix, small_determinant, small_inverse


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_small_determinant_and_inverse_equal_lapacks(dim):
    rng = np.random.default_rng(dim)
    for _ in range(200):
        b = np.eye(3) + 0.4 * rng.standard_normal((3, 3))   # a shape matrix near I
        block = b[:dim, :dim]
        det = small_determinant(b, dim)
        assert det == pytest.approx(np.linalg.det(block), rel=1e-12, abs=1e-14)
        if abs(det) < 1e-3:
            continue
        inv = small_inverse(b, dim, det)
        assert np.allclose(inv, np.linalg.inv(block), rtol=1e-11, atol=1e-12)
        assert np.allclose(inv @ block, np.eye(dim), atol=1e-11)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_ghosts_shape_matrix_is_its_sources_reflected(dim):
    rng = np.random.default_rng(7)
    shape = np.eye(3) + 0.3 * rng.standard_normal((4, 3, 3))
    normal = rng.standard_normal(3)
    normal[dim:] = 0.0
    normal /= np.linalg.norm(normal)
    reflection = np.eye(3) - 2.0 * np.outer(normal, normal)
    ghost_reflection = reflection[None, :, :].copy()
    ghost_source = np.array([2])
    own = point_shape_matrix(dim, 4, 1, shape, ghost_source, ghost_reflection)
    assert np.array_equal(own, shape[1, :dim, :dim])
    ghost = point_shape_matrix(dim, 4, 4, shape, ghost_source, ghost_reflection)
    r = reflection[:dim, :dim]
    assert np.allclose(ghost, r @ shape[2, :dim, :dim] @ r.T, rtol=1e-14, atol=1e-15)
