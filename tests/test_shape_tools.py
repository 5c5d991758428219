"""Grain outlines, the lift to 3D, the shipped Toyoura shapes (Tables 1 and 2), pictures and ``grainlab shape``."""

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from grainlab.cli import main
from grainlab.shapes import outline, render, shapefile, toyoura
from grainlab.shapes.polyhedron import polyhedron

TABLE1 = {"P1": (2.3, 2.3, 1.6), "P2": (1.59, 1.59, 1.1), "P3": (1.86, 1.85, 1.3)}  # 2D image, Group 1, Group 2
TABLE2 = {"P1": (128, 252), "P2": (78, 152), "P3": (203, 402)}  # vertices, facets


@pytest.fixture(scope="module")
def shipped():
    return {name: toyoura.load(name) for name in toyoura.NAMES}


def _ellipse_polygon(a=3.0, b=1.0, n=60):
    th = 2 * np.pi * np.arange(n) / n
    return np.column_stack([a * np.cos(th), b * np.sin(th)])


def _ellipse_image(path, a=90, b=40, angle=0.5, dark=False):
    from skimage import draw, io

    img = np.zeros((260, 300), np.uint8)
    rr, cc = draw.ellipse(130, 150, b, a, shape=img.shape, rotation=angle)
    img[rr, cc] = 255
    io.imsave(str(path), 255 - img if dark else img, check_contrast=False)
    return path


# ---------------------------------------------------------------------------------------------------
# the shipped shapes
# ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("particle", toyoura.PARTICLES)
def test_shipped_shapes_match_tables_1_and_2(shipped, particle):
    ar_2d, ar_g1, ar_g2 = TABLE1[particle]
    nv, nf = TABLE2[particle]
    for group, target in ((1, ar_g1), (2, ar_g2)):
        s = shipped[toyoura.name(group, particle)]
        d = s.descriptors()
        assert abs(d["aspect_ratio"] - target) < 0.01, (s.name, d["aspect_ratio"])
        assert abs(d["n_vertices"] - nv) <= 0.1 * nv and abs(d["n_facets"] - nf) <= 0.1 * nf, (s.name, d)
        assert d["rounding"] == 0.0001 and d["L1"] >= d["L2"] >= d["L3"]
        assert d["L3"] / d["L2"] == pytest.approx(0.75, rel=0.01)  # Section 2.3
        assert s.meta["group"] == group and s.meta["target_aspect_ratio"] == target and s.meta["seed"]
        assert s.meta["grainlab_version"] and "synthetic" in s.meta["generator"]
        poly = np.array(s.meta["outline"])
        assert outline.aspect_ratio_2d(poly) == pytest.approx(ar_2d, abs=1e-9)  # the "micrograph" column
        assert s.volume == pytest.approx(4 / 3 * np.pi)


@pytest.mark.parametrize("particle", toyoura.PARTICLES)
def test_group2_shortens_l1_and_keeps_l2_l3(shipped, particle):
    g1, g2 = shipped[toyoura.name(1, particle)], shipped[toyoura.name(2, particle)]
    x = g2.meta["group1_x_scale"]
    assert 0.5 < x < 1
    # both are at unit volume-equivalent radius: scaling Group 1 along L1 by x scales its volume by x, so
    # Group 2's lengths times x^(1/3) are in Group 1's unit
    s = x ** (1 / 3)
    L1a, L2a, L3a = g1.dims
    L1b, L2b, L3b = (s * L for L in g2.dims)
    assert L2b == pytest.approx(L2a, rel=0.01) and L3b == pytest.approx(L3a, rel=0.01)
    assert L1b < L1a and L1b == pytest.approx(x * L1a, rel=0.01)
    assert g2.aspect_ratio == pytest.approx(TABLE1[particle][2], abs=0.01)
    assert g2.verts.shape == g1.verts.shape and g2.tris.shape == g1.tris.shape
    assert g2.sphericity > g1.sphericity  # Fig. 3: Group 2 (lower aspect ratio) is more spherical


# The build runs eigen-decompositions and hulls through LAPACK, whose kernels differ in the last bits
# between CPUs (seen: up to 1.1e-15 on these unit-size shapes, a few ulps); 1e-12 leaves a margin of 1000×
# and is far below any length the shapes carry (their rounding is 1e-4).
BUILD_RTOL = 1e-12


