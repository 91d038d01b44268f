"""Unit tests of the mesh generators, I/O and checks (meshes/)."""

import math

import numpy as np
import pytest

import meshes
from core.errors import MeshError
from meshes import MeshRecord


@pytest.fixture(scope="module")
def crater3():
    return meshes.build_crater_mesh(dim=3, interface_size=0.25, outer_size=0.8)


@pytest.fixture(scope="module")
def crater2():
    return meshes.build_crater_mesh(dim=2, interface_size=0.1, outer_size=0.5)


@pytest.mark.parametrize("near_field", ["cylinder", "box"])
def test_crater_3d_groups_and_geometry(near_field):
    """Exact group names; each group lies on its analytic surface; volume = quarter cylinder
    minus the near field (polyhedral approximation of the curved surfaces)."""
    R, H, r, d = 4.8, 6.8, 1.5, 2.0
    rec = meshes.build_crater_mesh(dim=3, near_field=near_field, interface_size=0.3,
                                   outer_size=0.9)
    assert set(rec.group_names) == set(meshes.CRATER_GROUPS[3])
    p = rec.points
    assert np.allclose(p[rec.group_nodes("symmetry_x0"), 0], 0.0)
    assert np.allclose(p[rec.group_nodes("symmetry_y0"), 1], 0.0)
    assert np.allclose(p[rec.group_nodes("ground_surface"), 2], 0.0)
    ob = p[rec.group_nodes("outer_boundary")]
    on_cyl = np.isclose(np.hypot(ob[:, 0], ob[:, 1]), R, atol=1e-6)
    assert np.all(on_cyl | np.isclose(ob[:, 2], -H))
    itf = p[rec.group_nodes("interface")]
    if near_field == "cylinder":
        on = np.isclose(np.hypot(itf[:, 0], itf[:, 1]), r, atol=1e-6) | np.isclose(itf[:, 2], -d)
        v_nf = math.pi * r * r * d / 4
    else:
        on = (np.isclose(itf[:, 0], r) | np.isclose(itf[:, 1], r) | np.isclose(itf[:, 2], -d))
        v_nf = r * r * d
    assert np.all(on)
    assert rec.quality.volume == pytest.approx(math.pi * R * R * H / 4 - v_nf, rel=0.01)
    assert rec.cells.shape[1] == 4 and rec.quality.min_quality > 0.1


def test_crater_interface_spacing_matches_sph_spacing(crater2, crater3):
    """Interface edges are about one particle spacing long (the size field's target)."""
    assert crater2.quality.interface_edge_mean == pytest.approx(0.1, rel=0.1)
    assert crater3.quality.interface_edge_mean == pytest.approx(0.25, rel=0.15)
    # graded: the far cells are coarser than the interface ones
    assert crater3.quality.max_edge > 2.5 * crater3.quality.interface_edge_mean


def test_crater_2d_section(crater2):
    """2-D section: rectangle R x H minus r x d; groups without symmetry_y0."""
    rec = crater2
    assert set(rec.group_names) == set(meshes.CRATER_GROUPS[2])
    assert rec.quality.volume == pytest.approx(4.8 * 6.8 - 1.5 * 2.0, rel=1e-9)
    p = rec.points
    assert np.allclose(p[rec.group_nodes("ground_surface"), 1], 0.0)
    assert np.all(p[rec.group_nodes("ground_surface"), 0] >= 1.5 - 1e-9)
    itf = p[rec.group_nodes("interface")]
    assert np.all(np.isclose(itf[:, 0], 1.5) | np.isclose(itf[:, 1], -2.0))


def test_quality_report_lines(crater3):
    q = crater3.quality
    assert q.nodes == crater3.points.shape[0] and q.cells == crater3.cells.shape[0]
    assert 0 < q.min_edge <= q.mean_edge <= q.max_edge
    assert 0 < q.min_quality <= q.mean_quality <= 1
    text = "\n".join(q.lines())
    assert "interface edge" in text and "tetrahedra" in text


def test_lamb_and_bar_groups():
    lamb = meshes.build_lamb_mesh(half_width=4.0, depth=3.0, size=0.25)
    assert set(lamb.group_names) == {"far_field", "ground_surface", "outer_boundary",
                                     "symmetry_x0", "load"}
    assert np.allclose(lamb.points[lamb.node_groups["load"]], 0.0)
    seg = meshes.build_lamb_mesh(half_width=4.0, depth=3.0, size=0.25, symmetric=False,
                                 load_width=1.0)
    lp = seg.points[seg.group_nodes("load")]
    assert np.allclose(lp[:, 1], 0.0) and np.abs(lp[:, 0]).max() == pytest.approx(0.5)
    assert "symmetry_x0" not in seg.group_names
    bar = meshes.build_bar_mesh(length=4.0, width=0.5, size=0.1)
    assert set(bar.group_names) == set(meshes.BAR_GROUPS)
    assert np.allclose(bar.points[bar.group_nodes("right_end"), 0], 4.0)


