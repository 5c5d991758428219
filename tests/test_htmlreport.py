"""The HTML report of a run and of a sweep: self-contained, escaped, and rendered by a real headless
browser (skipped where selenium, chromium or chromedriver is absent)."""

import html
import json
import re
import shutil
from pathlib import Path
from urllib.parse import quote, unquote

import pytest

from grainlab import experiments
from grainlab.studies import htmlreport

CFG = {"preset": "paper-spheres", "n": 400, "psd": "uniform-1.7", "porosity": 0.44, "p0": 400e3,
       "axial_strain": 0.01, "record_every": 0.002}
CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
EVIL = "boom <script>alert(1)</script> & more"
RUNS = ("n=400_seed=1-ab12cd34", "n=400_seed=2-cd34ef56", "n=400_seed=3-ef56ab12", "n=400_seed=4-00000000")
NBSP = "\u00a0"  # between a value and its unit


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """One real 400-sphere drained compression to 1 % axial strain."""
    out = tmp_path_factory.mktemp("run") / "run"
    experiments.run_triaxial(CFG, out, progress=False)
    return out


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("*.npz", "*.vtk", "report.html"))
    return dst


@pytest.fixture(scope="module")
def sweep_dir(run_dir, tmp_path_factory):
    """A sweep by hand: two complete runs (copies of the real one), one killed run (no summary.json) and
    one failed run without a folder, whose error holds markup."""
    sweep = tmp_path_factory.mktemp("sweep") / "demo"
    (sweep / "runs").mkdir(parents=True)
    for name in RUNS[:2]:
        _copy(run_dir, sweep / "runs" / name)
    killed = _copy(run_dir, sweep / "runs" / RUNS[2])
    (killed / "summary.json").unlink()
    s = json.loads((run_dir / "summary.json").read_text())
    info = {"format": "grainlab-sweep", "version": 1, "name": "demo", "runs": 4,
            "counts": {"complete": 2, "failed": 1, "interrupted": 1, "pending": 0}, "wall_clock_s": 21.5,
            "scheduler": "local", "workers": 2, "varied": ["seed"], "started": "2024-05-01T10:00:00",
            "finished": "2024-05-01T10:00:21"}
    (sweep / "sweep.json").write_text(json.dumps(info))
    head = "run,folder,status,error,seed,e0,peak_q_kPa,steps,run_wall_clock_s,resumes\n"
    rows = [f"{RUNS[0]},runs/{RUNS[0]},complete,,1,{s['initial']['void_ratio']},{s['peak']['q_kPa']},"
            f"{s['steps']},{s['wall_clock_s']},0",
            f"{RUNS[1]},runs/{RUNS[1]},complete,,2,{s['initial']['void_ratio']},{s['peak']['q_kPa']},"
            f"{s['steps']},7.5,0",
            f"{RUNS[2]},runs/{RUNS[2]},interrupted,,3,,,,,",
            f"{RUNS[3]},runs/{RUNS[3]},failed,\"{EVIL}\",4,,,,,"]
    (sweep / "table.csv").write_text(head + "\n".join(rows) + "\n")
    return sweep


def _check_self_contained(text: str) -> list:
    """The <img> tags of a page, after checking that it needs nothing from outside."""
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:|//)""", text, re.I)
    assert "<script" not in text.lower() and "<link" not in text.lower() and "@import" not in text
    imgs = re.findall(r"<img\b[^>]*>", text)
    assert imgs and all('src="data:image/png;base64,' in i for i in imgs)
    return imgs


