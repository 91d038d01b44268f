"""Unit tests of the far-field solver (fem/): operators, boundary conditions, accessors."""

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.linalg import eigsh

import meshes
from core.errors import FarFieldError, MaterialError, MeshError
from fem import DEFAULT_CFL_SAFETY, ElasticMaterial, FarField, FarFieldOptions

MAT = ElasticMaterial.from_young(2000.0, 5.0e7, 0.3)


@pytest.fixture(scope="module")
def rec2():
    return meshes.build_crater_mesh(dim=2, interface_size=0.2, outer_size=0.6)


@pytest.fixture(scope="module")
def rec3():
    return meshes.build_crater_mesh(dim=3, radius=3.0, height=3.0, near_field_radius=1.0,
                                    near_field_depth=1.0, interface_size=0.3, outer_size=0.8)


@pytest.fixture(scope="module")
def ff2(rec2):
    return FarField(rec2, MAT)


def _csr(ff):
    ai, aj, av = ff.K.copy().convert("aij").getValuesCSR()
    return csr_matrix((av, aj, ai))


def test_material_conversions_and_errors():
    """Lame relations; the paper's MAT_005 G, K give nu = (3K - 2G) / (2(3K + G)) = -0.150."""
    m = ElasticMaterial.from_young(2000.0, 5.0e7, 0.25)
    assert m.shear_modulus == pytest.approx(2.0e7)
    assert m.lame_lambda == pytest.approx(2.0e7)
    assert m.p_wave_speed == pytest.approx(math.sqrt(6.0e7 / 2000.0))
    assert m.at_rest_coefficient == pytest.approx(1.0 / 3.0)
    paper = ElasticMaterial.from_shear_bulk(2350.0, 34.474e6, 15.024e6)
    assert paper.poisson_ratio == pytest.approx(-0.1501, abs=1e-4)
    assert paper.shear_modulus == pytest.approx(34.474e6)
    assert paper.bulk_modulus == pytest.approx(15.024e6)
    for bad in (0.5, 0.7, -1.0, float("nan")):
        with pytest.raises(MaterialError, match="poisson_ratio"):
            ElasticMaterial.from_young(2000.0, 5e7, bad)
    with pytest.raises(MaterialError, match="youngs_modulus"):
        ElasticMaterial.from_young(2000.0, -1.0, 0.3)
    with pytest.raises(MaterialError, match="density"):
        ElasticMaterial.from_young(0.0, 5e7, 0.3)
    with pytest.raises(MaterialError, match="shear_modulus"):
        ElasticMaterial.from_shear_bulk(2000.0, 0.0, 1e7)
    assert issubclass(MaterialError, ValueError)


def test_lumped_mass_and_rigid_modes(ff2, rec2):
    """sum M_ii = rho |Omega| per component; K annihilates translations and the
    infinitesimal rotation (zero strain)."""
    area = rec2.quality.volume
    all_nodes = ff2.nodes("far_field")
    assert ff2.masses(all_nodes).sum() == pytest.approx(MAT.density * area, rel=1e-12)
    K = _csr(ff2)
    x = ff2.reference_positions
    for mode in (np.column_stack([np.ones(len(x)), 0 * x[:, 0]]),
                 np.column_stack([0 * x[:, 0], np.ones(len(x))]),
                 np.column_stack([-x[:, 1], x[:, 0]])):
        f = K @ mode.ravel()
        assert np.abs(f).max() < 1e-9 * abs(K).max() * np.abs(mode).max()


def test_global_ids_are_record_indices(ff2, rec2):
    assert np.allclose(ff2.reference_positions, rec2.points[ff2.global_ids])
    itf = ff2.interface
    assert np.array_equal(np.sort(itf.global_ids), rec2.group_nodes("interface"))


def test_default_groups_are_plain_names(ff2):
    """The defaults filled in from meshes.Group are the plain names (crater check prints
    the options), and a NodeSet looked up by a Group is the one of its name."""
    assert ff2.options.rollers == (("symmetry_x0", 0),)
    assert ff2.options.absorbing == ("outer_boundary",)
    assert type(ff2.options.rollers[0][0]) is str and type(ff2.options.absorbing[0]) is str
    assert ff2.nodes(meshes.Group.INTERFACE) is ff2.interface
    assert type(ff2.interface.name) is str


