"""The package version: the one definition (``pyproject.toml`` reads it, the generated files print it)."""

__version__ = "0.1.0"