@pytest.mark.parametrize("suffix", [".msh", ".xdmf"])
def test_io_round_trip(tmp_path, crater3, suffix):
    """write_mesh then read_mesh gives back the same nodes, cells and groups."""
    path = meshes.write_mesh(crater3, tmp_path / f"m{suffix}")
    back = meshes.read_mesh(path, meshes.CRATER_GROUPS[3])
    assert np.allclose(back.points, crater3.points, atol=1e-12)
    assert np.array_equal(back.cells, crater3.cells)
    for k, v in crater3.facet_groups.items():
        a = np.unique(np.sort(v, axis=1), axis=0)
        b = np.unique(np.sort(back.facet_groups[k], axis=1), axis=0)
        assert np.array_equal(a, b), k


def test_native_msh_written_by_generator(tmp_path):
    lamb = meshes.build_lamb_mesh(half_width=3.0, depth=2.0, size=0.3, path=tmp_path / "l.msh")
    back = meshes.read_mesh(tmp_path / "l.msh", meshes.LAMB_GROUPS)
    assert back.cells.shape == lamb.cells.shape
    assert np.array_equal(back.points[back.node_groups["load"]], [[0.0, 0.0]])


def _square() -> MeshRecord:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    cells = np.array([[0, 1, 2], [0, 2, 3]])
    return MeshRecord(2, pts, cells, {"far_field": np.array([0, 1])},
                      {"outer_boundary": np.array([[0, 1], [1, 2]])}, {})


def test_missing_group_names_the_group(tmp_path):
    path = meshes.write_mesh(_square(), tmp_path / "sq.msh")
    with pytest.raises(MeshError, match="interface") as exc:
        meshes.read_mesh(path, ["far_field", "interface"])
    assert "\n" not in str(exc.value)


def test_inverted_and_degenerate_cells():
    rec = _square()
    meshes.check_mesh(rec)
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [2.0, 0.0], [2.0, 1.0]])
    # the third cell folds back over the others: clockwise among counter-clockwise ones
    bad = MeshRecord(2, pts, np.array([[0, 1, 2], [0, 2, 3], [1, 2, 4], [1, 4, 5]]),
                     {"far_field": np.arange(4)})
    with pytest.raises(MeshError, match="inverted"):
        meshes.check_mesh(bad)
    flat = MeshRecord(2, np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 1.0]]),
                      np.array([[0, 1, 2], [0, 1, 3]]), {"far_field": np.arange(2)})
    with pytest.raises(MeshError, match="degenerate"):
        meshes.check_mesh(flat)
    rep = MeshRecord(2, rec.points, np.array([[0, 1, 1], [0, 2, 3]]), {"far_field": np.arange(2)})
    with pytest.raises(MeshError, match="degenerate"):
        meshes.check_mesh(rep)


def test_inverted_tetrahedron_in_file(tmp_path, crater3):
    """A user mesh with one tetrahedron's orientation flipped is refused on reading."""
    cells = crater3.cells.copy()
    cells[7, [0, 1]] = cells[7, [1, 0]]
    bad = MeshRecord(3, crater3.points, cells, crater3.cell_groups, crater3.facet_groups)
    path = meshes.write_mesh(bad, tmp_path / "bad.msh")
    with pytest.raises(MeshError, match="inverted cells"):
        meshes.read_mesh(path)


def test_facet_group_off_boundary():
    rec = _square()
    off = MeshRecord(2, rec.points, rec.cells, rec.cell_groups,
                     {"interface": np.array([[0, 2]])})  # the inner diagonal
    with pytest.raises(MeshError, match="not on the mesh boundary"):
        meshes.check_mesh(off)


def test_bad_parameters_and_files(tmp_path):
    with pytest.raises(MeshError, match="near_field_radius"):
        meshes.build_crater_mesh(dim=2, near_field_radius=5.0)
    with pytest.raises(MeshError, match="interface_size"):
        meshes.build_crater_mesh(dim=2, interface_size=-1.0)
    with pytest.raises(MeshError, match="not found"):
        meshes.read_mesh(tmp_path / "nope.msh")
    (tmp_path / "junk.msh").write_text("this is not a mesh\n")
    with pytest.raises(MeshError):
        meshes.read_mesh(tmp_path / "junk.msh")
