"""Result files: atomic writes (temporary file in the same directory + rename), JSON helpers."""

from __future__ import annotations

import json
import math
import os
import pathlib
import tempfile
from typing import Any

import numpy as np

__all__ = ["write_json_atomic", "write_bytes_atomic", "write_netcdf_atomic", "jsonable", "load_netcdf"]


def jsonable(obj: Any) -> Any:
    """Convert NumPy scalars/arrays (and non-finite floats, to None) into plain JSON types."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    return obj


def write_bytes_atomic(path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see either the old file or the complete new one."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp creates 0600; a result file gets the mode any new file gets (0666 less the umask), or keeps the
        # mode of the file it replaces
        os.fchmod(fd, _mode_for(path))
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _mode_for(path: pathlib.Path) -> int:
    """The permission bits a new file at ``path`` gets: those of the file it replaces, else 0666 & ~umask."""
    try:
        return os.stat(path).st_mode & 0o777
    except FileNotFoundError:
        return 0o666 & ~_umask()


def _umask() -> int:
    """The process's umask, read without changing it where /proc says it (os.umask can only set it, so the
    fallback sets it and puts it back)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_json_atomic(path, obj: Any) -> None:
    """Write ``obj`` as JSON (NaN/inf become null) atomically."""
    text = json.dumps(jsonable(obj), indent=1, allow_nan=False)
    write_bytes_atomic(path, text.encode())


def write_netcdf_atomic(dataset, path) -> None:
    """Write an xarray Dataset as netCDF-4 so that readers see either the old file or the complete new one
    (a temporary file in the same directory, synced, then renamed)."""
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        dataset.to_netcdf(tmp, engine="netcdf4")
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def load_netcdf(path):
    """Read a netCDF results file into memory as an xarray Dataset; FlycasError for a missing file or one that is
    not netCDF (what it must contain is the caller's check)."""
    import xarray as xr

    from .errors import FlycasError

    p = pathlib.Path(path)
    if not p.is_file():
        raise FlycasError(f"{path}: no such results file")
    try:
        return xr.load_dataset(p, engine="netcdf4")
    except (OSError, ValueError) as err:
        raise FlycasError(f"{path}: not a netCDF results file ({str(err).splitlines()[0][:120]})") from None
