"""The near-field watch (coupling/near_field_watch.py): the share of the free soil's
energy gain within a zone of the near field's edge, the warning above the limit, and the
stop (exit 3) when a free particle leaves the near field."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from core.errors import RunUnstable
from coupling.near_field_watch import EDGE_SHARE_LIMIT, NearFieldWatch
from sph.particles import Particles
from tests.helpers import crater, set_args


def _particles():
    """Five free particles on a line inside the near field x < 1 (distance x - 1), one
    slaved beyond it."""
    x = np.array([[0.1, 0.0], [0.3, 0.0], [0.5, 0.0], [0.7, 0.0], [0.9, 0.0], [1.1, 0.0]])
    ps = Particles(x, np.zeros_like(x), np.ones(6), np.full(6, 1000.0), np.full(6, 0.24),
                   np.zeros(6, np.int64), np.full(6, 1000.0))
    ps.free[5] = False
    return ps


def test_the_share_counts_the_free_particles_within_a_zone_of_the_edge():
    ps = _particles()
    watch = NearFieldWatch(ps, lambda x: x[:, 0] - 1.0, zone=0.25, spacing=0.2)
    ctx = SimpleNamespace(particles=ps, step=7, time=0.5)
    ps.e[:] = [3.0, 0.0, 0.0, 0.0, 1.0, 100.0]     # the slaved particle's gain is not counted
    row = {}
    watch.record(ctx, row)
    assert row["near_field_edge_share"] == pytest.approx(0.25)
    assert watch.warning() is not None and "25.0%" in watch.warning()
    ps.e[4] = 0.01
    watch.record(ctx, row)
    assert watch.share < EDGE_SHARE_LIMIT and watch.warning() is None


def test_a_free_particle_beyond_the_edge_stops_the_run_naming_it():
    ps = _particles()
    watch = NearFieldWatch(ps, lambda x: x[:, 0] - 1.0, zone=0.25, spacing=0.2)
    ctx = SimpleNamespace(particles=ps, step=7, time=0.5)
    ps.x[3, 0] = 1.15                               # within a spacing of the edge: allowed
    watch.record(ctx, {})
    ps.x[3, 0] = 1.25
    with pytest.raises(RunUnstable, match=r"step 7, t = 0.5 s: particle 3 .* 0.25 m beyond "
                                          r"the near field's edge.*left behind"):
        watch.record(ctx, {})


def _crater_share(tmp_path, scene_path, spacing, radius, depth):
    out = tmp_path / f"s{spacing}_nf{radius}"
    r = crater("run", scene_path("dr_crater"), "-o", str(out), "--quiet",
               *set_args([f"sph.spacing={spacing}", "run.field_output=false",
                          f"far_field.near_field_radius={radius}",
                          f"far_field.near_field_depth={depth}"]), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.load(open(out / "summary.json"))
    assert ("the near field is too small" in r.stderr) == (summary["near_field_warning"] is not None)
    return summary["near_field_edge_share"]


def test_the_crater_scene_warns_where_its_near_field_is_too_small(tmp_path, scene_path):
    """The crater scene at 250 mm: with the paper's near field (1.2 x 1.5 m) the run
    warns on the console and in the summary; the shipped one (2.4 x 2.7 m) holds a fifth of
    that share in its outer zone or less (the zone is 3 spacings wide, so at 250 mm it is
    still above the limit). Reference: docs/accuracy.md, the near field's size: growing a
    near field whose edge takes more than the limit's share by half again deepens the
    crater by 5-11%, growing the shipped one by 1%."""
    small = _crater_share(tmp_path, scene_path, 250, 1200, 1500)
    shipped = _crater_share(tmp_path, scene_path, 250, 2400, 2700)
    assert small > EDGE_SHARE_LIMIT and 0.0 < shipped < small / 5, (small, shipped)


@pytest.mark.long
def test_the_shipped_crater_scene_does_not_warn(tmp_path, scene_path):
    """The shipped crater scene at its own spacing (150 mm) takes less than the limit's
    share in its near field's outer zone (3.1% measured, docs/accuracy.md)."""
    assert _crater_share(tmp_path, scene_path, 150, 2400, 2700) < EDGE_SHARE_LIMIT
