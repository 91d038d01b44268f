"""The far-field calls the transition band uses: cell weights, added lumped mass, point
location and momentum (each against its definition)."""
import numpy as np
import pytest

import meshes
from fem import ElasticMaterial, FarField, FarFieldOptions

MAT = ElasticMaterial.from_young(2000.0, 5.0e7, 0.25)


def _bar(**options):
    rec = meshes.build_bar_mesh(length=1.0, width=0.2, size=0.05, structured=True)
    return FarField(rec, MAT, FarFieldOptions(rollers=(("sides", 1),), absorbing=(), **options))


def test_cell_weight_scales_stiffness_and_mass():
    """K and M weighted by alpha = 0.5 everywhere: half the mass, half the strain energy of
    the same displacement, the same critical step (frequencies unchanged)."""
    full, half = _bar(), _bar(cell_weight=lambda x: np.full(len(x), 0.5))
    nodes = np.arange(full.num_owned_nodes)
    assert half.masses(nodes).sum() == pytest.approx(0.5 * full.masses(nodes).sum(), rel=1e-12)
    assert full.masses(nodes).sum() == pytest.approx(MAT.density * 1.0 * 0.2, rel=1e-12)
    for ff in (full, half):
        ff.set_state(displacement=lambda x: np.column_stack([1e-4 * np.sin(3 * x[:, 0]), 0 * x[:, 1]]))
    assert half.energies.strain == pytest.approx(0.5 * full.energies.strain, rel=1e-12)
    assert half.critical_time_step() == full.critical_time_step()


def test_added_lumped_mass_and_momentum():
    """Momentum sum M_i v_i with the added masses: a uniform velocity V gives (M + m) V."""
    ff = _bar()
    nodes = np.arange(ff.num_owned_nodes)
    m0 = ff.masses(nodes).sum()
    ff.add_lumped_mass(nodes[:10], np.full(10, 3.0))
    assert ff.masses(nodes).sum() == pytest.approx(m0 + 30.0, rel=1e-12)
    ff.set_state(velocity=lambda x: np.column_stack([np.full(len(x), 2.0), np.zeros(len(x))]))
    assert ff.momentum() == pytest.approx([2.0 * (m0 + 30.0), 0.0], rel=1e-12, abs=1e-12)


def test_locate_gives_p1_weights_that_reproduce_linear_fields():
    """P1 interpolation is exact for linear fields: sum_a N_a(x) x_a = x, weights sum to 1."""
    ff = _bar()
    pts = np.array([[0.123, 0.05], [0.5, 0.17], [0.97, 0.01]])
    rows, nodes, weights = ff.locate(pts)
    assert sorted(rows.tolist()) == [0, 1, 2]
    xref = ff.positions(np.arange(ff.num_local_nodes))
    for r, nd, w in zip(rows, nodes, weights):
        assert w.sum() == pytest.approx(1.0, abs=1e-12) and w.min() >= 0
        assert np.allclose(w @ xref[nd], pts[r], atol=1e-12)


def test_stiffness_weight_scales_stiffness_alone():
    """stiffness_weight = 0.5 with no cell_weight: the mass is unchanged, the strain energy
    of the same displacement halves."""
    full, half = _bar(), _bar(stiffness_weight=lambda x: np.full(len(x), 0.5))
    nodes = np.arange(full.num_owned_nodes)
    assert half.masses(nodes).sum() == pytest.approx(full.masses(nodes).sum(), rel=1e-12)
    for ff in (full, half):
        ff.set_state(displacement=lambda x: np.column_stack([1e-4 * np.sin(3 * x[:, 0]), 0 * x[:, 1]]))
    assert half.energies.strain == pytest.approx(0.5 * full.energies.strain, rel=1e-12)


def test_initial_stress_is_an_equilibrium_of_the_interior():
    """Divergence-free prestress (uniform): the interior and roller nodes are in equilibrium
    to round-off (P1 integrates it exactly); only the unloaded ends move. Strain energy
    starts at zero."""
    ff = _bar()
    sigma = np.array([[-3e4, 0.0], [0.0, -1e4]])
    ff.set_initial_stress(lambda x: np.broadcast_to(sigma, (x.shape[0], 2, 2)))
    assert ff.energies.strain == 0.0
    for _ in range(3):
        ff.step(0.5 * ff.critical_time_step())
    nodes = np.arange(ff.num_owned_nodes)
    x = ff.positions(nodes)[:, 0]
    v = np.abs(ff.velocities(nodes))
    interior = (x > 0.2) & (x < 0.8)
    assert v[interior].max() < 1e-12 * v.max()
    assert v.max() > 0.0


def test_advance_holds_the_forces_on_every_substep():
    """advance(dt, n) is n steps of dt with the same external forces added before each:
    the same state to round-off, and (Newton's second law, free bar from rest) the
    momentum is the impulse of the forces held over the kicks, F (n - 1/2) dt."""
    a, b = _bar(), _bar()
    end = a.nodes("right_end")
    f = np.tile([[-4.0, 0.0]], (end.local.size, 1))
    dt = 0.5 * a.critical_time_step()
    a.add_nodal_forces(end, f)
    a.advance(dt, 6)
    for _ in range(6):
        b.add_nodal_forces(end, f)
        b.step(dt)
    nodes = np.arange(a.num_owned_nodes)
    assert np.array_equal(a.velocities(nodes), b.velocities(nodes))
    assert np.array_equal(a.displacements(nodes), b.displacements(nodes))
    assert a.time == pytest.approx(6 * dt, rel=1e-15)
    assert a.momentum()[0] == pytest.approx(5.5 * dt * f[:, 0].sum(), rel=1e-12)
    with pytest.raises(Exception, match="substeps"):
        a.advance(dt, 0)