def _same_document(fresh, stored, where=""):
    """Equal JSON documents: text, integers and structure exactly, floats within BUILD_RTOL."""
    if isinstance(stored, dict):
        assert sorted(fresh) == sorted(stored), where
        for k in stored:
            _same_document(fresh[k], stored[k], f"{where}.{k}")
    elif isinstance(stored, list):
        assert len(fresh) == len(stored), where
        for i, (a, b) in enumerate(zip(fresh, stored)):
            _same_document(a, b, f"{where}[{i}]")
    elif isinstance(stored, float):
        assert fresh == pytest.approx(stored, rel=BUILD_RTOL, abs=BUILD_RTOL), where
    else:
        assert fresh == stored and type(fresh) is type(stored), where


def test_build_reproduces_the_shipped_files(tmp_path, shipped):
    version = shipped["toyoura-g1-P1"].meta["grainlab_version"]  # the version that wrote them
    paths = toyoura.build(tmp_path, version=version)
    assert sorted(p.name for p in paths) == sorted(f"{n}.json" for n in toyoura.NAMES)
    for p in paths:
        with open(p) as f:
            fresh = json.load(f)
        with (toyoura.data_dir() / p.name).open() as f:
            stored = json.load(f)
        assert stored["sha256"] == shapefile.checksum(stored) and fresh["sha256"] == shapefile.checksum(fresh), p.name
        _same_document({k: v for k, v in fresh.items() if k != "sha256"},
                       {k: v for k, v in stored.items() if k != "sha256"}, p.name)


def test_load_names_and_groups(shipped):
    assert toyoura.load("g2/P3").name == toyoura.load("toyoura-g2-P3").name == "toyoura-g2-P3"
    assert toyoura.load("p1").name == "toyoura-g1-P1"
    g = toyoura.group(2)
    assert [s.name for s in g] == ["toyoura-g2-P1", "toyoura-g2-P2", "toyoura-g2-P3"]
    r = toyoura.group(1, rounding=0.01)
    assert all(s.rounding == 0.01 for s in r)
    assert r[0].aspect_ratio < shipped["toyoura-g1-P1"].aspect_ratio  # the sweep adds 2r to every width
    with pytest.raises(ValueError, match="not a built-in shape"):
        toyoura.load("P4")
    with pytest.raises(ValueError, match="must be 1 or 2"):
        toyoura.group(3)


# ---------------------------------------------------------------------------------------------------
# outlines and the lift
# ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("dark", [False, True])
def test_outline_from_an_ellipse_image_has_its_aspect_ratio(tmp_path, dark):
    path = _ellipse_image(tmp_path / "grain.png", a=90, b=40, angle=0.5, dark=dark)
    poly = outline.outline_from_image(path)
    assert outline.aspect_ratio_2d(poly) == pytest.approx(90 / 40, rel=0.02)
    assert outline.signed_area(poly) == pytest.approx(np.pi * 90 * 40, rel=0.02)


def test_aspect_ratio_2d_is_along_the_principal_axes():
    rect = np.array([[0, 0], [4.0, 0], [4, 1], [0, 1]])
    c, s = np.cos(0.7), np.sin(0.7)
    turned = rect @ np.array([[c, s], [-s, c]]) + [5.0, -2.0]
    assert outline.aspect_ratio_2d(turned) == pytest.approx(4.0)
    assert outline.aspect_ratio_2d(_ellipse_polygon(3, 1, 400)) == pytest.approx(3.0, rel=1e-4)


@pytest.mark.parametrize("ratio", [0.75, 0.5])
def test_lift_gives_l3_over_l2_and_the_vertex_budget(ratio):
    poly = _ellipse_polygon(2.0, 1.0, 300)
    for n in (78, 128, 203):
        shape = polyhedron(outline.lift(poly, ratio, n), 0.0001)
        L1, L2, L3 = shape.dims
        assert L3 / L2 == pytest.approx(ratio, rel=0.02)
        assert L1 / L2 == pytest.approx(2.0, rel=0.02)
        assert abs(shape.verts.shape[0] - n) <= 0.1 * n and abs(shape.tris.shape[0] - (2 * n - 4)) <= 0.1 * n


def test_lift_few_corners_and_bad_values():
    square = np.array([[0, 0], [1.0, 0], [1, 1], [0, 1]])
    for n in (4, 12, 40):
        v = polyhedron(outline.lift(square, 0.75, n), 0.0001).verts.shape[0]
        assert abs(v - n) <= 0.1 * n
    with pytest.raises(ValueError, match="l3_over_l2"):
        outline.lift(square, 1.5)
    with pytest.raises(ValueError, match="n_vertices"):
        outline.lift(square, 0.75, 3)


