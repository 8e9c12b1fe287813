"""The version of ftsmc (one home, importable without the package's __init__)."""

__version__ = "0.1.0"