@pytest.mark.parametrize("dim", [2, 3])
def test_critical_step_below_stability_limit(dim, rec2, rec3):
    """Central differences are stable for dt < 2 / omega_max, omega_max^2 the largest
    eigenvalue of M^-1 K (Hughes 1987, 9.1); the element estimate stays below it."""
    ff = FarField(rec2 if dim == 2 else rec3, MAT, FarFieldOptions(absorbing=(), rollers=()))
    minv = 1.0 / np.sqrt(np.repeat(ff.masses(np.arange(ff.num_owned_nodes)), dim))
    A = _csr(ff).multiply(minv[:, None]).multiply(minv[None, :]).tocsr()
    lam = eigsh(A, k=1, which="LA", return_eigenvectors=False)[0]
    limit = 2.0 / math.sqrt(lam)
    est = ff.critical_time_step(1.0)
    assert ff.critical_time_step() == pytest.approx(DEFAULT_CFL_SAFETY * est)
    assert 1.0 < limit / est < 2.5  # measured 1.19 (2-D), 1.86 (3-D)


def test_rollers_hold_and_momentum_equals_impulse(rec2):
    """Rollers keep u_x = v_x = 0 on x = 0. Without any constraint the total momentum
    equals the impulse of the applied forces exactly: v is at t^{N-1/2} after N steps from
    rest (the first step is the half step), so sum m v = (N - 1/2) dt F."""
    ff = FarField(rec2, MAT, FarFieldOptions(absorbing=()))
    itf = ff.interface
    dt = ff.critical_time_step()
    f = np.tile([[3.0, -5.0]], (itf.local.size, 1))
    for _ in range(50):
        ff.add_nodal_forces(itf, f)
        ff.step(dt)
    sym = ff.nodes("symmetry_x0")
    assert np.all(ff.velocities(sym)[:, 0] == 0.0)
    assert np.all(ff.displacements(sym)[:, 0] == 0.0)
    assert np.abs(ff.velocities(sym)[:, 1]).max() > 0.0

    free = FarField(rec2, MAT, FarFieldOptions(absorbing=(), rollers=()))
    itf = free.interface
    for _ in range(50):
        free.add_nodal_forces(itf, f)
        free.step(dt)
    nodes = np.arange(free.num_owned_nodes)
    p = (free.masses(nodes)[:, None] * free.velocities(nodes)).sum(axis=0)
    assert p == pytest.approx(49.5 * dt * f.sum(axis=0), rel=1e-12)


def test_dashpot_matrices(ff2):
    """Lysmer-Kuhlemeyer: sum_i C_i = rho c_s |Gamma| I + rho (c_p - c_s) int n n^T ds;
    on the 2-D outer boundary (side x = R of length H, bottom of length R)."""
    R, H = 4.8, 6.8
    total = ff2._dashpots.c.sum(axis=0)
    rcs, rcp = MAT.density * MAT.s_wave_speed, MAT.density * MAT.p_wave_speed
    expect = rcs * (R + H) * np.eye(2) + (rcp - rcs) * np.diag([H, R])
    assert np.allclose(total, expect, rtol=1e-12, atol=1e-9 * rcp)


def test_energy_balance_with_dashpots_and_forces(rec3):
    """Discrete energy identity of central differences with the centred dashpot:
    E^{n+1/2} + absorbed - external work stays constant (to round-off) for constant dt."""
    ff = FarField(rec3, MAT)
    itf = ff.interface
    dt = ff.critical_time_step()
    e1 = None
    for n in range(150):
        amp = 2.0e3 * math.sin(math.pi * n / 40) ** 2 if n < 40 else 0.0
        ff.add_nodal_forces(itf, np.tile([[0.0, 0.0, -amp]], (itf.local.size, 1)))
        e = ff.step(dt)
        if e1 is None:
            e1 = e
    assert e.absorbed > 0.05 * e.external_work  # the dashpots did absorb something
    bal0 = e1.mechanical + e1.absorbed - e1.external_work
    bal = e.mechanical + e.absorbed - e.external_work
    assert abs(bal - bal0) < 1e-9 * e.external_work


def test_uniform_strain_stresses(rec3):
    """P1 reproduces a uniform strain exactly: nodal stress = lambda tr(E) I + 2 mu E."""
    ff = FarField(rec3, MAT, FarFieldOptions(absorbing=(), rollers=()))
    E = np.array([[1.0, 0.3, -0.2], [0.3, -0.5, 0.1], [-0.2, 0.1, 0.4]]) * 1e-4
    ff.set_state(displacement=lambda x: x @ E.T)
    s = ff.stresses(ff.interface)
    expect = MAT.lame_lambda * np.trace(E) * np.eye(3) + 2 * MAT.shear_modulus * E
    assert np.allclose(s, expect[None], rtol=1e-9, atol=1e-9 * np.abs(expect).max())
    assert ff.energies.strain == pytest.approx(
        0.5 * np.sum(expect * E) * rec3.quality.volume, rel=1e-9)


