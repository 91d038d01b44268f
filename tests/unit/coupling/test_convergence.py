"""Richardson extrapolation and the GCI (coupling/convergence.py) against sequences whose
limit and order are known: f(h) = f0 + C h^p, for which the procedure of Celik et al.
(2008) returns p, f0 and GCI = 1.25 |f1 - f0| / |f1| x (1 + O(h)) exactly in exact
arithmetic."""
import math

import pytest

from coupling.convergence import (cost_exponent, cost_to_halve_error, observed_order,
                                  pareto_front, richardson)


@pytest.mark.parametrize("h", [(1.0, 1.5, 2.25), (1.0, 1.3, 2.0), (0.036, 0.048, 0.075)])
@pytest.mark.parametrize("p", [1.0, 2.0, 3.0])
def test_a_power_law_sequence_gives_its_order_and_limit(h, p):
    """Constant and varying refinement ratios alike (the fixed point of q(p))."""
    f = [0.5 + 0.2 * x ** p for x in h]
    conv = richardson(h[::-1], f[::-1])          # any order in, fine to coarse out
    assert conv.h == tuple(h)
    assert conv.order == pytest.approx(p, rel=1e-9)
    assert conv.extrapolated == pytest.approx(0.5, rel=1e-9)
    rp = (h[1] / h[0]) ** p
    assert conv.gci == pytest.approx(1.25 * abs(f[0] - f[1]) / f[0] / (rp - 1.0), rel=1e-12)
    # the exact error of the finest run is inside its error bar (safety factor 1.25)
    assert abs(f[0] - 0.5) < conv.error_bar
    assert conv.warnings == ()


def test_non_asymptotic_runs_are_flagged():
    osc = richardson([1.0, 2.0, 4.0], [1.0, 1.1, 1.05])
    assert any("oscillatory" in w for w in osc.warnings)
    slow = richardson([1.0, 2.0, 4.0], [1.0, 1.0 + 0.1, 1.0 + 0.1 + 0.1 * 1.05])
    assert slow.order < 0.5 and any("asymptotic" in w for w in slow.warnings)
    flat = richardson([1.0, 2.0, 4.0], [2.0, 2.0, 2.0])
    assert math.isnan(flat.order) and flat.extrapolated == 2.0 and flat.warnings
    with pytest.raises(ValueError, match="three distinct sizes"):
        richardson([1.0, 1.0, 2.0], [1.0, 1.1, 1.2])


def test_observed_order_of_exact_second_order_data():
    assert observed_order((1.0, 2.0, 4.0), (1.0, 1.4, 2.6)) == pytest.approx(
        math.log(1.2 / 0.4) / math.log(2.0), rel=1e-12)


def test_cost_model_and_pareto_front():
    """wall = 3 h^-4 gives k = 4; halving an error of order 2 costs 2^(4/2) = 4 times the
    finest run; the front keeps the points no other point beats in cost and error."""
    h = [0.1, 0.05, 0.025]
    assert cost_exponent(h, [3.0 * x ** -4 for x in h]) == pytest.approx(4.0, rel=1e-12)
    conv = richardson(h, [1.0 + x * x for x in h])
    assert cost_to_halve_error(conv, 10.0, 4.0) == pytest.approx(40.0, rel=1e-9)
    pts = [(1.0, 0.5), (2.0, 0.6), (3.0, 0.1), (4.0, 0.1), (0.5, 0.9)]
    assert pareto_front(pts) == [4, 0, 2]