def test_read_polygon_csv_forms_and_errors(tmp_path):
    pts = _ellipse_polygon(2, 1, 12)
    (tmp_path / "h.csv").write_text("# grain 7\nid,y,x\n" + "".join(f"{i},{y},{x}\n" for i, (x, y) in enumerate(pts)))
    (tmp_path / "n.csv").write_text("".join(f"{x} {y}\n" for x, y in pts[::-1]))  # clockwise, no header
    a, b = outline.read_polygon_csv(tmp_path / "h.csv"), outline.read_polygon_csv(tmp_path / "n.csv")
    assert a.shape == b.shape == (12, 2) and outline.signed_area(a) > 0 and outline.signed_area(b) > 0
    bad = {"two.csv": ("x,y\n0,0\n1,1\n0,0\n", "2 distinct point"),
           "line.csv": ("0,0\n1,1\n2,2\n3,3\n", "collinear"),
           "bow.csv": ("0,0\n1,1\n1,0\n0,1\n", "intersects itself"),
           "text.csv": ("x,y\n0,a\n", "must be numbers"),
           "empty.csv": ("# nothing\n", "no points")}
    for name, (text, msg) in bad.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(ValueError, match=msg) as e:
            outline.read_polygon_csv(tmp_path / name)
        assert name in str(e.value) and "\n" not in str(e.value)


def test_bad_images_name_the_file(tmp_path):
    from skimage import draw, io

    two = np.zeros((200, 300), np.uint8)
    for c in (80, 220):
        rr, cc = draw.disk((100, c), 40)
        two[rr, cc] = 255
    io.imsave(str(tmp_path / "two.png"), two, check_contrast=False)
    io.imsave(str(tmp_path / "blank.png"), np.zeros((40, 40), np.uint8), check_contrast=False)
    (tmp_path / "junk.png").write_bytes(b"not an image")
    for name, msg in (("two.png", "grains of similar size"), ("blank.png", "uniform"), ("junk.png", "cannot read"),
                      ("missing.png", "no such image")):
        with pytest.raises(ValueError, match=msg) as e:
            outline.outline_from_image(tmp_path / name)
        assert name in str(e.value) and "\n" not in str(e.value)


# ---------------------------------------------------------------------------------------------------
# pictures
# ---------------------------------------------------------------------------------------------------

def test_pictures_are_pngs_and_fast(tmp_path, shipped):
    s = shipped["toyoura-g1-P3"]
    for f, args in ((render.render, (s,)), (render.render_roundings, (s,)),
                    (render.render_group, (toyoura.group(1),))):
        path = tmp_path / f"{f.__name__}.png"
        t = time.perf_counter()
        f(*args, path)
        assert time.perf_counter() - t < 3.0
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------------------------------
# grainlab shape
# ---------------------------------------------------------------------------------------------------

def _run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse errors
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_from_outline_csv_and_image(tmp_path, capsys):
    csv = tmp_path / "grain.csv"
    csv.write_text("x,y\n" + "".join(f"{x},{y}\n" for x, y in _ellipse_polygon(2.0, 1.0, 80)))
    rc, out, err = _run(["shape", "from-outline", str(csv), "--out", str(tmp_path / "g.json"), "--vertices", "78"],
                        capsys)
    assert rc == 0, err
    line = json.loads(out)
    assert line["n_vertices"] == 78 and line["n_facets"] == 152
    assert line["aspect_ratio"] == pytest.approx(2.0, rel=0.03) and 0.7 < line["sphericity"] < 1
    shape = shapefile.load(tmp_path / "g.json")
    assert shape.name == "grain" and shape.meta["l3_over_l2"] == 0.75
    assert (tmp_path / "g.png").read_bytes()[:4] == b"\x89PNG"

    img = _ellipse_image(tmp_path / "grain.png", a=80, b=50)
    rc, out, err = _run(["shape", "from-outline", str(img), "--out", str(tmp_path / "i.json"), "--picture",
                         str(tmp_path / "pic.png"), "--l3-l2", "0.6", "--rounding", "0.01", "--name", "G"], capsys)
    assert rc == 0, err
    line = json.loads(out)
    assert line["aspect_ratio"] == pytest.approx(1.6, rel=0.03) and line["n_vertices"] == 128
    shape = shapefile.load(tmp_path / "i.json")
    assert shape.name == "G" and shape.rounding == 0.01 and (tmp_path / "pic.png").exists()
    assert shape.dims[2] / shape.dims[1] == pytest.approx(0.6, rel=0.03)


