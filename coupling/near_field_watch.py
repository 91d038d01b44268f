"""Is the near field large enough? Watched while the scene runs.

Beyond the near field the soil is linear elastic (the far field and the band), so a plastic
zone that reaches the near field's edge is stiffened by the model, not by the soil
(docs/accuracy.md, "The near field's size"). At every output the watch measures where the
free SPH soil's internal energy (stress power, eq. 11, and the artificial viscosity's heat)
has grown since the start: the share of that gain within a zone (the band's alpha = 0 zone,
a kernel support rounded up to whole spacings) of the near field's edge.

- Above EDGE_SHARE_LIMIT the summary (`near_field_warning`) and the console warn that the
  near field is too small for the scene.
- A free particle that moves more than a spacing beyond the near field's edge has left the
  free region behind: the run stops with exit code 3 (RunUnstable) naming it. This is
  checked after every step (the loop calls `check`), not only at outputs: at 300 m/s a
  particle had gone 2.49 m past the edge, through the band's alpha = 0 zone (3 spacings)
  into the band, by the output that saw it. A spacing is less than that zone, so no free
  particle reaches the band unseen.
"""
import numpy as np

from core.errors import RunUnstable
from core.stages import OneRank

#: The share of the near field's energy gain within its outer zone above which the near
#: field is too small. Measured on scenes/dr_crater.toml (far field 6 m radius): a near
#: field of 1.6 m radius holds 8.6% (150 mm) and 5.6% (100 mm) of the gain in its outer
#: zone, and growing it to 2.4 m deepens the crater by 5.3% and 10.9%; at 2.4 m, 3.1% and
#: 2.0%, and growing it to 3.6 m deepens it by 0.9% and 1.3% (docs/accuracy.md).
EDGE_SHARE_LIMIT = 0.05


class NearFieldWatch:
    """A recorder (Simulation.recorders): row["near_field_edge_share"] at each output.

    ps: Particles; distance: fn(points (k, dim)) -> (k,) [m], negative inside the near
    field (band.near_field_distance); zone [m]; spacing [m]."""

    #: the ranks are this process's (coupling/checkpoint.py)
    checkpoint_skip = ("ranks",)

    def __init__(self, ps, distance, zone, spacing):
        n = ps.n_real
        self.distance, self.spacing = distance, spacing
        self.ranks = OneRank()   # the ranks the particles are spread over (distributed.py)
        d0 = distance(ps.x[:n])
        free = ps.free[:n]
        # per particle, so that they travel with it between ranks (Particles.state_of):
        # how far beyond the edge a free particle may go (the faceted mesh hole leaves a
        # few just beyond it; inf for the band's), the free particles inside the near
        # field, those of them in its edge zone, and their energy at the start
        ps.extra["near_field_allowed"] = np.where(free, np.maximum(d0, 0.0) + spacing, np.inf)
        inner = free & (d0 <= 0.0)
        ps.extra["near_field_inner"] = inner
        ps.extra["near_field_edge"] = inner & (d0 > -zone)
        ps.extra["near_field_e0"] = ps.e[:n].copy()
        # a gain below this is round-off of a soil at rest (the coupled geostatic start is
        # an equilibrium to 1e-8 g): its share would be a ratio of round-off [J]
        g = 9.81
        self.floor = 1e-9 * float(ps.m[:n][inner].sum()) * g * spacing
        self.share = 0.0

    def record(self, ctx, row):
        ps = ctx.particles
        n = ps.n_real
        self._check_left_behind(ps, ctx)
        inner = np.flatnonzero(ps.extra["near_field_inner"])
        gain = ps.m[inner] * (ps.e[inner] - ps.extra["near_field_e0"][inner])
        sums = np.array([float(gain.sum()), float(gain[ps.extra["near_field_edge"][:n][inner]].sum())])
        total, edge = self.ranks.sum(sums) if self.ranks.size > 1 else sums
        self.share = float(edge) / float(total) if total > self.floor else 0.0
        row["near_field_edge_share"] = self.share

    def check(self, ctx):
        """After every step (Simulation.watchers): the free particles still in the free
        region."""
        self._check_left_behind(ctx.particles, ctx)

    def _check_left_behind(self, ps, ctx):
        free = np.flatnonzero(ps.free[: ps.n_real])
        d = self.distance(ps.x[free])
        allowed = ps.extra["near_field_allowed"][free]
        out = np.flatnonzero(d > allowed)
        if out.size:
            k = out[np.argmax(d[out] - allowed[out])]
            i = int(free[k])
            where = ", ".join(f"{c:.4g}" for c in ps.x[i])
            raise RunUnstable(
                f"step {ctx.step}, t = {ctx.time:.6g} s: particle {int(ps.pid[i])} of the free "
                f"SPH soil is {d[k]:.3g} m beyond the near field's edge, at ({where}) m: the "
                "free region is left behind; grow far_field.near_field_radius / near_field_depth")

    def warning(self):
        """The sentence for the summary and the console, or None."""
        if self.share <= EDGE_SHARE_LIMIT:
            return None
        return (f"the near field is too small for this scene: {100 * self.share:.1f}% of the "
                f"free soil's energy gain is within a zone of its edge (limit "
                f"{100 * EDGE_SHARE_LIMIT:.0f}%), where the elastic far field stiffens it; grow "
                "far_field.near_field_radius / near_field_depth (docs/accuracy.md)")
