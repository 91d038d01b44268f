"""Discretisation error from a sequence of runs: Richardson extrapolation with the observed
order and Roache's grid convergence index (GCI).

For three runs at sizes h1 < h2 < h3 (fine to coarse) with results f1, f2, f3, following
Celik, Ghia, Roache, Freitas, Coleman & Raad (2008), "Procedure for estimation and reporting
of uncertainty due to discretization in CFD applications", J. Fluids Eng. 130, 078001:

    r21 = h2 / h1, r32 = h3 / h2, e21 = f2 - f1, e32 = f3 - f2, s = sign(e32 / e21),
    p = |ln|e32 / e21| + q(p)| / ln r21,   q(p) = ln((r21^p - s) / (r32^p - s))   (fixed point),
    f_ext = (r21^p f1 - f2) / (r21^p - 1),
    GCI_fine = F_s |(f1 - f2) / f1| / (r21^p - 1),   F_s = 1.25 (three runs).

The estimate assumes the three runs lie in the asymptotic range, where the error is C h^p:
the differences keep their sign (monotone convergence) and the observed order is a plausible
one. Where they do not (s < 0, p outside [0.5, 4], or no change at all), the result says so
in `warnings` and the GCI is not an error bar.
"""
import math
from dataclasses import dataclass, field

#: Roache's safety factor for a GCI from three runs
SAFETY_FACTOR = 1.25
#: the observed orders taken as plausible for the asymptotic range
PLAUSIBLE_ORDER = (0.5, 4.0)


@dataclass(frozen=True)
class Convergence:
    """The extrapolation of a quantity from its three finest runs.

    h: the three sizes, fine to coarse; f: the results there; order: the observed p;
    extrapolated: f_ext; gci: GCI of the finest run, relative to |f1|; warnings: why the
    runs may not be in the asymptotic range (empty when they look so)."""
    h: tuple
    f: tuple
    order: float
    extrapolated: float
    gci: float
    warnings: tuple = field(default=())

    @property
    def error_bar(self):
        """GCI x |f1|, in the quantity's unit."""
        return self.gci * abs(self.f[0])

    def error_of(self, value):
        """|value - f_ext| / |f_ext|: a run's error estimated against the extrapolation."""
        return abs(value - self.extrapolated) / max(abs(self.extrapolated), 1e-300)


def observed_order(h, f, iterations=100, tol=1e-12):
    """p of three runs (h, f fine to coarse), by the fixed point of Celik et al. (2008);
    nan when the two differences are zero."""
    (h1, h2, h3), (f1, f2, f3) = h, f
    r21, r32 = h2 / h1, h3 / h2
    e21, e32 = f2 - f1, f3 - f2
    if e21 == 0.0 or e32 == 0.0:
        return math.nan
    s = math.copysign(1.0, e32 / e21)
    ratio = math.log(abs(e32 / e21))
    p = abs(ratio) / math.log(r21)
    for _ in range(iterations):
        q = math.log((r21 ** p - s) / (r32 ** p - s))
        p_new = abs(ratio + q) / math.log(r21)
        if abs(p_new - p) <= tol * max(1.0, p):
            return p_new
        p = p_new
    return p


def richardson(h, f):
    """Convergence of a quantity from runs at sizes h (any order; the three smallest are
    used) with results f. Raises ValueError with fewer than three distinct sizes."""
    runs = sorted(zip(h, f))
    if len({x for x, _ in runs}) < 3 or len(runs) < 3:
        raise ValueError("Richardson extrapolation needs runs at three distinct sizes")
    (h1, f1), (h2, f2), (h3, f3) = runs[:3]
    warnings = []
    p = observed_order((h1, h2, h3), (f1, f2, f3))
    if math.isnan(p):
        warnings.append("the results do not change between the finest runs (converged, or "
                        "not resolved by them)")
        return Convergence((h1, h2, h3), (f1, f2, f3), math.nan, f1, 0.0, tuple(warnings))
    if (f3 - f2) * (f2 - f1) < 0:
        warnings.append("oscillatory: the differences change sign")
    if not PLAUSIBLE_ORDER[0] <= p <= PLAUSIBLE_ORDER[1]:
        warnings.append(f"observed order {p:.2f} outside {PLAUSIBLE_ORDER[0]}-"
                        f"{PLAUSIBLE_ORDER[1]}: not in the asymptotic range")
    rp = (h2 / h1) ** p
    f_ext = (rp * f1 - f2) / (rp - 1.0)
    gci = SAFETY_FACTOR * abs((f1 - f2) / f1) / (rp - 1.0) if f1 != 0.0 else math.inf
    return Convergence((h1, h2, h3), (f1, f2, f3), p, f_ext, gci, tuple(warnings))


def cost_exponent(h, wall):
    """k of wall time ~ h^-k, the least-squares slope of log(wall) on log(1/h) over all runs
    (at least two distinct sizes)."""
    xs = [math.log(1.0 / x) for x in h]
    ys = [math.log(w) for w in wall]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    if sxx == 0.0:
        raise ValueError("the cost exponent needs runs at two distinct sizes")
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx


def cost_to_halve_error(conv, wall_finest, k):
    """Wall time [s] of the run whose error is half the finest run's: h / 2^(1/p), at a cost
    growing as h^-k from the finest run's wall time."""
    return wall_finest * 2.0 ** (k / conv.order)


def pareto_front(points):
    """The indices of (cost, error) points that no other point beats in both, by cost."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front