def test_run_page_is_self_contained_and_shows_the_results(run_dir):
    page = htmlreport.write_report(run_dir)
    assert page == run_dir / "report.html"
    text = page.read_text()
    imgs = _check_self_contained(text)
    # the curves drawn from the history in the field's units, the others, and the sample image
    assert [re.search(r'alt="([^"]*)"', i)[1] for i in imgs] == ["q against εa, εv against εa and q against p′",
                                                                 "void ratio, coordination and fabric (and Δu)",
                                                                 "sample.png"]
    s = json.loads((run_dir / "summary.json").read_text())
    assert "<title>run: complete</title>" in text
    # the results first, then the curves, the details, and the inputs last
    order = ["<h2>Results", "<h2>Curves", "<h2>Initial state", "<h2>Peak", "<h2>Final", "<h2>Fabric",
             "<h2>More curves", "<h2>Sample", "<h2>Run times", "<h2>Environment", "<h2>History", "<h2>Inputs"]
    assert [text.index(h) for h in order] == sorted(text.index(h) for h in order)
    headline = text[text.index('<section id="headline">'):text.index('<section id="curves">')]
    peak, final = s["peak"], s["final"]
    assert f"{s['initial']['void_ratio']:.4g}<" in headline
    assert f"{peak['q_kPa']:.4g}{NBSP}kPa" in headline and f"{peak['friction_angle_deg']:.4g}°" in headline
    assert f"at εa = {100 * peak['axial_strain']:.4g}{NBSP}%" in headline
    assert f"at εa = {100 * peak['friction_angle_axial_strain']:.4g}{NBSP}%" in headline
    assert f"{100 * final['volumetric_strain']:.4g}{NBSP}%" in headline
    assert "drained-compression, p0 = 400" in headline and "400 grains (spheres), preset paper-spheres" in headline
    # the inputs keep their names, their values in kPa, MPa and %, dimensionless ones plain
    for key, shown in (("p0", f"400{NBSP}kPa"), ("emod", f"450{NBSP}MPa"), ("axial_strain", f"1{NBSP}%"),
                       ("record_every", f"0.2{NBSP}%"), ("density", f"2650{NBSP}kg/m³"), ("porosity", "0.44"),
                       ("mu_r", "0.38"), ("n", "400")):
        assert f"<b>{key}</b></td><td>{shown}</td>" in text, key
    assert f"<b>p′ (mean effective stress)</b></td><td>{s['initial']['p_kPa']:.4g}{NBSP}kPa" in text
    assert f"<b>friction_angle_deg</b></td><td>{final['friction_angle_deg']:.4g}°" in text
    assert f"<b>wall clock</b></td><td>{s['wall_clock_s']:.4g}{NBSP}s" in text
    assert "<details><summary>history.csv: 6 rows</summary>" in text
    assert "<th>axial_strain (%)</th><th>volumetric_strain (%)</th><th>q_kPa (kPa)</th>" in text
    assert "Lab comparison" not in text


def test_lab_comparison_table_and_note(run_dir, tmp_path):
    run = _copy(run_dir, tmp_path / "lab-run")
    lab = tmp_path / "lab.csv"
    lab.write_text("axial_strain,q_kPa\n0,0\n0.01,900\n")
    s = json.loads((run / "summary.json").read_text())
    s["lab"] = {"file": str(lab), "q_kPa": {"rms": 12.5, "end": {"axial_strain": 0.01, "model": 950.0,
                                                               "lab": 900.0, "error": 50.0},
                                           "peak": {"model": 950.0, "model_axial_strain": 0.01, "lab": 900.0,
                                                    "lab_axial_strain": 0.01, "error": 50.0,
                                                    "relative_error": 50 / 900}}}
    (run / "summary.json").write_text(json.dumps(s))
    r = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps({**r, "lab": str(lab)}))
    text = htmlreport.write_report(run).read_text()
    assert "<h2>Lab comparison" in text and f"<td>12.5{NBSP}kPa</td>" in text and f"<td>5.556{NBSP}%</td>" in text
    assert f"<td>950{NBSP}kPa</td>" in text and f"<td>1{NBSP}%</td>" in text
    assert "The curves above overlay the lab curves" in text
    lab.unlink()
    assert "no longer at that path" in htmlreport.write_report(run).read_text()


def test_run_page_before_any_result(run_dir, tmp_path):
    run = tmp_path / "just-started"
    run.mkdir()
    shutil.copy(run_dir / "run.json", run)
    (run / "history.csv").write_text((run_dir / "history.csv").read_text().splitlines()[0] + "\n")
    text = htmlreport.write_report(run).read_text()
    assert "<title>just-started: running or stopped (no summary.json)</title>" in text
    assert "No summary.json" in text and "No results yet." in text and "No curves yet" in text
    assert "No history.csv yet." in text
    assert "<b>preset</b></td><td>paper-spheres" in text  # the inputs, from run.json


