"""C code generation of the dynamics and a compiled-library cache.

``compile_function(f)`` generates C for a CasADi Function and its Jacobian (CasADi's ``CodeGenerator``), compiles it
with the system C compiler into a shared library cached under the user cache directory, and loads it with
``casadi.external``.  The compiled Function is a drop-in replacement: CasADi differentiates through it with the
generated ``jac_<name>`` (which is why the Jacobian is generated with it), so every solver built on top --
shooting, collocation, Newton, IPOPT, CVODES -- runs its inner loops in compiled code.

Cache
-----
Libraries live in ``$FLYCAS_CACHE_DIR`` (default ``$XDG_CACHE_HOME/flycas`` or ``~/.cache/flycas``), named by the
SHA-256 of the generated source, the compiler, its version and the flags; a side file records the SHA-256 of the
library.  A second request for the same source is a cache hit (no compiler call).  A library whose bytes do not
match its record, or that fails to load, is rebuilt.  Builds go to a temporary file renamed into place, so
concurrent processes never load a half-written library.

Compiler
--------
``$FLYCAS_CC`` (or ``$CC``, default ``cc``) with ``-O3 -fPIC -shared`` (``FLYCAS_MARCH_NATIVE=1`` adds
``-march=native``).  When no compiler is found, a :class:`CodegenWarning` is issued and the CasADi virtual-machine
Function is returned instead.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import tempfile
import threading
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca

__all__ = [
    "BACKENDS",
    "CodegenWarning",
    "CompilerSettings",
    "cache_dir",
    "compiler_available",
    "default_backend",
    "resolve_backend",
    "generate_source",
    "compile_function",
    "build_stats",
    "export_c",
    "library_path",
]

BACKENDS = ("vm", "c")


class CodegenWarning(UserWarning):
    """Code generation could not be used (no compiler, or a failed build); the VM is used instead."""


@dataclass(frozen=True)
class CompilerSettings:
    """Which compiler and flags to use (from the environment by default)."""

    compiler: str = field(default_factory=lambda: os.environ.get("FLYCAS_CC") or os.environ.get("CC") or "cc")
    flags: tuple[str, ...] = ("-O3", "-fPIC", "-shared")
    march_native: bool = field(default_factory=lambda: os.environ.get("FLYCAS_MARCH_NATIVE", "") == "1")

    def all_flags(self) -> list[str]:
        return list(self.flags) + (["-march=native"] if self.march_native else [])

    def executable(self) -> str | None:
        return shutil.which(self.compiler)


_stats = {"compiles": 0, "hits": 0, "rebuilds": 0}
_lock = threading.Lock()
_loaded: dict[str, ca.Function] = {}


def build_stats() -> dict[str, int]:
    """Counters of this process: compiler calls, cache hits, rebuilds of corrupt entries."""
    return dict(_stats)


def cache_dir() -> pathlib.Path:
    """The compiled-library cache directory (created on demand)."""
    env = os.environ.get("FLYCAS_CACHE_DIR")
    if env:
        path = pathlib.Path(env)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = pathlib.Path(base) / "flycas"
    path.mkdir(parents=True, exist_ok=True)
    return path


def compiler_available(settings: CompilerSettings | None = None) -> bool:
    return (settings or CompilerSettings()).executable() is not None


def default_backend() -> str:
    """'c' when a C compiler is available (and FLYCAS_BACKEND does not say otherwise), else 'vm'."""
    env = os.environ.get("FLYCAS_BACKEND")
    if env:
        return resolve_backend(env)
    return "c" if compiler_available() else "vm"


def resolve_backend(backend: str | None) -> str:
    """Validate a backend name; None means :func:`default_backend`."""
    if backend is None:
        return default_backend()
    if backend not in BACKENDS:
        from .errors import FlycasError

        raise FlycasError(f"backend = {backend!r}: expected one of {BACKENDS}")
    return backend


def generate_source(functions: Sequence[ca.Function], with_jacobian: bool = True) -> str:
    """C source of ``functions`` (and their Jacobians ``jac_<name>`` when ``with_jacobian``)."""
    cg = ca.CodeGenerator("flycas_gen.c", {"with_header": True})
    for f in functions:
        cg.add(f)
        if with_jacobian:
            cg.add(f.jacobian())
    return cg.dump()


def _compiler_version(exe: str) -> str:
    try:
        out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=30)
        return out.stdout.splitlines()[0] if out.stdout else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def _sha256_file(path: pathlib.Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def library_path(source: str, settings: CompilerSettings | None = None) -> pathlib.Path:
    """Where the library for this source and these settings lives in the cache."""
    settings = settings or CompilerSettings()
    exe = settings.executable() or settings.compiler
    key = hashlib.sha256("\0".join([source, exe, _compiler_version(exe), *settings.all_flags()]).encode())
    return cache_dir() / f"flycas-{key.hexdigest()[:24]}.so"


def _build(source: str, lib: pathlib.Path, settings: CompilerSettings) -> None:
    exe = settings.executable()
    if exe is None:
        raise FileNotFoundError(settings.compiler)
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        src = pathlib.Path(tmp) / "gen.c"
        src.write_text(source)
        out = pathlib.Path(tmp) / "lib.so"
        proc = subprocess.run([exe, *settings.all_flags(), str(src), "-o", str(out), "-lm"], capture_output=True,
                              text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"{settings.compiler} failed ({proc.returncode}): {proc.stderr.strip()[:500]}")
        digest = _sha256_file(out)
        os.replace(out, lib)
        meta = lib.with_suffix(".json")
        tmp_meta = pathlib.Path(tmp) / "meta.json"
        tmp_meta.write_text(json.dumps({"sha256": digest, "compiler": exe, "flags": settings.all_flags()}))
        os.replace(tmp_meta, meta)
    _stats["compiles"] += 1


def _entry_ok(lib: pathlib.Path) -> bool:
    meta = lib.with_suffix(".json")
    if not (lib.is_file() and meta.is_file()):
        return False
    try:
        return json.loads(meta.read_text()).get("sha256") == _sha256_file(lib)
    except (OSError, ValueError):
        return False


def compile_function(f: ca.Function, settings: CompilerSettings | None = None, with_jacobian: bool = True,
                     fallback: bool = True) -> ca.Function:
    """The compiled (C) version of ``f``, loaded with ``casadi.external``; cached on disk and in memory.

    Parameters
    ----------
    f : casadi.Function (SX or MX; anything CasADi can generate code for)
    settings : compiler and flags (default: from the environment)
    with_jacobian : also generate ``jac_<name>`` so that CasADi can differentiate the compiled Function
    fallback : on a missing compiler or a failed build, warn (:class:`CodegenWarning`) and return ``f`` itself

    Returns
    -------
    casadi.Function with the same name, inputs and outputs as ``f``.
    """
    settings = settings or CompilerSettings()
    source = generate_source([f], with_jacobian)
    lib = library_path(source, settings)
    key = str(lib)
    with _lock:
        if key in _loaded:
            _stats["hits"] += 1
            return _loaded[key]
        try:
            if lib.exists() and not _entry_ok(lib):
                _stats["rebuilds"] += 1
                lib.unlink(missing_ok=True)
            if not lib.exists():
                _build(source, lib, settings)
            else:
                _stats["hits"] += 1
            try:
                ext = ca.external(f.name(), str(lib))
            except RuntimeError:
                # present but unloadable (truncated, wrong architecture): rebuild once
                _stats["rebuilds"] += 1
                lib.unlink(missing_ok=True)
                _build(source, lib, settings)
                ext = ca.external(f.name(), str(lib))
        except (FileNotFoundError, RuntimeError, OSError) as err:
            if not fallback:
                raise
            warnings.warn(f"flycas: C code generation unavailable ({err}); using the CasADi virtual machine "
                          f"for {f.name()}", CodegenWarning, stacklevel=2)
            return f
        _loaded[key] = ext
        return ext


# --- export for use without Python ---------------------------------------------------------------------------------
_EXAMPLE_C = r"""/* Example: evaluate the flycas 3-D right-hand side from C.
 *   cc -O2 example.c flycas_dynamics.c -lm -o example && ./example
 * Prints dx = f(x, t, p) for the state and time below and the model fly's default parameters. */
