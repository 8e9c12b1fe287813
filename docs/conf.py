"""Sphinx configuration of ftsmc's documentation: the Markdown pages of docs/ (MyST) and the API
reference generated from the docstrings. Built by .ci/run with warnings as errors:

    python -m sphinx -W -b html docs docs/_build/html
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
from ftsmc._version import __version__  # noqa: E402

project = "ftsmc"
author = "the ftsmc developers"
version = release = __version__
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
exclude_patterns = ["_build", "compare/compare.md", "paper/*.md", "study/*.md", "identify/result/*.md"]
html_theme = "alabaster"
autodoc_member_order = "bysource"
autodoc_typehints = "none"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
# links from the pages to the repository's files (examples, benchmarks, sources) are not documents
suppress_warnings = ["myst.xref_missing"]
