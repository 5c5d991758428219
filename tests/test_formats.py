"""Packings in and out (grainlab import / export): exact round trips, independent readers, bad files."""

import json
import shutil
import subprocess

import numpy as np
import pytest

from grainlab import cli, experiments
from grainlab.io import formats, results
from grainlab.io.liggghts import read_liggghts_data, read_liggghts_dump
from grainlab.io.packing import UNITS
from grainlab.io.vtk import read_vtk
from grainlab.io.yade import read_yade

RNG = np.random.default_rng(3)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    """A sample file of 60 spheres in a box (random, non-overlapping), with a non-default density."""
    pos, radius = [], []
    while len(pos) < 60:
        c, r = RNG.uniform(0.002, 0.018, 3) * [1, 1, 1.5], RNG.uniform(1e-3, 1.7e-3)
        if all(np.linalg.norm(c - q) >= r + s for q, s in zip(pos, radius)):
            pos.append(c)
            radius.append(r)
    pos, radius = np.array(pos), np.array(radius)
    lo, hi = np.zeros(3), np.array([0.02, 0.02, 0.03])
    from grainlab.engine.walls import box

    w = box(lo, hi)
    path = tmp_path_factory.mktemp("fmt") / "s.npz"
    results.save_sample(path, dict(zip(results.SAMPLE_ARRAYS, (pos, radius, np.full(60, 2600.0), w.point, w.normal))),
                        {})
    return path


@pytest.mark.parametrize("units", ["m", "mm"])
@pytest.mark.parametrize("axis", ["z", "y"])
@pytest.mark.parametrize("fmt", formats.SPHERE_FORMATS)
def test_export_then_import_gives_back_the_same_doubles(sample, tmp_path, fmt, units, axis):
    f, back = tmp_path / f"p.{fmt}", tmp_path / "back.npz"
    experiments.export_packing(sample, fmt, f, units, axis)
    experiments.import_packing(f, fmt, back, units, axis)
    a, _ = results.load_sample(sample)
    b, meta = results.load_sample(back)
    np.testing.assert_array_equal(b["pos"], a["pos"])
    np.testing.assert_array_equal(b["radius"], a["radius"])
    np.testing.assert_array_equal(b["wall_point"], a["wall_point"])  # the box too (comment, field or own)
    if fmt == "liggghts-data":  # and the density
        np.testing.assert_array_equal(b["density"], a["density"])
    assert meta["imported"]["format"] == fmt and meta["imported"]["axis"] == axis


def test_the_axial_direction_of_the_file_becomes_z(tmp_path):
    f = tmp_path / "y.txt"
    f.write_text("#format x_y_z_r\n0.001 0.005 0.002 0.001\n0.004 0.001 0.002 0.001\n")
    experiments.import_packing(f, "yade", tmp_path / "s.npz", units="m", axis="y")
    a, _ = results.load_sample(tmp_path / "s.npz")
    np.testing.assert_array_equal(a["pos"], [[0.002, 0.001, 0.005], [0.002, 0.004, 0.001]])  # (x,y,z) → (z,x,y)


