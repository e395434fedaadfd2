"""Exception types of flycas."""

from __future__ import annotations

__all__ = ["FlycasError"]


class FlycasError(ValueError):
    """Bad input to flycas (a problem file, an option, a parameter); the CLI maps it to exit code 2."""
