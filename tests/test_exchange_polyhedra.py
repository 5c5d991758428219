"""Polyhedral packings in and out (grainlab import / export --format polyhedra): exact round trips, the axis
rotation, bad files, and the refusal to write polyhedra in a sphere format."""

import json

import numpy as np
import pytest

from grainlab import cli, experiments
from grainlab.io import results
from grainlab.io.polyhedra import BODY_COLUMNS, read_polyhedra
from grainlab.lab import preparation
from grainlab.shapes import shapefile, toyoura
from grainlab.shapes.table import ShapeTable
from grainlab.engine.simulation import Simulation
from grainlab.engine.quaternion import rotation_matrices
from grainlab.engine.state import polyhedra
from grainlab.engine.walls import box

pytestmark = pytest.mark.polyhedra  # run last, once the polyhedral kernels compiled in the background

N = 20
HI = np.array([8.5e-3, 8.5e-3, 11e-3])


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    """20 Toyoura Group 1 polyhedra on a loose lattice with random orientations, sizes and densities, in a box;
    the sample arrays as preparation.sample_arrays makes them (no compaction)."""
    rng = np.random.default_rng(7)
    table = ShapeTable.of(toyoura.group(1))
    lattice = np.array([(i, j, k) for k in range(3) for j in range(3) for i in range(3)], dtype=float)[:N]
    pos = 1.7e-3 + 2.5e-3 * lattice + rng.uniform(-2e-4, 2e-4, (N, 3))
    quat = rng.normal(size=(N, 4))
    quat /= np.linalg.norm(quat, axis=1)[:, None]
    parts = polyhedra(pos, rng.uniform(0.4e-3, 0.6e-3, N), rng.integers(0, 3, N), table,
                      density=rng.uniform(2600.0, 2700.0, N), quat=quat)
    sim = Simulation(parts, box(np.zeros(3), HI), shapes=table)
    path = tmp_path_factory.mktemp("poly") / "s.npz"
    results.save_sample(path, preparation.sample_arrays(sim), {})
    return path


def _same_arrays(a, b):
    assert set(b) == set(a)
    for k in a:
        assert b[k].dtype == a[k].dtype, k
        np.testing.assert_array_equal(b[k], a[k], err_msg=k)


@pytest.mark.parametrize("units", ["m", "mm"])
def test_export_then_import_gives_back_the_same_doubles(sample, tmp_path, units):
    f, back = tmp_path / "p.json", tmp_path / "back.npz"
    info = experiments.export_packing(sample, "polyhedra", f, units)
    assert info["n"] == N and info["shapes"] == 3
    doc = json.loads(f.read_text())
    assert doc["format"] == "grainlab-polyhedra" and doc["version"] == 1 and doc["units"] == units
    assert doc["bodies"]["columns"] == list(BODY_COLUMNS) and len(doc["bodies"]["rows"]) == N
    assert all(s["format"] == "grainlab-shape" and s["sha256"] == shapefile.checksum(s) for s in doc["shapes"])
    if units == "mm":  # lengths in the file's unit, the rest as is
        a, _ = results.load_sample(sample)
        assert doc["bodies"]["rows"][0][3] == pytest.approx(1e3 * a["pos"][0, 0], rel=1e-15)
        assert doc["box"]["hi"] == pytest.approx((1e3 * HI).tolist(), rel=1e-15)
    meta = experiments.import_packing(f, "polyhedra", back, units)
    a, _ = results.load_sample(sample)
    b, _ = results.load_sample(back)
    _same_arrays(a, b)  # pos, radius, density, walls, quat, size, shape and the whole shape table, to the bit
    assert meta["n"] == N and meta["imported"]["format"] == "polyhedra" and meta["imported"]["units"] == units
    sim = preparation.sample_simulation(b, None)  # the imported sample builds a simulation
    assert sim.rigid and sim.particles.n == N
    # (sample_simulation re-derives the templates from their vertices: radii to rounding, as for any sample)
    np.testing.assert_allclose(sim.particles.radius, a["radius"], rtol=1e-15)


@pytest.mark.parametrize("axis", ["y", "x"])
def test_the_axis_permutes_the_coordinates_and_rotates_the_orientations(sample, tmp_path, axis):
    f, back = tmp_path / "p.json", tmp_path / "back.npz"
    experiments.export_packing(sample, "polyhedra", f, "mm", axis)
    experiments.import_packing(f, "polyhedra", back, "mm", axis)
    a, _ = results.load_sample(sample)
    b, _ = results.load_sample(back)
    for k in a:
        if k != "quat":  # positions, sizes, shapes, densities, box: exact
            np.testing.assert_array_equal(b[k], a[k], err_msg=k)
    np.testing.assert_allclose(b["quat"], a["quat"], rtol=0, atol=4e-16)  # a rotation: exact to rounding

    # the file's bodies, in the file's axes, are the sample's bodies with the axes permuted back
    raw = read_polyhedra(f, "mm")
    perm = {"x": [1, 2, 0], "y": [2, 0, 1]}[axis]  # grainlab's (x, y, z) = the file's axes [perm]
    np.testing.assert_array_equal(raw.pos[:, perm], a["pos"])
    table = ShapeTable.of(raw.shapes)
    rf, rg = rotation_matrices(raw.quat), rotation_matrices(a["quat"])
    for k in range(N):
        v = table.verts[table.vstart[a["shape"][k]]:table.vstart[a["shape"][k] + 1]]
        world_file = raw.pos[k] + raw.size[k] * v @ rf[k].T
        world = a["pos"][k] + a["size"][k] * v @ rg[k].T
        np.testing.assert_allclose(world_file[:, perm], world, rtol=0, atol=1e-18)


