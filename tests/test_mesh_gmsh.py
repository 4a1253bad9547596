"""Meshes from real Gmsh files: geometry, named boundaries, validity, runs on them.

The files are made here by the gmsh wheel (test extra), once per session; the numbers
they are checked against come from the geometry (exact or polygonal volumes, points on
the holes' circles), from the gmsh model (facet elements per physical group), from the
analytic homogeneous equilibria and from the solvent ledger.
"""

import json
import math

import meshio
import numpy as np
import pytest
import skfem

import gmsh_meshes as gm
from splitgel.cli import main
from splitgel.equilibrium import free_swelling, uniaxial
from splitgel.errors import InputError
from splitgel.material import Gel
from splitgel.mesh import load
from splitgel.mesh.quality import nonorthogonality

pytest.importorskip("gmsh")

#: name -> (maker, args): three variants per element type
CASES = {
    "hex-extruded": (gm.holey_3d, ("hex", "extruded")),
    "hex-transfinite": (gm.trapezoid_3d, ("hex",)),
    "hex-subdivided": (gm.notched_3d, ("hex", 1.5)),
    "tet-extruded": (gm.holey_3d, ("tet", "extruded")),
    "tet-transfinite": (gm.trapezoid_3d, ("tet",)),
    "tet-volume": (gm.holey_3d, ("tet", "volume")),
    "quad-recombined": (gm.holey_2d, ("quad", "recombined")),
    "quad-transfinite": (gm.trapezoid_2d, ("quad",)),
    "quad-subdivided": (gm.holey_2d, ("quad", "subdivided")),
    "quad-clockwise": (gm.trapezoid_2d, ("quad", True)),
    "tri-recombined": (gm.holey_2d, ("tri", "recombined")),
    "tri-transfinite": (gm.trapezoid_2d, ("tri",)),
    "tri-refined": (gm.holey_2d, ("tri", "refined")),
    "tri-clockwise": (gm.trapezoid_2d, ("tri", True)),
}
KIND = {"hex": "MeshHex1", "tet": "MeshTet1", "quad": "MeshQuad1", "tri": "MeshTri1"}
ELEMENT = {"MeshHex1": skfem.ElementHex1(), "MeshTet1": skfem.ElementTetP1(),
           "MeshQuad1": skfem.ElementQuad1(), "MeshTri1": skfem.ElementTriP1()}


@pytest.fixture(scope="session")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("gmsh")
    made = {name: maker(d / f"{name}.msh", *args) for name, (maker, args) in CASES.items()}
    made["hex-tangled"] = gm.holey_3d(d / "hex-tangled.msh", "hex", "subdivided")
    return made


def _volume(mesh):
    # degree-4 rule: exact for the trilinear Jacobian of a hex
    return float(skfem.CellBasis(mesh, ELEMENT[type(mesh).__name__], intorder=4).dx.sum())


@pytest.mark.parametrize("name", list(CASES))
def test_geometry_and_every_physical_group(files, name):
    made = files[name]
    mesh = load(made.path)
    assert type(mesh).__name__ == KIND[name.split("-")[0]]
    # every physical group is found, with the facet count of the gmsh model
    assert {k: len(v) for k, v in mesh.boundaries.items()} == made.facets
    named = np.unique(np.concatenate(list(mesh.boundaries.values())))
    assert np.array_equal(named, np.sort(mesh.boundary_facets()))
    assert "gel" in mesh.subdomains and len(mesh.subdomains["gel"]) == mesh.t.shape[1]
    V = _volume(mesh)
    if not made.curved:
        assert V == pytest.approx(made.exact, rel=1e-12)
        return
    # holes: vertices on the circles; the chords lie inside them, so the mesh is larger
    # than the exact body by at most the shell swept by the largest sagitta
    f = mesh.facets[:, mesh.boundaries["holes"]]
    xy = mesh.p[:2, f]                                            # (2, nv, nfacets)
    corner = np.round(xy.mean(axis=1) / gm.SIDE) * gm.SIDE           # each hole's centre
    r = np.linalg.norm(xy - corner[:, None, :], axis=0)
    assert np.allclose(r, gm.RADIUS, atol=1e-9)
    chord = max(np.linalg.norm(xy[:, i] - xy[:, j], axis=0).max()
                for i in range(f.shape[0]) for j in range(i))
    sag = gm.RADIUS - math.sqrt(gm.RADIUS**2 - chord**2 / 4)
    thick = gm.THICK if mesh.dim() == 3 else 1.0
    assert made.exact <= V <= made.exact + 2 * math.pi * gm.RADIUS * sag * thick


