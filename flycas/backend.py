"""The compile backend: CasADi Functions as C, compiled with the system compiler, cached by content hash.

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
``$FLYCAS_CC`` (or ``$CC``, default ``cc``) with ``-fPIC -shared`` and the optimisation level ``$FLYCAS_OPT``
(default :data:`OPT_LEVEL`, chosen by measurement; ``FLYCAS_MARCH_NATIVE=1`` adds ``-march=native``).  When no
compiler is found, a :class:`CodegenWarning` is issued and the CasADi virtual-machine Function is returned instead.

A user never waits for the compiler unannounced: every build prints one line on stderr saying what is compiled,
why, for how long (an estimate from the source size) and where it is cached.  Sources so large that the optimised
build would take long (above :data:`FAST_FIRST_BYTES`, e.g. the 3-D right-hand side with its Jacobian) are first
built at ``-O0`` (a few seconds) and used at once, while the optimised build runs in a detached background process
and replaces it in the cache for every later process.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca

__all__ = [
    "BACKENDS",
    "OPT_LEVEL",
    "FAST_FIRST_BYTES",
    "library_of",
    "build_library",
    "CodegenWarning",
    "CompilerSettings",
    "cache_dir",
    "compiler_available",
    "default_backend",
    "resolve_backend",
    "generate_source",
    "compile_function",
    "build_stats",
    "forget_loaded",
    "library_path",
]

BACKENDS = ("vm", "c")

OPT_LEVEL = "-O1"
"""Default optimisation level.  Measured on the longitudinal right-hand side with its Jacobian (380 kB of C, gcc
12): -O1 compiles in 3.0 s and runs one RHS in 0.61 us; -O2 4.3 s / 0.60 us; -O3 4.9 s / 0.60 us; -O0 0.6 s / 1.34
us.  The generated code is straight-line scalar arithmetic, which -O2/-O3 do not speed up further."""

FAST_OPT = "-O0"

FAST_FIRST_BYTES = 800_000
"""Generated sources larger than this are built at -O0 first and optimised in the background (module docstring):
the 3-D right-hand side with its Jacobian (1.3 MB) takes 18 s at -O1 but 2.4 s at -O0."""

_SECONDS_PER_BYTE = {"-O0": 2.0e-6, "-O1": 1.2e-5, "-O2": 1.8e-5, "-O3": 2.0e-5}  # measured, gcc 12, for notices


class CodegenWarning(UserWarning):
    """Code generation could not be used (no compiler, or a failed build); the VM is used instead."""


@dataclass(frozen=True)
class CompilerSettings:
    """Which compiler and flags to use (from the environment by default).

    compiler : executable name or path;  opt : optimisation flag (``$FLYCAS_OPT``, default :data:`OPT_LEVEL`)
    flags : further flags;  march_native : add ``-march=native``
    """

    compiler: str = field(default_factory=lambda: os.environ.get("FLYCAS_CC") or os.environ.get("CC") or "cc")
    flags: tuple[str, ...] = ("-fPIC", "-shared")
    march_native: bool = field(default_factory=lambda: os.environ.get("FLYCAS_MARCH_NATIVE", "") == "1")
    opt: str = field(default_factory=lambda: os.environ.get("FLYCAS_OPT", OPT_LEVEL))

    def all_flags(self) -> list[str]:
        return [self.opt] + list(self.flags) + (["-march=native"] if self.march_native else [])

    def executable(self) -> str | None:
        return _which(self.compiler, os.environ.get("PATH", ""))

    def with_opt(self, opt: str) -> "CompilerSettings":
        return CompilerSettings(self.compiler, self.flags, self.march_native, opt)


@functools.lru_cache(maxsize=32)
def _which(compiler: str, path: str) -> str | None:
    """shutil.which, cached by the compiler's name and PATH (a lookup per orbit solve costs 0.2 ms)."""
    return shutil.which(compiler, path=path or None)


_stats = {"compiles": 0, "hits": 0, "rebuilds": 0}
_lock = threading.Lock()
_loaded: dict[str, ca.Function] = {}


def library_of(f: ca.Function) -> pathlib.Path | None:
    """The shared library that provides the compiled Function ``f`` (as returned by :func:`compile_function`)."""
    with _lock:
        for path, g in _loaded.items():
            if g is f:
                return pathlib.Path(path)
    return None


def forget_loaded() -> None:
    """Forget the libraries loaded in this process (the disk cache stays): the next request reads the cache."""
    with _lock:
        _loaded.clear()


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


