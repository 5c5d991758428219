"""The README's Python example runs as printed."""

import re
from pathlib import Path


def test_readme_example_runs(capsys):
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert len(code.strip().splitlines()) <= 16
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    porosity = float(re.search(r"porosity ([0-9.]+)", out).group(1))
    assert 0.3 < porosity < 0.5
