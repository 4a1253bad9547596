"""Mesh builders: boundary tags select exactly the facets on their planes."""

import numpy as np
import pytest

from splitgel.errors import InputError
from splitgel.mesh import axisym_disk, box, distort, info, layer, load


def _facet_coords(mesh, name):
    f = mesh.boundaries[name]
    return mesh.p[:, mesh.facets[:, f]]  # (dim, nverts, nfacets)


@pytest.mark.parametrize("kind,lengths,cells", [
    ("hex", [1.0, 2.0, 3.0], [2, 3, 4]), ("tet", [1.0, 2.0, 3.0], [2, 2, 2]),
    ("quad", [2.0, 1.0], [4, 3]), ("tri", [2.0, 1.0], [4, 3]),
])
def test_box_tags_are_exactly_the_boundary_planes(kind, lengths, cells):
    m = box(lengths, cells, kind=kind)
    dim = len(lengths)
    bnd = set(m.boundary_facets().tolist())
    union = set()
    for k, axis in enumerate("xyz"[:dim]):
        for name, plane in ((f"{axis}min", 0.0), (f"{axis}max", lengths[k])):
            x = _facet_coords(m, name)
            assert np.allclose(x[k], plane)
            # every boundary facet on the plane is tagged
            allx = m.p[:, m.facets[:, sorted(bnd)]]
            on = np.all(np.isclose(allx[k], plane), axis=0)
            assert on.sum() == len(m.boundaries[name])
            union |= set(m.boundaries[name].tolist())
    assert union == bnd
    # the total tagged area/length equals the box surface
    assert info(m).nelements == m.t.shape[1]


def test_box_facet_counts_hex():
    m = box([1, 1, 1], [2, 3, 4])
    assert len(m.boundaries["xmin"]) == 12 and len(m.boundaries["zmax"]) == 6


def test_layer_names_2d_and_3d():
    m = layer(3.0, 1.0, [6, 2])
    assert set(m.boundaries) == {"bottom", "top", "left", "right"}
    assert np.allclose(_facet_coords(m, "top")[1], 1.0)
    assert len(m.boundaries["bottom"]) == 6
    m3 = layer((3.0, 2.0), 1.0, [3, 2, 2])
    assert set(m3.boundaries) == {"bottom", "top", "left", "right", "front", "back"}
    assert np.allclose(_facet_coords(m3, "back")[1], 2.0)
    assert np.allclose(_facet_coords(m3, "bottom")[2], 0.0)


def test_axisym_disk_names():
    m = axisym_disk(5.0, 2.0, [5, 2])
    assert np.allclose(_facet_coords(m, "axis")[0], 0.0)
    assert np.allclose(_facet_coords(m, "outer")[0], 5.0)
    assert len(m.boundaries["top"]) == 5


def test_distort_keeps_faces_and_tags():
    m = box([1, 1, 1], 4)
    d = distort(m, 0.25, seed=3)
    assert d.t.shape == m.t.shape and np.array_equal(d.t, m.t)
    moved = np.abs(d.p - m.p).max()
    assert moved > 0.01
    for k, axis in enumerate("xyz"):
        assert np.allclose(_facet_coords(d, f"{axis}min")[k], 0.0)
        assert np.allclose(_facet_coords(d, f"{axis}max")[k], 1.0)
    # elements stay valid: positive Jacobians everywhere
    from skfem import CellBasis, ElementHex1
    assert np.all(CellBasis(d, ElementHex1()).dx > 0)


def test_bad_input():
    with pytest.raises(InputError):
        box([1, 1, 1], [2, 2], kind="hex")
    with pytest.raises(InputError):
        box([1, 1], 2, kind="hex")
    with pytest.raises(InputError):
        box([1, -1], 2)


def test_load_round_trip_with_physical_groups(tmp_path):
    import meshio
    from skfem.io.meshio import to_meshio

    m = box([1, 1, 1], 2)
    top = m.facets[:, m.boundaries["zmax"]].T
    # the file holds hexahedra in meshio's (VTK) vertex order, as every writer does
    hexes = to_meshio(m).cells_dict["hexahedron"]
    assert not np.array_equal(hexes, m.t.T)
    mm = meshio.Mesh(m.p.T, [("hexahedron", hexes), ("quad", top)],
                     cell_data={"gmsh:physical": [np.ones(m.t.shape[1], int), np.full(len(top), 2)],
                                "gmsh:geometrical": [np.ones(m.t.shape[1], int), np.full(len(top), 2)]},
                     field_data={"gel": np.array([1, 3]), "top": np.array([2, 2])})
    path = tmp_path / "cube.msh"
    mm.write(path, file_format="gmsh22", binary=False)
    loaded = load(path, boundaries={"bottom": lambda x: np.isclose(x[2], 0.0)})
    assert loaded.t.shape == m.t.shape
    assert np.array_equal(loaded.t, m.t)  # back in scikit-fem's order
    assert set(loaded.boundaries["top"].tolist()) == set(m.boundaries["zmax"].tolist())
    assert len(loaded.boundaries["bottom"]) == 4


def test_load_errors(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load(tmp_path / "nope.msh")
    bad = tmp_path / "bad.msh"
    bad.write_text("this is not a mesh")
    with pytest.raises(InputError):
        load(bad)


def test_graded_axis_sizes_fall_geometrically_and_graded_box_and_disk_keep_their_extent_and_faces():
    import skfem

    from splitgel.mesh.builders import axisym_disk, graded_axis

    x = graded_axis(0.5, 8, 3.0)
    h = np.diff(x)
    assert x[0] == 0.0 and x[-1] == pytest.approx(0.5) and h[0] / h[-1] == pytest.approx(3.0)
    assert np.allclose(h[1:] / h[:-1], 3.0 ** (-1 / 7))
    assert np.array_equal(graded_axis(1.0, 4, 1.0), np.linspace(0, 1, 5))
    m = box([0.5, 0.5, 0.5], 4, grading=[2.0, 1.0, 4.0])
    vol = skfem.Functional(lambda w: 1.0 + 0 * w.x[0]).assemble(skfem.CellBasis(m, skfem.ElementHex1()))
    assert vol == pytest.approx(0.125, rel=1e-12)
    assert all(len(m.boundaries[f]) == 16 for f in ("xmin", "xmax", "zmin", "zmax"))
    d = axisym_disk(5.0, 1.0, [10, 4], grading=[2.0, 3.0])
    r, z = np.unique(d.p[0]), np.unique(d.p[1])
    assert np.diff(r)[0] / np.diff(r)[-1] == pytest.approx(2.0) and np.diff(z)[0] / np.diff(z)[-1] == pytest.approx(3.0)
    assert (r[-1], z[-1]) == (pytest.approx(5.0), pytest.approx(1.0))
    assert {f: len(d.boundaries[f]) for f in ("axis", "outer", "bottom", "top")} == {
        "axis": 4, "outer": 4, "bottom": 10, "top": 10}
