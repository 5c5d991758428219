"""Reference curves of Toyoura sand that ship with grainlab: the Dafalias–Manzari (2004) model ("DM04").

The lab curves of the paper's figures (Fukushima & Tatsuoka 1984, Yoshimine 2013) are not available here.
In their place, ``data/reference/`` holds the DM04 bounding-surface model with its published Toyoura
constants, run at the paper's test conditions by ``benchmarks/reference/dm04_toyoura.py`` (the model's
triaxial form at one stress point, checked against OpenSees in compression): a model calibrated on
Toyoura lab tests, not a measurement. Each CSV is a lab file (``--lab``); the summary
gives each curve's peak q, φ′, εv at 20 %, smallest p′ and q at 15 %, and Bolton's (1986) peak φ′ for each
drained state.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

from grainlab.experiments import report

DIR = Path(__file__).resolve().parents[1] / "data" / "reference"
SOURCE = "DM04 (Dafalias & Manzari 2004, Toyoura constants), a model curve, not lab data"


@functools.lru_cache(maxsize=1)
def summary() -> dict:
    """``dm04-summary.json``: the model, its constants and one entry per curve file."""
    return json.loads((DIR / "dm04-summary.json").read_text())


def name(path: str, e0: float, p0_kPa: float) -> str:
    """The file name of a test: ``path`` as grainlab's (drained-compression, undrained-extension, ...)."""
    return f"dm04-{path}-e{e0:.3f}-p{p0_kPa:.0f}.csv"


def find(path: str, e0: float, p0: float) -> dict | None:
    """The curve of the test ``path`` at void ratio ``e0`` and ``p0`` (Pa; σ3 when drained, p′ when
    undrained), as its summary entry plus ``file`` (the lab CSV); None if none was made."""
    n = name(path, round(e0, 3), p0 / 1e3)
    entry = summary()["curves"].get(n)
    if entry is None or abs(entry["e0"] - e0) > 5e-4:
        return None
    return {**entry, "file": str(DIR / n)}


def curves(entry: dict) -> dict:
    """The curves of a :func:`find` entry as :func:`grainlab.experiments.report.read_lab` reads them, with
    ``p_kPa`` for a drained test too (σ3 constant: p′ = σ3 + q/3)."""
    return report.with_drained_p(report.read_lab(entry["file"]), entry["p0_kPa"])
