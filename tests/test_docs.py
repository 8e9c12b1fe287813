"""The documentation's links: every relative link and image of the README and of docs/ points to a
file that exists (the site build suppresses MyST's warning for links to non-document files, so
this test is what keeps them honest), and the README stays the front door (at most 250 lines)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _pages():
    return [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))


def test_every_relative_link_points_to_a_file():
    missing = []
    for page in _pages():
        text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)  # not inside code blocks
        for target in LINK.findall(text):
            if re.match(r"^[a-z]+:|^#", target):
                continue
            path = (page.parent / target.split("#", 1)[0]).resolve()
            if not path.exists():
                missing.append(f"{page.relative_to(ROOT)} -> {target}")
    assert not missing, "links to missing files:\n" + "\n".join(missing)


def test_the_readme_is_the_front_door():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 250, len(lines)
    text = "\n".join(lines)
    for page in (
        "docs/method.md",
        "docs/paper.md",
        "docs/your-arm.md",
        "docs/your-law.md",
        "docs/tune.md",
        "docs/sweeps.md",
        "docs/videos.md",
        "docs/tests.md",
    ):
        assert f"]({page})" in text, page


def test_every_docs_page_is_in_the_site():
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    listed = set(re.findall(r"(?m)^([a-z][a-z0-9-]*)$", index.split("{toctree}", 1)[1]))
    pages = {p.stem for p in (ROOT / "docs").glob("*.md")} - {"index"}
    assert pages <= listed, sorted(pages - listed)


def test_the_command_line_page_names_every_flag_of_every_command():
    """docs/cli.md's table and the parser cannot drift apart (round 5, 21): each command's rows name each of
    its long flags."""
    import argparse

    from ftsmc.cli import _parser

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    page = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8").splitlines()
    missing = []
    for name, sp in sub.choices.items():
        rows = " ".join(line for line in page if line.startswith(f"| `ftsmc {name}"))
        assert rows, f"docs/cli.md has no row for ftsmc {name}"
        for action in sp._actions:
            for flag in action.option_strings:
                if flag.startswith("--") and flag != "--help" and not re.search(re.escape(flag) + r"(?![\w-])", rows):
                    missing.append(f"ftsmc {name} {flag}")
    assert not missing, "flags docs/cli.md does not name: " + ", ".join(missing)