def test_clockwise_quads_are_reversed(files):
    # (scikit-fem sorts triangles' vertices itself: only quads keep the file's cycle)
    def areas(x):  # shoelace area of each cell, x (2, nverts, ncells)
        return 0.5 * np.sum(x[0] * np.roll(x[1], -1, axis=0) - np.roll(x[0], -1, axis=0) * x[1], axis=0)

    raw = meshio.read(files["quad-clockwise"].path)
    assert np.all(areas(raw.points[raw.cells_dict["quad"]].T[:2]) < 0)
    mesh = load(files["quad-clockwise"].path)
    assert np.all(areas(mesh.p[:, mesh.t]) > 0)


def test_tangled_hexes_are_refused_naming_a_cell(files):
    path = files["hex-tangled"].path
    # independent: scikit-fem's own reader and mapping, evaluated at the reference corners
    ref = skfem.io.meshio.from_meshio(meshio.read(path))
    det = ref.mapping().detDF(skfem.MeshHex1().p)                 # (ncells, 8)
    mixed = np.nonzero((det.min(axis=1) < 0) & (det.max(axis=1) > 0))[0]
    assert mixed.size > 0
    with pytest.raises(InputError, match=r"cell (\d+) .*tangled") as err:
        load(path)
    cell = int(err.value.args[0].split("cell ")[1].split()[0])
    assert cell == mixed[0] and f"{mixed.size} such cells" in str(err.value)


def _rewrite(src, dst, change):
    m = meshio.read(src)
    cells = [(c.type, change(c.type, c.data.copy())) for c in m.cells]
    meshio.Mesh(m.points, cells, cell_data=m.cell_data, field_data=m.field_data).write(
        dst, file_format="gmsh22", binary=False)


def test_inverted_and_degenerate_hexes_are_refused(files, tmp_path):
    src = files["hex-transfinite"].path

    def invert(kind, data):
        if kind == "hexahedron":
            data[3] = data[3][[4, 5, 6, 7, 0, 1, 2, 3]]            # top and bottom swapped: a mirror image
        return data

    def flatten(kind, data):
        if kind == "hexahedron":
            data[5, 4:] = data[5, :4]                              # top face on the bottom one
        return data

    _rewrite(src, tmp_path / "inv.msh", invert)
    with pytest.raises(InputError, match=r"cell 3 .*inverted"):
        load(tmp_path / "inv.msh")
    _rewrite(src, tmp_path / "flat.msh", flatten)
    with pytest.raises(InputError, match=r"cell 5 .*degenerate|degenerate.*cell 5"):
        load(tmp_path / "flat.msh")


def test_vtk_file_names_boundaries_by_predicates(files, tmp_path):
    m = meshio.read(files["hex-extruded"].path)
    vtk = tmp_path / "cell.vtu"
    meshio.Mesh(m.points, [("hexahedron", m.cells_dict["hexahedron"])]).write(vtk)
    ref = load(files["hex-extruded"].path)
    from splitgel.run.setup import boundary_tests

    mesh = load(vtk, boundaries=boundary_tests({
        "bottom": {"axis": 2, "at": 0.0},
        "holes": {"center": [0.0, 0.0], "radius": 1.0}}))
    assert np.array_equal(mesh.t, ref.t)  # same cells, same order (orphan points dropped alike)
    assert len(mesh.boundaries["bottom"]) == len(ref.boundaries["bottom"])
    assert len(mesh.boundaries["holes"]) == len(ref.boundaries["holes"]) // 4  # one hole of four


def test_nonorthogonality_angle(files):
    assert nonorthogonality(skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 3)] * 3)).max() < 1e-6
    a = nonorthogonality(load(files["hex-extruded"].path))
    assert 10 < a.max() < 80


# -- runs ---------------------------------------------------------------------------------------
def _scene(path, mesh_file, element, physics, bc, extra=""):
    kind = "3d" if element in ("hex", "tet") else "plane_strain"
    bcs = "\n".join(f'{k} = "symmetry"' for k in bc)
    path.write_text(f"""
[scene]
physics = {json.dumps(physics)}
kind = "{kind}"
[mesh]
shape = "file"
file = "{mesh_file}"
element = "{element}"
[bc]
{bcs}
[output]
xdmf = false
figures = false
{extra}
""")
    return path


STATIC = ["hex-extruded", "hex-subdivided", "tet-extruded", "tet-volume",
          "quad-recombined", "quad-subdivided", "tri-recombined", "tri-refined"]


