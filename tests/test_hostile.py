"""Hostile inputs: what a user is handed (a run file, a label, a scenario name) stays data."""

import json
import os
import re

import pytest

import ftsmc
from ftsmc.viz import meshcat as mc

from browser import Browser, chromium_path

needs_browser = pytest.mark.skipif(chromium_path() is None and not os.environ.get("CI"),
                                   reason="chromium not installed (CI installs it and never skips)")

EVIL = "a</script><script>window.PWNED=1</script><!--\u2028&amp;"


@pytest.fixture(scope="module")
def two_runs(plant, nominal):
    """Two short runs of the paper's arm, the second with a hostile scenario name in its meta (as
    a ``.npz`` someone sent would hold)."""
    runs = []
    for rate in (1.0, 5.0):
        r = ftsmc.simulate(plant, ftsmc.ANFNFSMC(nominal, adaptation_rate=rate), ftsmc.PaperExponential(),
                           [2.0, 0.5], T=0.5, dt=1e-3)
        runs.append(r)
    runs[1].meta["scenario"] = {"name": EVIL}
    return runs


def _scripts(page: str) -> list[str]:
    return re.findall(r"<script>(.*?)</script>", page, flags=re.S)


def test_hostile_labels_and_names_stay_inside_their_script_strings(two_runs):
    page = mc.recording_html(two_runs, labels=[EVIL, "b"], title=EVIL)
    assert "window.PWNED=1</script>" not in page and "<script>window.PWNED" not in page
    # every script element is one of ours: the label did not open one
    assert len(_scripts(page)) == len(_scripts(mc.recording_html(two_runs, labels=["a", "b"])))
    page2 = mc.recording_html(two_runs)  # the stored scenario name is the second run's default label
    assert "<script>window.PWNED" not in page2
    # the legend's JSON decodes to the exact label
    legend = re.search(r"api\.legend = (\[.*?\]);\n", page).group(1)
    assert json.loads(legend)[0]["text"] == EVIL


@needs_browser
def test_hostile_recording_runs_no_script_in_a_real_browser(two_runs, tmp_path):
    path = mc.record(two_runs, tmp_path / "rec.html", labels=[EVIL, "b"], title=EVIL)
    with Browser(path.as_uri()) as b:
        b.wait_for("window.ftsmc && window.ftsmc.ready === true")
        assert b.eval("typeof window.PWNED") == "undefined"
        assert "PWNED" in b.eval("document.title")
        assert EVIL.replace("\u2028", "") in b.eval("document.getElementById('ftsmc-legend').textContent"
                                                   ".replace(/\\u2028/g, '')")
        assert b.eval("window.ftsmc.legend[0].text") == EVIL
        assert b.eval("window.ftsmc.runs") == 2
