"""The crater: depth and profile of the ground surface under the pounder.

The surface is the layer of particles that were within one spacing of the ground at the
start; its depth = ground level - the lowest of them (the deepest point of the surface
the pounder pushed down) [m]. The profile bins them by distance from the axis.

crater_depth is never less than the pounder's own depth below the ground minus the contact
radius r_c = dx/2 (the gap the penalty contact keeps between its face and the particle
centres, coupling/impactor.py): where the contact holds, the surface particles under the
pounder sit r_c - delta below its face (delta the penalty's compression, under r_c), so the
surface depth is the pounder's depth less delta and the bound changes nothing; where the
pounder has passed through the particles (300 m/s on the crater scene: the pounder's
bottom 2.6 m down while the surface read 0.68 m) the crater is at least as deep as the
pounder (the run then stops, coupling/guards.py PounderWatch).
"""
import numpy as np

from core.stages import OneRank


class CraterDiagnostics:
    """With the particles spread over ranks (coupling/distributed.py), `index` (the surface
    particles' slots on this rank) follows them, the depth is the ranks' together and the
    profile's positions are gathered (gather_surface) before it is written."""

    #: the ranks are this process's (coupling/checkpoint.py)
    checkpoint_skip = ("ranks",)

    def __init__(self, ps, spacing, ground, pounder=None):
        """ps: Particles; spacing, ground [m]; pounder: the impactor.Pounder, or None."""
        self.ground = ground
        self.spacing = spacing
        self.pounder = pounder
        self.ranks = OneRank()
        self.index = np.flatnonzero(ps.x[: ps.n_real, -1] > ground - spacing).astype(np.int64)
        # the surface particles' positions at the last output where they were finite: the
        # profile an unstable run writes (coupling/outputs.py)
        self.last_good = ps.x[self.index].copy()
        self.last_good_time = 0.0

    def depth(self, x_surface):
        """The crater depth [m] of the surface positions (k, dim) (module docstring), the
        lowest of every rank's."""
        lowest = self.ranks.min(float(x_surface[:, -1].min(initial=np.inf)))
        depth = max(0.0, float(self.ground - (lowest + 0.5 * self.spacing)))
        if self.pounder is not None:
            p = self.pounder
            depth = max(depth, self.ground - p.z_bottom - p.contact_radius)
        return depth

    def record(self, ctx, row):
        x = ctx.particles.x[self.index]
        finite = bool(np.isfinite(x).all())
        if self.ranks.size > 1:
            finite = self.ranks.min(float(finite)) > 0.0
        if not finite:   # NaN for the loop's check of the row, not max()'s 0
            row["crater_depth"] = float("nan")
            return
        self.last_good, self.last_good_time = x.copy(), ctx.time
        row["crater_depth"] = self.depth(x)

    def gather_surface(self, comm):
        """Gather every rank's last good surface positions on each (collective; the
        profile of particles spread over ranks is then the whole surface's)."""
        if self.ranks.size > 1:
            self.last_good = np.vstack(comm.allgather(self.last_good))

    def profile(self):
        """Rows (r, z_surface, depth): the lowest surface particle in each radial bin, at
        the last output whose surface was finite."""
        x = self.last_good
        r = np.linalg.norm(x[:, :-1], axis=1) if x.shape[1] == 3 else np.abs(x[:, 0])
        edges = np.arange(0.0, r.max() + self.spacing, self.spacing)
        rows = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            sel = (r >= lo) & (r < hi)
            if sel.any():
                z = float(x[sel, -1].min() + 0.5 * self.spacing)
                rows.append((0.5 * (lo + hi), z, max(0.0, self.ground - z)))
        return rows
