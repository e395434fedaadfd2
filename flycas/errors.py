"""Exception and warning types of flycas."""

from __future__ import annotations

__all__ = ["FlycasError", "MissingDependencyError", "PlausibilityWarning", "EXTRAS", "missing_dependency"]


class FlycasError(ValueError):
    """Bad input to flycas (a problem file, an option, a parameter); the CLI maps it to exit code 2."""


EXTRAS = {"dask": "dask", "distributed": "dask", "nbclient": "dask", "nbformat": "dask", "ipykernel": "dask",
          "imageio_ffmpeg": "video", "sphinx": "docs"}
"""The pip extra that installs each optional module (top-level import name -> extra of ``flycas[...]``)."""


class MissingDependencyError(FlycasError):
    """An optional dependency is not installed.  One message everywhere, ``<what> needs the Python package <package>,
    which is not installed: pip install 'flycas[<extra>]'``, and, being bad input to fix by installing, the CLI's exit
    code 2."""

    def __init__(self, what: str, package: str, extra: str, note: str = ""):
        self.package, self.extra = package, extra
        text = f"{what} needs the Python package {package}, which is not installed: pip install 'flycas[{extra}]'"
        super().__init__(text + (f" ({note})" if note else ""))


def missing_dependency(err: ImportError, what: str = "this command") -> MissingDependencyError | None:
    """The MissingDependencyError of an ImportError of an optional module (None for any other ImportError)."""
    name = (getattr(err, "name", None) or "").split(".")[0]
    if name not in EXTRAS:
        return None
    return MissingDependencyError(what, name.replace("_", "-"), EXTRAS[name])


class PlausibilityWarning(UserWarning):
    """A parameter set or orbit is outside the range where the quasi-steady model is trustworthy
    (:mod:`flycas.plausibility`; never a failure)."""