def test_vtk_polydata_is_read_by_vtk_itself_and_vtk_files_of_others_are_read(sample, tmp_path):
    vtk = pytest.importorskip("vtk")  # the dev extra installs it: VTK's own reader is the oracle
    experiments.export_packing(sample, "vtk", tmp_path / "p.vtk")
    reader = vtk.vtkPolyDataReader()
    reader.SetFileName(str(tmp_path / "p.vtk"))
    reader.Update()
    out = reader.GetOutput()
    a, _ = results.load_sample(sample)
    pos = np.array([out.GetPoint(k) for k in range(out.GetNumberOfPoints())])
    radius = np.array([out.GetPointData().GetArray("radius").GetValue(k) for k in range(len(pos))])
    np.testing.assert_array_equal(pos, a["pos"])
    np.testing.assert_array_equal(radius, a["radius"])
    assert out.GetNumberOfVerts() == len(pos)

    # files written by VTK (ASCII polydata, FIELD data) and by meshio (version-5 unstructured grid, .vtu)
    points = vtk.vtkPoints()
    points.SetDataTypeToDouble()
    radii = vtk.vtkDoubleArray()
    radii.SetName("radius")
    for p, r in zip(a["pos"], a["radius"]):
        points.InsertNextPoint(*p)
        radii.InsertNextValue(r)
    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    poly.GetPointData().AddArray(radii)
    writer = vtk.vtkPolyDataWriter()
    writer.SetFileName(str(tmp_path / "ascii.vtk"))
    writer.SetInputData(poly)
    writer.SetFileTypeToASCII()
    writer.Write()
    p = read_vtk(tmp_path / "ascii.vtk")
    reader.SetFileName(str(tmp_path / "ascii.vtk"))
    reader.Update()
    out = reader.GetOutput()  # what VTK itself reads from its file (it prints 11 significant digits)
    np.testing.assert_array_equal(p.pos, [out.GetPoint(k) for k in range(60)])
    np.testing.assert_array_equal(p.radius, [out.GetPointData().GetArray("radius").GetValue(k) for k in range(60)])
    np.testing.assert_allclose(p.pos, a["pos"], rtol=1e-10)
    import meshio

    # VTK 9 puts CELL_DATA first and METADATA (component names) after arrays; both are skipped
    cell = vtk.vtkIntArray()
    cell.SetName("cell_id")
    verts = vtk.vtkCellArray()
    for k in range(60):
        verts.InsertNextCell(1)
        verts.InsertCellPoint(k)
        cell.InsertNextValue(k)
    poly.SetVerts(verts)
    poly.GetCellData().AddArray(cell)
    named = vtk.vtkDoubleArray()
    named.SetName("velocity")
    named.SetNumberOfComponents(3)
    for c, label in enumerate("xyz"):
        named.SetComponentName(c, label)
    for _ in range(60):
        named.InsertNextTuple3(1.0, 2.0, 3.0)
    poly.GetPointData().AddArray(named)
    poly.GetPointData().AddArray(radii)
    for binary in (False, True):
        writer.SetFileName(str(tmp_path / "full.vtk"))
        writer.SetFileTypeToBinary() if binary else writer.SetFileTypeToASCII()
        writer.Write()
        text = (tmp_path / "full.vtk").read_bytes()
        assert b"CELL_DATA" in text and b"METADATA" in text
        assert text.index(b"CELL_DATA") < text.index(b"POINT_DATA")
        p = read_vtk(tmp_path / "full.vtk")
        np.testing.assert_allclose(p.radius, a["radius"], rtol=0 if binary else 1e-10)
    mesh = meshio.Mesh(a["pos"], [("vertex", np.arange(60)[:, None])], point_data={"diameter": 2 * a["radius"]})
    for name in ("m.vtk", "m.vtu"):
        mesh.write(tmp_path / name)
        p = read_vtk(tmp_path / name)
        np.testing.assert_array_equal(p.pos, a["pos"])
        np.testing.assert_array_equal(p.radius, a["radius"])


def test_a_damaged_vtu_and_scaled_dump_units(tmp_path, capsys):
    (tmp_path / "bad.vtu").write_text("<VTKFile>not really")
    code = cli.main(["import", str(tmp_path / "bad.vtu"), "--format", "vtk", "--out", str(tmp_path / "s.npz")])
    err = capsys.readouterr().err
    assert code == 2 and "not a readable VTU file" in err and len(err.strip().splitlines()) == 1
    dump = tmp_path / "d.dump"  # scaled coordinates are fractions; the radius is a length in --units
    dump.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 10\n0 10\n0 10\n"
                    "ITEM: ATOMS id xs ys zs radius\n1 0.5 0.5 0.5 1.5\n")
    p = read_liggghts_dump(dump, UNITS["mm"])
    np.testing.assert_array_equal(p.pos, [[0.005, 0.005, 0.005]])
    np.testing.assert_array_equal(p.radius, [0.0015])


def test_liggghts_files_as_liggghts_writes_them(tmp_path):
    data = tmp_path / "in.data"
    data.write_text("LIGGGHTS data file\n\n2 atoms\n1 atom types\n\n0 10 xlo xhi\n0 10 ylo yhi\n0 20 zlo zhi\n\n"
                    "Atoms # granular\n\n2 1 2.0 2500 5 5 15 0 0 0\n# a comment\n1 1 3.0 2500 5 5 4\n\n"
                    "Velocities\n\n1 0 0 0 0 0 0\n")
    p = read_liggghts_data(data, UNITS["mm"])
    np.testing.assert_array_equal(p.pos, [[0.005, 0.005, 0.004], [0.005, 0.005, 0.015]])  # sorted by atom id
    np.testing.assert_array_equal(p.radius, [0.0015, 0.001])
    np.testing.assert_array_equal(p.box[1], [0.01, 0.01, 0.02])
    np.testing.assert_array_equal(p.rows, [14, 12])
    dump = tmp_path / "d.dump"
    frame = ("ITEM: TIMESTEP\n{t}\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n0 10\n0 10\n0 20\n"
             "ITEM: ATOMS id type xs ys zs diameter\n2 1 0.5 0.5 {z} 2.0\n1 1 0.5 0.5 0.2 3.0\n")
    dump.write_text(frame.format(t=0, z=0.9) + frame.format(t=1000, z=0.75))
    p = read_liggghts_dump(dump)
    np.testing.assert_allclose(p.pos, [[5, 5, 4], [5, 5, 15]], rtol=1e-15)  # last frame, scaled coordinates
    np.testing.assert_array_equal(p.radius, [1.5, 1.0])