def test_probe_interpolates_linear_field(rec2):
    """Receivers: P1 interpolation is exact for a linear field; outside points give NaN."""
    ff2 = FarField(rec2, MAT, FarFieldOptions(rollers=(), absorbing=()))
    A = np.array([[1e-3, 2e-3], [-3e-3, 0.5e-3]])
    b = np.array([1e-4, -2e-4])
    ff2.set_state(displacement=lambda x: x @ A.T + b, velocity=lambda x: 2.0 * (x @ A.T))
    pts = np.array([[3.0, -1.0], [2.2, -4.4], [0.3, -3.0], [1.0, -1.0], [9.0, -1.0]])
    probe = ff2.create_probe(pts)
    assert list(probe.inside) == [True, True, True, False, False]  # (1,-1) is in the SPH region
    vals = ff2.evaluate(probe)
    ok = probe.inside
    assert np.allclose(vals.displacement[ok], (pts @ A.T + b)[ok], atol=1e-15)
    assert np.allclose(vals.velocity[ok], 2.0 * (pts @ A.T)[ok], atol=1e-15)
    assert np.all(np.isnan(vals.displacement[~ok]))


def test_xdmf_output(tmp_path, rec2):
    ff = FarField(rec2, MAT)
    ff.set_state(velocity=lambda x: np.column_stack([0 * x[:, 0], 1e-3 * np.ones(len(x))]))
    with ff.open_xdmf(tmp_path / "far" / "field.xdmf") as w:
        w.write()
        ff.step(ff.critical_time_step())
        w.write()
    text = (tmp_path / "far" / "field.xdmf").read_text()
    for name in ("displacement", "velocity", "von_mises"):
        assert f'Name="{name}"' in text
    assert (tmp_path / "far" / "field.h5").stat().st_size > 0


def test_bad_options_and_calls(rec2):
    with pytest.raises(MeshError, match="nonexistent"):
        FarField(rec2, MAT, FarFieldOptions(absorbing=("nonexistent",)))
    with pytest.raises(FarFieldError, match="not made of planes normal to axis 1"):
        FarField(rec2, MAT, FarFieldOptions(rollers=(("symmetry_x0", 1),)))
    with pytest.raises(FarFieldError, match="cfl_safety"):
        FarField(rec2, MAT, FarFieldOptions(cfl_safety=2.0))
    ff = FarField(rec2, MAT)
    with pytest.raises(FarFieldError, match="time step"):
        ff.step(-1.0)
    with pytest.raises(FarFieldError, match="no group"):
        ff.nodes("load")
    with pytest.raises(FarFieldError, match="local nodes"):
        ff.velocities(np.array([ff.num_local_nodes + 5]))
    bar = meshes.build_bar_mesh(length=2.0, width=0.2, size=0.1)
    with pytest.raises(FarFieldError, match="bottom"):
        FarField(bar, MAT).apply_gravity_preload()


def test_read_mesh_from_file(tmp_path, rec2):
    path = meshes.write_mesh(rec2, tmp_path / "c2.msh")
    ff = FarField(str(path), MAT)
    assert ff.num_global_nodes == rec2.points.shape[0]
    (tmp_path / "bad.msh").write_text("garbage\n")
    with pytest.raises(MeshError):
        FarField(str(tmp_path / "bad.msh"), MAT)


@pytest.mark.parametrize("dim", [2, 3])
def test_default_safety_stable_on_single_elements(dim):
    """Element eigenvalue bound (omega_max <= max_e omega_e): on single random simplices,
    including flat ones, at nu = 0.45 the default step 0.5 h_e / c_p stays below the
    element's own limit 2 / omega_e."""
    rng = np.random.default_rng(1)
    mat = ElasticMaterial.from_young(2000.0, 5.0e7, 0.45)
    worst = np.inf
    for _ in range(12):
        pts = rng.normal(size=(dim + 1, dim))
        if np.linalg.det(pts[1:] - pts[0]) < 0:
            pts[[1, 2]] = pts[[2, 1]]
        rec = meshes.MeshRecord(dim, pts, np.arange(dim + 1)[None], {"far_field": np.array([0])})
        ff = FarField(rec, mat, FarFieldOptions(rollers=(), absorbing=()))
        k = _csr(ff).toarray()
        m = np.repeat(ff.masses(np.arange(dim + 1)), dim)
        lam = np.linalg.eigvalsh(k / np.sqrt(m)[:, None] / np.sqrt(m)[None, :]).max()
        worst = min(worst, 2.0 / math.sqrt(lam) / ff.critical_time_step(1.0))
    assert worst > DEFAULT_CFL_SAFETY