def test_the_cli_exports_and_imports(sample, tmp_path, capsys):
    f, back = tmp_path / "p.json", tmp_path / "back.npz"
    assert cli.main(["export", str(sample), "--format", "polyhedra", "--units", "mm", "--out", str(f)]) == 0
    assert json.loads(capsys.readouterr().out)["n"] == N
    assert cli.main(["import", str(f), "--format", "polyhedra", "--units", "mm", "--out", str(back)]) == 0
    assert json.loads(capsys.readouterr().out)["n"] == N
    _same_arrays(results.load_sample(sample)[0], results.load_sample(back)[0])
    # --box replaces the file's box (in the file's units)
    assert cli.main(["import", str(f), "--format", "polyhedra", "--units", "mm", "--box=-1,-1,-1,10,10,12",
                     "--out", str(back)]) == 0
    np.testing.assert_array_equal(preparation.sample_box(results.load_sample(back)[0])[1], [0.01, 0.01, 0.012])


def _mutate(doc, what):
    rows, shapes = doc["bodies"]["rows"], doc["shapes"]
    if what == "tag":
        doc["format"] = "grainlab-sample"
    elif what == "columns":
        rows[2] = rows[2][:3]
    elif what == "size":
        rows[4][2] = -1
    elif what == "shape":
        rows[1][1] = 7
    elif what == "quat":
        rows[3][6:10] = [0, 0, 0, 0]
    elif what == "outside":
        rows[5][3] = 1.0
    elif what == "wall":  # centre inside, the body through the wall
        rows[6][3] = doc["box"]["hi"][0] - 1e-5
    elif what == "altered":
        shapes[1]["vertices"][0][0] += 1e-3
    elif what == "scaled":  # a consistent shape document (fresh checksum) of a template not at unit scale
        shapes[0]["vertices"] = [[2.0 * x for x in v] for v in shapes[0]["vertices"]]
        shapes[0]["sha256"] = shapefile.checksum(shapes[0])
    elif what == "flipped":  # one triangle turned inward, checksum renewed
        t = shapes[2]["triangles"][0]
        t[1], t[2] = t[2], t[1]
        shapes[2]["sha256"] = shapefile.checksum(shapes[2])
    elif what == "id":
        rows[8][0] = rows[9][0]
    elif what == "nan":
        rows[0][7] = "NaN"
    return doc


@pytest.mark.parametrize("what, text", [
    ("truncated", "truncated or not JSON"),
    ("tag", "format: \"grainlab-sample\": not a grainlab polyhedra file"),
    ("columns", "bodies.rows[2]: 3 columns, 11 needed"),
    ("size", "bodies.rows[4]: size = -1 m: must be > 0"),
    ("shape", "bodies.rows[1]: shape = 7: no such shape"),
    ("quat", "bodies.rows[3]: quaternion qw qx qy qz = 0 0 0 0"),
    ("outside", "bodies.rows[5]: centre x = 1.0 m is outside the box"),
    ("wall", "bodies.rows[6]: the body at"),
    ("altered", "shapes[1]: checksum mismatch"),
    ("scaled", "shapes[0]: not a normalised template"),
    ("flipped", "shapes[2]: triangles:"),
    ("id", "bodies.rows[9]: id 10 already used by bodies.rows[8]"),
    ("nan", "bodies.rows[0]: qx = \"NaN\": must be a number"),
    ("units", "units: the file's lengths are in m, but --units mm was given"),
])
def test_bad_files_exit_2_with_one_line_naming_the_file_and_the_entry(sample, tmp_path, capsys, what, text):
    good = tmp_path / "good.json"
    experiments.export_packing(sample, "polyhedra", good)
    bad = tmp_path / f"bad-{what}.json"
    if what == "truncated":
        bad.write_text(good.read_text()[: len(good.read_text()) // 2])
    elif what == "units":
        bad = good
    else:
        bad.write_text(json.dumps(_mutate(json.loads(good.read_text()), what)))
    units = "mm" if what == "units" else "m"
    assert cli.main(["import", str(bad), "--format", "polyhedra", "--units", units,
                     "--out", str(tmp_path / "s.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"grainlab: error: {str(bad)!r}: "), err
    assert text in err, err
    assert not (tmp_path / "s.npz").exists()


def test_polyhedra_and_sphere_formats_do_not_mix(sample, tmp_path, capsys):
    assert cli.main(["export", str(sample), "--format", "table", "--out", str(tmp_path / "p.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("grainlab: error: --format table: ")
    assert f"{str(sample)!r} holds {N} polyhedra" in err and err.rstrip().endswith("; use --format polyhedra")
    assert not (tmp_path / "p.csv").exists()

    spheres = tmp_path / "spheres.npz"
    w = box(np.zeros(3), np.ones(3))
    results.save_sample(spheres, dict(zip(results.SAMPLE_ARRAYS, ([[0.5, 0.5, 0.5]], [0.1], [2650.0], w.point,
                                                                  w.normal))), {})
    assert cli.main(["export", str(spheres), "--format", "polyhedra", "--out", str(tmp_path / "p.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds spheres, not polyhedra" in err