D = "#format x_y_z_r\n"
BAD = [
    ("table", "x,y,z\n0,0,0\n", "row 1: header 'x,y,z' lacks column r"),
    ("table", "0 0 0\n", "row 1: 3 columns, 4 needed"),
    ("table", "0.005 0.005 0.005 0.001\n0.009 0.005 0.005 -0.001\n", "row 2: radius -0.001 m: must be > 0"),
    ("table", "0.005 0.005 0.005 abc\n", "row 1: r = 'abc' is not a number"),
    ("table", "0.005 0.005 nan 0.001\n", "row 1: z = 'nan' is not finite"),
    ("table", "# nothing\n", "no bodies"),
    ("yade", D + "0.005 0.005 0.005 0.002\n0.008 0.005 0.005 0.002\n",
     "row 2: sphere overlaps the sphere of row 3 by 0.5 of the smaller radius"),
    ("yade", "#format x_y_z_r_foo\n1 1 1 1\n", "YADE format 'x_y_z_r_foo' is not one of"),
    ("liggghts-data", "title\n\n3 atoms\n\nAtoms\n\n1 1 2 2500 5 5 5\n", "1 atoms in the Atoms section, the header says 3"),
    ("liggghts-data", "title\n\n1 atoms\n", "no 'Atoms' section"),
    ("liggghts-dump", "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
                      "ITEM: ATOMS id x y z\n1 0.5 0.5 0.5\n", "ITEM: ATOMS lacks column radius (or diameter)"),
    ("vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 double\n0 0 0\n",
     "no point data 'radius' (or 'diameter'); found none"),
    ("vtk", "not vtk\n", "not a legacy VTK file"),
    ("table", "x,y,z,r\n0.005,,0.005,0.001\n", "row 2: y = '' is not a number"),  # an empty cell
    ("table", "0,005 0,005 0,005 0,001\n", "row 1: y = '005 0' is not a number"),  # decimal commas
    ("table", "1_0 0 0 1\n", "row 1: x = '1_0' is not a number"),
    ("liggghts-dump", "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n", "row 4: number of atoms '': must be an integer"),
    ("liggghts-dump", "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0\n",
     "row 7: box bounds: two numbers (lo hi) expected"),
    ("liggghts-dump", "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n"
                      "ITEM: ATOMS id x y z radius\n1 0.2 0.5 0.5 0.1\n1 0.7 0.5 0.5 0.1\n",
     "row 11: atom id 1 already used on row 10"),
    ("liggghts-data", "t\n\n1 atoms\n0 1 0 xy xz yz\n\nAtoms\n\n1 1 0.2 2500 0.5 0.5 0.5\n", "row 4: a triclinic box"),
    ("vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS abc double\n",
     "count 'abc': must be a non-negative integer"),
    ("vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 double\n0 0 0\nPOINT_DATA 1\n"
            "SCALARS radius double 1\n", "SCALARS radius: LOOKUP_TABLE line expected"),
    ("vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nSCALARS radius double 1\nLOOKUP_TABLE default\n"
            "0.1\n", "an attribute array before POINT_DATA or CELL_DATA"),
]


@pytest.mark.parametrize("fmt,content,text", BAD, ids=[t for _, _, t in BAD])
def test_bad_packing_files_exit_2_naming_file_row_and_problem(tmp_path, capsys, fmt, content, text):
    f = tmp_path / "in.txt"
    f.write_text(content)
    code = cli.main(["import", str(f), "--format", fmt, "--out", str(tmp_path / "s.npz")])
    err = capsys.readouterr().err
    assert code == 2 and text in err and f"'{f}'" in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "s.npz").exists()