def library_path(source: str, settings: CompilerSettings | None = None, link: Sequence = ()) -> pathlib.Path:
    """Where the library for this source, these settings and these linked libraries lives in the cache."""
    settings = settings or CompilerSettings()
    exe = settings.executable() or settings.compiler
    key = hashlib.sha256("\0".join([source, exe, _compiler_version(exe), *settings.all_flags(),
                                    *[str(p) for p in link]]).encode())
    return cache_dir() / f"flycas-{key.hexdigest()[:24]}.so"


def _rate_file() -> pathlib.Path:
    return cache_dir() / "compile_rate.json"


def _estimated_seconds(n_bytes: int, opt: str) -> float:
    """How long compiling ``n_bytes`` of C at ``opt`` should take: from the last build timed at that level in
    this cache, else :data:`_SECONDS_PER_BYTE`."""
    try:
        per_byte = 1.0 / float(json.loads(_rate_file().read_text())[opt])
    except (OSError, ValueError, KeyError, TypeError, ZeroDivisionError):
        per_byte = _SECONDS_PER_BYTE.get(opt, 2.0e-5)
    return n_bytes * per_byte


def _record_rate(n_bytes: int, seconds: float, opt: str) -> None:
    try:
        from .io import write_json_atomic

        try:
            rates = dict(json.loads(_rate_file().read_text()))
        except (OSError, ValueError, TypeError):
            rates = {}
        rates[opt] = n_bytes / max(seconds, 1e-3)
        write_json_atomic(_rate_file(), rates)
    except OSError:
        pass  # the estimate is a courtesy; a read-only cache must not stop a build


def _notify(message: str) -> None:
    """Tell the user what flycas is waiting for (stderr; FLYCAS_QUIET=1 silences it)."""
    if os.environ.get("FLYCAS_QUIET", "") in ("", "0"):
        print(message, file=sys.stderr, flush=True)