def test_sweep_page_links_runs_and_escapes_errors(sweep_dir):
    page = htmlreport.write_report(sweep_dir)
    text = page.read_text()
    assert len(_check_self_contained(text)) == 2  # the overview and the run times
    assert "<title>sweep demo</title>" in text and "2 complete, 1 failed, 1 interrupted, 0 pending" in text
    assert f"<b>wall clock</b></td><td>21.5{NBSP}s</td>" in text
    assert "<th>peak_q_kPa (kPa)</th><th>steps</th><th>run_wall_clock_s (s)</th>" in text and "<td>7.5</td>" in text
    assert EVIL not in text and "<script>" not in text and html.escape(EVIL) in text
    for name in RUNS[:3]:  # the failed run has no folder, so no page and no link
        assert f'<a href="runs/{quote(name)}/report.html">' in text
        assert (sweep_dir / "runs" / name / "report.html").is_file()
    assert f"runs/{RUNS[3]}/report.html" not in text
    killed = (sweep_dir / "runs" / RUNS[2] / "report.html").read_text()
    assert "No summary.json" in killed and "history.csv: 6 rows" in killed
    s = json.loads((sweep_dir / "runs" / RUNS[0] / "summary.json").read_text())  # the same history, so the same peak
    assert "So far, from history.csv" in killed and f"{s['peak']['q_kPa']:.4g}{NBSP}kPa" in killed
    _check_self_contained(killed)
    # a page written elsewhere links to the run pages from there
    elsewhere = htmlreport.write_report(sweep_dir, out=sweep_dir / "runs" / "index.html").read_text()
    assert f'<a href="{quote(RUNS[0])}/report.html">' in elsewhere


def test_figure_and_calibration_sections(sweep_dir, tmp_path):
    folder = tmp_path / "fig8"
    shutil.copytree(sweep_dir, folder, ignore=shutil.ignore_patterns("report.html"))
    for name in ("figure.png", "fit.png"):
        shutil.copy(sweep_dir / "runs" / RUNS[0] / "q_axial_strain.png", folder / name)
    (folder / "figure.json").write_text(json.dumps({"figure": "fig8", "caption": "Peak q against e0", "section": "3.1",
                                                    "statement": "q rises as <e0> falls", "slope": -3.2,
                                                    "peak_q_kPa": {"e0 = 0.79": 1949.2},
                                                    "verdict": "holds", "verdict_text": "agrees"}))
    (folder / "data.csv").write_text("e0,peak_q_kPa\n0.79,1949.2\n")
    (folder / "calibration.json").write_text(json.dumps({"best": {"mu_r": 0.3963}, "best_objective": 0.00498,
                                                         "target": "fig8", "best_by_generation": [0.1, 0.00498],
                                                         "test": {"p0": 400e3, "axial_strain": 0.2},
                                                         "history": [{"trial": 1}]}))
    text = htmlreport.write_report(folder).read_text()
    assert text.index("Paper figure fig8") < text.index("Calibration") < text.index("<h1>Sweep")
    assert "q rises as &lt;e0&gt; falls" in text and "agrees" in text and "-3.2" in text
    assert "<b>target</b>" in text and "<b>history</b>" not in text  # a list of tables: in trials.csv
    assert "<b>best: mu_r</b>" in text and "0.3963" in text
    assert "0.1, 0.00498" in text
    assert "<th>e0</th><th>peak_q_kPa (kPa)</th>" in text and "<td>1949</td>" in text  # data.csv
    assert f"<b>peak_q_kPa: e0 = 0.79</b></td><td>1949{NBSP}kPa" in text  # measured, in its unit
    assert f"<b>test: p0</b></td><td>400{NBSP}kPa" in text and f"<b>test: axial_strain</b></td><td>20{NBSP}%" in text
    imgs = _check_self_contained(text)  # figure.png in the figure, fit.png in the calibration, 2 sweep figures
    assert [re.search(r'alt="([^"]*)"', i)[1] for i in imgs][:2] == ["figure.png", "fit.png"] and len(imgs) == 4