@pytest.mark.parametrize("args,text", [
    (["--box", "0,0,0,0.01,0.01,0.01"], "row 2: sphere at [0.005, 0.005, 0.012] (radius 0.001) m leaves the box along z"),
    (["--box", "0,0,0,1"], "--box = '0,0,0,1': must be six numbers"),
    (["--overlap-tol", "2"], "--overlap-tol = 2.0: must be a finite number in [0, 1]"),
    (["--density=-1"], "--density = -1.0: must be a finite number in (0, inf)"),
    (["--format", "pfc"], "argument --format: invalid choice: 'pfc'"),
    (["--units", "inch"], "argument --units: invalid choice: 'inch'"),
])
def test_bad_import_options(tmp_path, capsys, args, text):
    f = tmp_path / "in.txt"
    f.write_text("0.005 0.005 0.005 0.001\n0.005 0.005 0.012 0.001\n")
    try:
        code = cli.main(["import", str(f), "--format", "table", "--out", str(tmp_path / "s.npz"), *args])
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and text in err, err


def test_an_imported_packing_runs_a_triaxial_test_and_a_run_exports(sample, tmp_path):
    experiments.export_packing(sample, "yade", tmp_path / "p.txt")
    experiments.import_packing(tmp_path / "p.txt", "yade", tmp_path / "s.npz")
    out = tmp_path / "run"
    cfg = {"p0": 50e3, "inertial_number": 1e-3, "axial_strain": 0.002, "record_every": 1e-3}
    assert experiments.run_triaxial(cfg, out, sample=tmp_path / "s.npz", progress=False)["status"] == "complete"
    info = experiments.export_packing(out, "liggghts-dump", tmp_path / "final.dump")
    assert info["n"] == 60
    p = read_liggghts_dump(tmp_path / "final.dump")
    tx = experiments.checkpoint.read_latest(out)[0]
    np.testing.assert_array_equal(p.pos, tx.sim.particles.pos)
    assert p.box[1][2] < 0.03  # the compressed box of the final state


@pytest.mark.peers
def test_yade_reads_our_export_and_we_read_yades(sample, tmp_path):
    if shutil.which("yade") is None:
        pytest.skip("YADE is not installed (apt-get install yade)")
    experiments.export_packing(sample, "yade", tmp_path / "ours.txt")
    script = tmp_path / "roundtrip.py"
    script.write_text("import sys, json\nfrom yade import ymport, export\n"
                      "O.bodies.append(ymport.textExt(sys.argv[1], format='x_y_z_r'))\n"
                      "json.dump([[*b.state.pos, b.shape.radius] for b in O.bodies], open(sys.argv[2], 'w'))\n"
                      "export.text(sys.argv[3])\n")
    r = subprocess.run(["yade", "-n", "-x", str(script), str(tmp_path / "ours.txt"), str(tmp_path / "seen.json"),
                        str(tmp_path / "theirs.txt")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    a, _ = results.load_sample(sample)
    seen = np.array(json.loads((tmp_path / "seen.json").read_text()))
    np.testing.assert_array_equal(seen[:, :3], a["pos"])  # YADE parsed our doubles exactly
    np.testing.assert_array_equal(seen[:, 3], a["radius"])
    p = read_yade(tmp_path / "theirs.txt")
    np.testing.assert_allclose(p.pos, a["pos"], rtol=5e-6)  # YADE's export.text prints 6 significant digits
    np.testing.assert_allclose(p.radius, a["radius"], rtol=5e-6)


@pytest.mark.peers
def test_the_same_drained_compression_in_grainlab_yade_and_liggghts(tmp_path):
    """300 equal spheres at 400 kPa, I = 1e-3 (10× the quasi-static default, to keep it short), to 2 %:
    q within 2 % of each peer's peak and εv within 0.05 % (the issue's bounds; measured about 0.3 % and
    0.004 % against YADE, 0.6 % and 0.02 % against LIGGGHTS)."""
    peers = [code for code in ("yade", "liggghts") if shutil.which(code)]
    if not peers:
        pytest.skip("neither YADE nor LIGGGHTS is installed (apt-get install yade liggghts)")
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "compare_triaxial", Path(__file__).parents[1] / "benchmarks" / "peers" / "compare_triaxial.py")
    compare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compare)
    report = compare.main(["--out", str(tmp_path), "--n", "300", "--porosity", "0.44", "--inertial-number", "1e-3"])
    assert sorted(report["differences"]) == sorted(peers)
    for code, d in report["differences"].items():
        assert d["max_dq_over_peak_q"] < 0.02 and d["max_dev"] < 5e-4, (code, d)
    assert (tmp_path / "comparison.png").read_bytes()[:4] == b"\x89PNG"