#include <stdio.h>
#include "flycas_dynamics.h"
#include "flycas_params.h"

int main(void) {
  /* state: r_lab (3), v_body (3), q body->lab (4, scalar first), omega_body (3); mm, m/s, -, rad/ms */
  double x[13] = {0, 0, 0, 0.1, 0.0, -0.05, 0.9950041652780258, 0, 0.09983341664682815, 0, 0, 0.02, 0};
  double t = 0.7;                       /* ms */
  double p[FLYCAS_N_PARAMS] = FLYCAS_DEFAULT_PARAMS;
  double dx[13];
  const double *arg[3] = {x, &t, p};
  double *res[1] = {dx};
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  flycas_rhs_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  casadi_int iw[sz_iw > 0 ? sz_iw : 1];
  double w[sz_w > 0 ? sz_w : 1];
  if (flycas_rhs(arg, res, iw, w, 0) != 0) return 1;
  for (int i = 0; i < 13; ++i) printf("%.17g\n", dx[i]);
  return 0;
}
"""

_README = """# flycas generated dynamics

Generated by `flycas export-c`. Files:

- `flycas_dynamics.c`, `flycas_dynamics.h`: CasADi-generated C for
  - `flycas_rhs(x[13], t, p[{n_p}]) -> dx[13]`: the 3-D right-hand side (state: r_lab, v_body, q body->lab
    (scalar first, Hamilton), omega_body; units mm, mg, ms, rad);
  - `flycas_rhs_long(y[6], t, p) -> dy[6]`: the longitudinal model, y = (x, z, theta_b, v_x, v_z, omega_y);
  - `flycas_rk4_step(s[4], q[2], tau, p) -> (s', q', tau')`: one RK4 step of the periodic-orbit transcription
    (phase time tau = t/T, {steps} steps per period), s = (v_x, v_z, theta_b, omega_y), q = (x, z);
  - `jac_<name>`: the Jacobian of each with respect to all inputs (outputs stacked by CasADi's convention).
- `flycas_params.h`: the parameter vector layout (`FLYCAS_P_<NAME>` indices), `FLYCAS_N_PARAMS` and
  `FLYCAS_DEFAULT_PARAMS` (the model fly, internal units).
- `example.c`: a complete program evaluating `flycas_rhs`.

Calling convention (CasADi codegen): for a function `f`, call `f_work(&sz_arg, &sz_res, &sz_iw, &sz_w)` once to
size the work arrays, then `f(arg, res, iw, w, 0)` with `arg` an array of input pointers and `res` of output
pointers (dense, column-major). Return value 0 means success. Build: `cc -O3 -c flycas_dynamics.c`.
"""


def export_c(directory, n_span: int | None = None) -> list[pathlib.Path]:
    """Write the generated C sources, a header with the function signatures, the parameter layout, an example.

    Returns the list of files written.
    """
    from .model import FlyModel, ModelOptions
    from .orbit import MultipleShooting, _discretisation, fly_ode
    from .params import PARAM_NAMES, FlyParams

    directory = pathlib.Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    opts = ModelOptions() if n_span is None else ModelOptions(n_span=n_span)
    model = FlyModel.build(opts)
    x, t, p = ca.SX.sym("x", 13), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    y = ca.SX.sym("y", 6)
    rhs = ca.Function("flycas_rhs", [x, t, p], [model.rhs(x, t, p)], ["x", "t", "p"], ["dx"])
    rhs_long = ca.Function("flycas_rhs_long", [y, t, p], [model.rhs_long(y, t, p)], ["y", "t", "p"], ["dy"])
    tr = MultipleShooting()
    disc = _discretisation(fly_ode(opts), tr.key, "vm")
    s, q, tau = ca.SX.sym("s", 4), ca.SX.sym("q", 2), ca.SX.sym("tau")
    step_out = disc.step(s, q, tau, p)
    step = ca.Function("flycas_rk4_step", [s, q, tau, p], list(step_out), ["s", "q", "tau", "p"],
                       ["s_next", "q_next", "tau_next"])
    cg = ca.CodeGenerator("flycas_dynamics.c", {"with_header": True})
    for f in (rhs, rhs_long, step):
        cg.add(f)
        cg.add(f.jacobian())
    cg.generate(str(directory) + os.sep)  # writes flycas_dynamics.c and .h into the directory
    lines = ["/* Parameter vector layout of flycas (internal units: mm, mg, ms, rad). */",
             "#ifndef FLYCAS_PARAMS_H", "#define FLYCAS_PARAMS_H", f"#define FLYCAS_N_PARAMS {len(PARAM_NAMES)}"]
    for i, name in enumerate(PARAM_NAMES):
        lines.append(f"#define FLYCAS_P_{name.upper()} {i}")
    vals = ", ".join(repr(float(v)) for v in FlyParams().to_vector())
    lines += [f"#define FLYCAS_DEFAULT_PARAMS {{{vals}}}", "#endif", ""]
    (directory / "flycas_params.h").write_text("\n".join(lines))
    (directory / "example.c").write_text(_EXAMPLE_C)
    (directory / "README.md").write_text(_README.format(n_p=len(PARAM_NAMES), steps=tr.intervals * tr.steps))
    return [directory / n for n in ("flycas_dynamics.c", "flycas_dynamics.h", "flycas_params.h", "example.c",
                                    "README.md")]