def _build(source: str, lib: pathlib.Path, settings: CompilerSettings, link: Sequence = ()) -> float:
    """Compile ``source`` into ``lib`` atomically, with its checksum record; returns the seconds it took."""
    exe = settings.executable()
    if exe is None:
        raise FileNotFoundError(settings.compiler)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        src = pathlib.Path(tmp) / "gen.c"
        src.write_text(source)
        out = pathlib.Path(tmp) / "lib.so"
        proc = subprocess.run([exe, *settings.all_flags(), str(src), "-o", str(out), *[str(p) for p in link],
                               "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"{settings.compiler} failed ({proc.returncode}): {proc.stderr.strip()[:500]}")
        digest = _sha256_file(out)
        os.replace(out, lib)
        meta = lib.with_suffix(".json")
        tmp_meta = pathlib.Path(tmp) / "meta.json"
        tmp_meta.write_text(json.dumps({"sha256": digest, "compiler": exe, "flags": settings.all_flags()}))
        os.replace(tmp_meta, meta)
    _stats["compiles"] += 1
    seconds = time.perf_counter() - start
    _record_rate(len(source.encode()), seconds, settings.opt)
    return seconds


def build_library(source: str, lib: pathlib.Path, settings: CompilerSettings | None = None, link: Sequence = ()
                  ) -> None:
    """Compile ``source`` into the shared library ``lib`` (atomically, with its checksum record), no notice."""
    _build(source, pathlib.Path(lib), settings or CompilerSettings(), link)


def _entry_ok(lib: pathlib.Path) -> bool:
    meta = lib.with_suffix(".json")
    if not (lib.is_file() and meta.is_file()):
        return False
    try:
        return json.loads(meta.read_text()).get("sha256") == _sha256_file(lib)
    except (OSError, ValueError):
        return False


def _background_build(argv: Sequence[str]) -> None:
    """Entry point of the detached optimised build: argv = [source file, library, opt, compiler, *link]."""
    src, lib, opt, compiler, *link = argv
    source = pathlib.Path(src).read_text()
    try:
        _build(source, pathlib.Path(lib), CompilerSettings(compiler=compiler, opt=opt), link)
    finally:
        pathlib.Path(src).unlink(missing_ok=True)
        pathlib.Path(lib).with_suffix(".building").unlink(missing_ok=True)


def _start_background(source: str, lib: pathlib.Path, settings: CompilerSettings, link: Sequence) -> bool:
    """Start the optimised build of ``lib`` in a detached process (unless one is running); True if started."""
    marker = lib.with_suffix(".building")
    try:
        if marker.exists() and time.time() - marker.stat().st_mtime < 600:
            return False
        fd, src = tempfile.mkstemp(suffix=".c", dir=lib.parent)
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        marker.write_text(str(os.getpid()))
        cmd = [sys.executable, "-c", "import sys; from flycas.backend import _background_build; "
               "_background_build(sys.argv[1:])", src, str(lib), settings.opt, settings.executable() or
               settings.compiler, *[str(p) for p in link]]
        subprocess.Popen(cmd, start_new_session=True, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL, close_fds=True)
        return True
    except OSError:
        return False


def _announced_build(name: str, source: str, lib: pathlib.Path, settings: CompilerSettings, link: Sequence,
                     note: str = "") -> None:
    """:func:`_build` with one line on stderr before (what, how long, where cached, why) and one after."""
    n_bytes = len(source.encode())
    est = _estimated_seconds(n_bytes, settings.opt)
    how_long = "under a second" if est < 1.0 else f"about {est:.0f} s"
    _notify(f"flycas: compiling {name} to C once ({n_bytes / 1e3:.0f} kB, {settings.opt}, {how_long}; once per "
            f"model structure, cached in {lib.parent}){note} ...")
    seconds = _build(source, lib, settings, link)
    _notify(f"flycas: compiled {name} in {seconds:.1f} s")


def _load(f: ca.Function, lib: pathlib.Path, source: str, settings: CompilerSettings, link: Sequence,
          note: str = "") -> ca.Function:
    """Load ``lib`` (building it first if missing or corrupt)."""
    if lib.exists() and not _entry_ok(lib):
        _stats["rebuilds"] += 1
        lib.unlink(missing_ok=True)
    if not lib.exists():
        _announced_build(f.name(), source, lib, settings, link, note)
    else:
        _stats["hits"] += 1
    try:
        return ca.external(f.name(), str(lib))
    except RuntimeError:
        # present but unloadable (truncated, wrong architecture): rebuild once
        _stats["rebuilds"] += 1
        lib.unlink(missing_ok=True)
        _announced_build(f.name(), source, lib, settings, link, " (rebuilding a damaged cache entry)")
        return ca.external(f.name(), str(lib))


def compile_function(f: ca.Function, settings: CompilerSettings | None = None, with_jacobian: bool = True,
                     fallback: bool = True, link: Sequence = (), fast_first: bool | None = None) -> ca.Function:
    """The compiled (C) version of ``f``, loaded with ``casadi.external``; cached on disk and in memory.

    Parameters
    ----------
    f : casadi.Function (SX or MX; anything CasADi can generate code for)
    settings : compiler and flags (default: from the environment)
    with_jacobian : also generate ``jac_<name>`` so that CasADi can differentiate the compiled Function
    fallback : on a missing compiler or a failed build, warn (:class:`CodegenWarning`) and return ``f`` itself
    link : shared libraries to link against: those providing compiled Functions that ``f`` calls (their C is then
        not generated again; see :func:`library_of`)
    fast_first : build at -O0 first and optimise in the background (module docstring); default: for sources
        above :data:`FAST_FIRST_BYTES` (``FLYCAS_FAST_FIRST=0`` disables it)

    Returns
    -------
    casadi.Function with the same name, inputs and outputs as ``f``.
    """
    settings = settings or CompilerSettings()
    link = tuple(str(p) for p in link)
    source = generate_source([f], with_jacobian)
    lib = library_path(source, settings, link)
    key = str(lib)
    if fast_first is None:
        fast_first = (len(source) > FAST_FIRST_BYTES and settings.opt != FAST_OPT
                      and os.environ.get("FLYCAS_FAST_FIRST", "") != "0")
    with _lock:
        if key in _loaded:
            _stats["hits"] += 1
            return _loaded[key]
        try:
            if fast_first and not _entry_ok(lib):
                fast = settings.with_opt(FAST_OPT)
                lib_fast = library_path(source, fast, link)
                started = _start_background(source, lib, settings, link) if settings.executable() else False
                note = (f"; the {settings.opt} build continues in the background and is used from the next run"
                        if started else "")
                ext = _load(f, lib_fast, source, fast, link, note)
                key = str(lib_fast)
            else:
                ext = _load(f, lib, source, settings, link)
        except (FileNotFoundError, RuntimeError, OSError) as err:
            if not fallback:
                raise
            warnings.warn(f"flycas: C code generation unavailable ({err}); using the CasADi virtual machine "
                          f"for {f.name()}", CodegenWarning, stacklevel=2)
            return f
        _loaded[key] = ext
        return ext