def test_bad_input_names_the_folder(tmp_path, run_dir):
    file = tmp_path / "file.txt"
    file.write_text("x")
    with pytest.raises(ValueError, match=r"file\.txt.*not a folder"):
        htmlreport.write_report(file)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"empty'.*neither a run folder"):
        htmlreport.write_report(tmp_path / "empty")
    bad = _copy(run_dir, tmp_path / "bad-run")
    (bad / "summary.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"bad-run.*summary\.json is not readable JSON"):
        htmlreport.write_report(bad)
    sweep = tmp_path / "bad-sweep"
    sweep.mkdir()
    (sweep / "sweep.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"bad-sweep.*sweep\.json is not a JSON object"):
        htmlreport.write_report(sweep)
    assert not (bad / "report.html").exists() and not (sweep / "report.html").exists()


@pytest.fixture
def browser():
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    from selenium.webdriver.chrome.service import Service

    for exe in (CHROMIUM, CHROMEDRIVER):
        if not exe.is_file():
            pytest.skip(f"{exe} is not installed")
    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu"):
        options.add_argument(arg)
    options.binary_location = str(CHROMIUM)
    driver = webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
    try:
        yield driver
    finally:
        driver.quit()


def _broken_images(driver) -> list:
    return driver.execute_script("return Array.from(document.images)"
                                 ".filter(i => !i.complete || i.naturalWidth === 0).map(i => i.alt)")


def test_sweep_page_in_a_headless_browser(sweep_dir, browser):
    from selenium.webdriver.common.by import By

    page = htmlreport.write_report(sweep_dir)
    browser.get(page.as_uri())
    assert browser.title == "sweep demo"
    assert browser.execute_script("return document.images.length") == 2 and _broken_images(browser) == []
    assert len(browser.find_elements(By.CSS_SELECTOR, "#runs tbody tr")) == len(RUNS)
    assert "<script>alert(1)</script>" in browser.find_element(By.TAG_NAME, "body").text  # shown, not run
    browser.find_element(By.LINK_TEXT, RUNS[0]).click()
    assert browser.title == f"{RUNS[0]}: complete"
    assert unquote(browser.current_url) == unquote((sweep_dir / "runs" / RUNS[0] / "report.html").as_uri())
    assert browser.execute_script("return document.images.length") == 3 and _broken_images(browser) == []
    assert "kPa" in browser.find_element(By.ID, "headline").text  # the run's own page, its results first
    browser.find_element(By.LINK_TEXT, "demo").click()  # back to the sweep
    assert browser.title == "sweep demo"


def test_run_page_in_a_headless_browser(run_dir, browser):
    """The page as a browser lays it out: the results above the figures, the figures above the inputs,
    every value with its unit."""
    from selenium.webdriver.common.by import By

    browser.get(htmlreport.write_report(run_dir).as_uri())
    assert browser.title == "run: complete" and _broken_images(browser) == []
    top = browser.execute_script(
        "const box = id => document.getElementById(id).getBoundingClientRect();"
        "const imgs = Array.from(document.images).map(i => i.getBoundingClientRect());"
        "return {headline: box('headline'), curves: box('curves'), inputs: box('inputs'),"
        " first_img: Math.min(...imgs.map(r => r.top)), last_img: Math.max(...imgs.map(r => r.bottom))};")
    assert top["headline"]["bottom"] <= top["curves"]["top"] < top["curves"]["bottom"] <= top["inputs"]["top"]
    assert top["headline"]["bottom"] <= top["first_img"] and top["last_img"] <= top["inputs"]["top"]
    assert len(browser.find_elements(By.CSS_SELECTOR, "#curves img")) == 1
    cards = {c.find_element(By.CLASS_NAME, "what").text: c.find_element(By.CLASS_NAME, "value").text.replace(NBSP, " ")
             for c in browser.find_elements(By.CSS_SELECTOR, "#headline .card")}
    assert list(cards) == ["e0 (after consolidation)", "peak q", "peak φ′", "εv at the end (contraction > 0)"]
    assert re.fullmatch(r"0\.\d+", cards["e0 (after consolidation)"])
    assert re.fullmatch(r"\d+(\.\d+)? kPa", cards["peak q"]) and re.fullmatch(r"\d+(\.\d+)?°", cards["peak φ′"])
    assert re.fullmatch(r"-?\d+(\.\d+)?(e-\d+)? %", cards["εv at the end (contraction > 0)"])
    ats = [a.text.replace(NBSP, " ") for a in browser.find_elements(By.CSS_SELECTOR, "#headline .card .at")]
    assert all(re.fullmatch(r"at εa = \d+(\.\d+)? %", a) for a in ats[1:]), ats
    inputs = {}
    for row in browser.find_elements(By.CSS_SELECTOR, "#inputs tr"):
        key, value = (td.text.replace(NBSP, " ") for td in row.find_elements(By.TAG_NAME, "td"))
        inputs[key] = value
    assert inputs["p0"] == "400 kPa" and inputs["emod"] == "450 MPa" and inputs["axial_strain"] == "1 %"
    assert inputs["porosity"] == "0.44" and inputs["preset"] == "paper-spheres"
