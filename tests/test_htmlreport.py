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
    assert len(imgs) == len(list(run_dir.glob("*.png")))  # every plot, the sample image included
    s = json.loads((run_dir / "summary.json").read_text())
    assert "<title>run: complete</title>" in text
    assert f"{s['peak']['q_kPa']:.4g}" in text and f"{s['initial']['void_ratio']:.4g}" in text
    for section in ("Inputs", "Initial state", "Peak", "Final", "Fabric", "Run times", "Environment", "Plots"):
        assert f"<h2>{section}" in text
    assert "<details><summary>history.csv: 6 rows</summary>" in text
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
    assert "<h2>Lab comparison" in text and "12.5" in text and "0.05556" in text
    assert "The plots below overlay the lab curves" in text
    lab.unlink()
    assert "no longer at that path" in htmlreport.write_report(run).read_text()


def test_run_page_before_any_result(run_dir, tmp_path):
    run = tmp_path / "just-started"
    run.mkdir()
    shutil.copy(run_dir / "run.json", run)
    (run / "history.csv").write_text((run_dir / "history.csv").read_text().splitlines()[0] + "\n")
    text = htmlreport.write_report(run).read_text()
    assert "<title>just-started: running or stopped (no summary.json)</title>" in text
    assert "No summary.json" in text and "No plots yet." in text and "No history.csv yet." in text
    assert "<b>preset</b></td><td>paper-spheres" in text  # the inputs, from run.json


def test_sweep_page_links_runs_and_escapes_errors(sweep_dir):
    page = htmlreport.write_report(sweep_dir)
    text = page.read_text()
    assert len(_check_self_contained(text)) == 2  # the overview and the run times
    assert "<title>sweep demo</title>" in text and "2 complete, 1 failed, 1 interrupted, 0 pending" in text
    assert EVIL not in text and "<script>" not in text and html.escape(EVIL) in text
    for name in RUNS[:3]:  # the failed run has no folder, so no page and no link
        assert f'<a href="runs/{quote(name)}/report.html">' in text
        assert (sweep_dir / "runs" / name / "report.html").is_file()
    assert f"runs/{RUNS[3]}/report.html" not in text
    killed = (sweep_dir / "runs" / RUNS[2] / "report.html").read_text()
    assert "No summary.json" in killed and "history.csv: 6 rows" in killed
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
                                                    "verdict": "holds", "verdict_text": "agrees"}))
    (folder / "data.csv").write_text("e0,peak_q_kPa\n0.79,1949.2\n")
    (folder / "calibration.json").write_text(json.dumps({"best": {"mu_r": 0.3963}, "best_objective": 0.00498,
                                                         "target": "fig8", "best_by_generation": [0.1, 0.00498],
                                                         "history": [{"trial": 1}]}))
    text = htmlreport.write_report(folder).read_text()
    assert text.index("Paper figure fig8") < text.index("Calibration") < text.index("<h1>Sweep")
    assert "q rises as &lt;e0&gt; falls" in text and "agrees" in text and "-3.2" in text
    assert "<b>target</b>" in text and "<b>history</b>" not in text  # a list of tables: in trials.csv
    assert "<b>best: mu_r</b>" in text and "0.3963" in text
    assert "0.1, 0.00498" in text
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
    assert browser.execute_script("return document.images.length") >= 6 and _broken_images(browser) == []
    browser.find_element(By.LINK_TEXT, "demo").click()  # back to the sweep
    assert browser.title == "sweep demo"