def test_cli_hull_option(tmp_path, capsys):
    star = tmp_path / "notch.csv"
    star.write_text("0,0\n2,0\n1,0.5\n2,2\n0,2\n")
    rc, out, err = _run(["shape", "from-outline", str(star), "--out", str(tmp_path / "n.json")], capsys)
    assert rc == 2 and "not convex" in err and "--hull" in err and len(err.strip().splitlines()) == 1
    rc, out, err = _run(["shape", "from-outline", str(star), "--out", str(tmp_path / "n.json"), "--hull"], capsys)
    assert rc == 0 and json.loads(out)["aspect_ratio"] == pytest.approx(1.0, abs=0.02)


def test_cli_show_and_list(tmp_path, capsys):
    rc, out, err = _run(["shape", "show", "g1/P2", "--out", str(tmp_path / "p2.png")], capsys)
    assert rc == 0, err
    assert json.loads(out)["roundings"] == [0.0001, 0.01, 0.5]
    assert (tmp_path / "p2.png").read_bytes()[:4] == b"\x89PNG"
    path = tmp_path / "mine.json"
    shapefile.save(toyoura.load("P1"), path)
    rc, out, err = _run(["shape", "show", str(path), "--out", str(tmp_path / "m.png"), "--roundings", "0.001,0.2"],
                        capsys)
    assert rc == 0 and (tmp_path / "m.png").exists()
    rc, out, err = _run(["shape", "list"], capsys)
    assert rc == 0
    rows = out.strip().splitlines()
    assert len(rows) == 7 and "L1/L2" in rows[0] and "psi" in rows[0]
    assert [r.split()[0] for r in rows[1:]] == list(toyoura.NAMES)
    assert rows[1].split()[2:4] == ["128", "252"]


@pytest.fixture
def bad_inputs(tmp_path):
    good = tmp_path / "ok.csv"
    good.write_text("".join(f"{x},{y}\n" for x, y in _ellipse_polygon(2, 1, 30)))
    (tmp_path / "line.csv").write_text("0,0\n1,1\n2,2\n")
    (tmp_path / "cross.csv").write_text("0,0\n1,1\n1,0\n0,1\n")
    (tmp_path / "junk.png").write_bytes(b"\x89PNG but not really")
    shape = tmp_path / "s.json"
    shapefile.save(toyoura.load("P2"), shape)
    text = shape.read_text()
    (tmp_path / "cut.json").write_text(text[: len(text) // 2])
    (tmp_path / "edit.json").write_text(text.replace('"rounding": 0.0001', '"rounding": 0.0002', 1))
    return tmp_path


@pytest.mark.parametrize("args,text", [
    (["ok.csv", "--l3-l2", "0"], "--l3-l2 = '0': must be a number in (0, 1]"),
    (["ok.csv", "--l3-l2", "1.2"], "--l3-l2 = '1.2'"),
    (["ok.csv", "--vertices", "3"], "--vertices = '3': must be an integer in [4, 5000]"),
    (["ok.csv", "--vertices", "5001"], "--vertices = '5001'"),
    (["ok.csv", "--vertices", "many"], "--vertices = 'many'"),
    (["ok.csv", "--rounding", "0"], "--rounding = '0': must be a number in (0, 1)"),
    (["ok.csv", "--rounding", "1"], "--rounding = '1'"),
    (["missing.csv"], "cannot read"),
    (["junk.png"], "cannot read the image"),
    (["line.csv"], "collinear"),
    (["cross.csv"], "intersects itself"),
    (["ok.dat"], "unknown outline file type"),
    (["show", "cut.json"], "truncated"),
    (["show", "edit.json"], "checksum mismatch"),
    (["show", "P7"], "not a built-in shape"),
    (["show", "P1", "--roundings", "0.5,1"], "--roundings"),
])
def test_cli_bad_input_exits_2_with_one_line(bad_inputs, capsys, monkeypatch, args, text):
    monkeypatch.chdir(bad_inputs)
    if args[0] == "show":
        argv = ["shape", "show", *args[1:], "--out", "x.png"]
    else:
        argv = ["shape", "from-outline", *args, "--out", "x.json"]
    rc, out, err = _run(argv, capsys)
    assert rc == 2
    assert text in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (bad_inputs / "x.json").exists() and not (bad_inputs / "x.png").exists()


def test_cli_subprocess_altered_file(bad_inputs):
    r = subprocess.run([sys.executable, "-m", "grainlab", "shape", "show", str(bad_inputs / "edit.json"), "--out",
                        str(bad_inputs / "x.png")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "checksum mismatch" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