@pytest.mark.parametrize("name", STATIC)
def test_static_free_swelling_reaches_the_analytic_state(files, tmp_path, name):
    element = name.split("-")[0]
    sym = ["xmin", "ymin", "bottom"] if element in ("hex", "tet") else ["xmin", "ymin"]
    scene = _scene(tmp_path / "s.toml", files[name].path, element, ["mechanics"], sym,
                   "[initial]\nT = 303.0\n[load]\nT = [300.0]\n")
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    gel = Gel(Nv=0.01)
    (s0,) = [x for x in free_swelling(gel).states_at(303.0) if x.stable]
    if element in ("hex", "tet"):
        (s1,) = [x for x in free_swelling(gel).states_at(300.0) if x.stable]
    else:  # plane strain: the out-of-plane stretch stays at its 303 K value
        (s1,) = [x for x in uniaxial(gel, s0.stretch).states_at(300.0) if x.stable]
    assert s["final"]["J_mean"] == pytest.approx(s1.J, rel=1e-8)
    assert s["final"]["volume_ratio"] == pytest.approx(s1.J / s0.J, rel=1e-8)


# The ledger's error is relative to the inflow so far (tbar = 0.05: about 1 % swelling).
# Each step stores what the last one left unbooked (the driver's carry), so the error is
# one step's fixed-stress residual, not their sum.  Measured at the default time.tol:
# 3.8e-8 on the recombined quads (before the carry: 3.9e-7), within 1e-8 on the others;
# the recombined quads close to 1e-8 at time.tol = 1e-9.
@pytest.mark.parametrize("name, tol, bound", [("hex-extruded", 1e-8, 1e-8), ("quad-recombined", 1e-9, 1e-8),
                                              ("quad-subdivided", 1e-8, 1e-8)])
def test_method1_transient_closes_the_solvent_ledger(files, tmp_path, name, tol, bound):
    element = name.split("-")[0]
    three = element == "hex"
    bath = ["top", "holes"] if three else ["holes"]
    sym = ["xmin", "ymin", "xmax", "ymax"] + (["bottom"] if three else [])
    extra = (f'[initial]\nT = 303.0\n[bath]\nT = 283.0\nfaces = {json.dumps(bath)}\n'
             f'[time]\nend = 0.05\ndt0 = 1e-5\ndt_max = 0.01\ntol = {tol}\n')
    scene = _scene(tmp_path / "t.toml", files[name].path, element, ["mechanics", "diffusion"], sym, extra)
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["status"] == "ok" and s["steps"] >= 3 and s["totals"]["cutbacks"] == 0
    assert s["mass_error"] <= bound
    assert s["final"]["volume_ratio"] > 1.004  # cooled to 283 K the gel takes up solvent


def test_scene_with_a_tangled_file_exits_2_with_one_line(files, tmp_path, capsys):
    scene = _scene(tmp_path / "s.toml", files["hex-tangled"].path, "hex", ["mechanics"], ["xmin"],
                   "[load]\nT = [300.0]\n")
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "tangled" in err and "cell" in err and len(err.splitlines()) == 1


def test_scene_element_must_match_the_file(files, tmp_path, capsys):
    scene = _scene(tmp_path / "s.toml", files["tet-volume"].path, "hex", ["mechanics"], ["xmin"],
                   "[load]\nT = [300.0]\n")
    assert main(["run", str(scene), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert "MeshTet1" in capsys.readouterr().err


def test_example_script_makes_the_shipped_holey_cell(tmp_path):
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("ex", root / "docs" / "examples" / "gmsh_holey_cell.py")
    ex = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ex)
    counts = ex.holey_cell(tmp_path / "cell.msh")
    made, shipped = load(tmp_path / "cell.msh"), load(root / "studies" / "holey_cell.msh")
    assert {k: len(v) for k, v in shipped.boundaries.items()} == counts
    assert np.array_equal(made.t, shipped.t) and np.allclose(made.p, shipped.p)


def test_shipped_holey_cell_scene_runs_method1(tmp_path):
    from pathlib import Path

    scene = Path(__file__).resolve().parents[1] / "studies" / "holey_cell.toml"
    assert main(["run", str(scene), "--out", str(tmp_path), "--quiet", "--set", "time.end=3e-4",
                 "--set", "output.xdmf=false", "--set", "output.figures=false"]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "ok" and s["steps"] >= 5
    # early (inflow still small, the ledger is relative to it): 1.0e-7 measured
    assert s["mass_error"] <= 1e-6
    # the bath reaches the rim of the holes first
    p = s["probes"]
    assert p["hole_x"]["stretch"] > p["centre"]["stretch"] and s["final"]["volume_ratio"] > 1.0
