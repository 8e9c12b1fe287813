"""The README's Python blocks run as written, and print what the README says."""

import contextlib
import io
import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _blocks():
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    blocks = _blocks()
    assert len(blocks) >= 2
    ns: dict = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        for b in blocks:
            exec(compile(b, "README.md", "exec"), ns)
    printed = out.getvalue()
    iae, itae = [np.array(eval(x)) for x in re.findall(r"\[[^\]]+\]", printed.splitlines()[0])]
    np.testing.assert_allclose(iae, [0.70843, 0.62354], atol=1e-5)
    np.testing.assert_allclose(itae, [0.26831, 0.23281], atol=1e-5)
    assert (tmp_path / "run.npz").is_file()


def test_quick_start_is_two_commands():
    text = (ROOT / "README.md").read_text()
    quick = text.split("## Quick start", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0].strip().splitlines()
    assert quick == ['pip install -e ".[dev]" && ftsmc paper', "python -m pytest -q"]
    ci = (ROOT / ".ci" / "run").read_text()
    assert "-- python -m pytest -q" in ci and 'pip install -q -e ".[dev]"' in ci
