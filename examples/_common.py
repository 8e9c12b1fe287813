"""Helpers shared by the examples: where to write, and headless plotting."""

import os
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")


def out_dir(name: str) -> Path:
    """``$FTSMC_EXAMPLES_OUT/<name>`` (default ``results/examples/<name>``)."""
    base = Path(os.environ.get("FTSMC_EXAMPLES_OUT", "results/examples"))
    d = base / name
    d.mkdir(parents=True, exist_ok=True)
    return d


def quick() -> bool:
    """``FTSMC_QUICK=1`` (set by the tests) shortens horizons and coarsens steps."""
    return os.environ.get("FTSMC_QUICK") == "1"
