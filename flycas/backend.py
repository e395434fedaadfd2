"""The compile backend: CasADi Functions as C, compiled with the system compiler, cached by content hash.

``compile_function(f)`` generates C for a CasADi Function and its Jacobian (CasADi's ``CodeGenerator``), compiles it
with the system C compiler into a shared library cached under the user cache directory, and loads it with
``casadi.external``.  The compiled Function is a drop-in replacement: CasADi differentiates through it with the
generated ``jac_<name>`` (which is why the Jacobian is generated with it), so every solver built on top --
shooting, collocation, Newton, IPOPT, CVODES -- runs its inner loops in compiled code.

Backends: when to compile
-------------------------
``"vm"``: the CasADi virtual machine, nothing compiled.  ``"c"``: compiled code, waiting for the compiler when a
library is not in the cache yet.  ``"auto"`` (the default when a C compiler is found, :func:`default_backend`):
compiled code *from the cache*; a library that is not there yet is compiled in a detached background process for
later runs while this run uses the virtual machine at once -- a one-off problem never waits for a compile it would
not amortise.  Each such choice is announced on stderr in one line.  Measured (2 cores, empty cache, whole process;
``flycas bench`` keys ``cold_vdp_s`` and ``cold_hopf_continuation_s``; on the engine of issue 27 items 1-2, load
2): the README's Van der Pol solve spends most of its time with ``"c"`` compiling 1.2 MB of C that one solve
never pays back (8.6 s in all); with ``"auto"`` it takes 2.0 s (median of 5; 0.23 times; importing flycas is most
of it), the README's continuation example 2.8 s against 10.0 s.  The README's main job (``flycas optimize
optimal_hinge``, three design NLPs) is about break-even: 11.9 and 17.0 s with ``"auto"`` against 12.3 and 14.5 s
compiling first (paired; CPU 1.4 times) -- before that engine (1.7 MB of C for Van der Pol) the figures were 2.3 s
against 18.5 s, 2.0 s against 14.5 s and 0.79 times.  Work that knows it *will* amortise a compile asks for it: :func:`backend_for_workload`
gives ``"c"`` above a measured break-even number of solves (``flycas sweep`` uses it), and ``backend="c"`` always
compiles first.  The fly's sweeps and benchmarks therefore run compiled code as before.

:func:`compile_function` with ``wait=False`` is the building block: the compiled Function if its library is in the
cache, else ``f`` itself with the build started in the background.  :func:`wait_for_background_builds` waits for
the builds this process started (they outlive it otherwise, by design).

Cache
-----
Libraries live in ``$FLYCAS_CACHE_DIR`` (default ``$XDG_CACHE_HOME/flycas`` or ``~/.cache/flycas``), named by the
SHA-256 of the generated source, the compiler, its version and the flags -- and, for ``-march=native`` builds, the
CPU's target description (:func:`native_target`), so that a cache shared between hosts never hands out a library
for another CPU.  A side file ``<library>.json`` records the SHA-256 of the library's bytes; ``builds.jsonl``
records every compile (time, process, library, seconds).  The cache is safe under concurrency:

* *one compile per source per machine*: a build holds an exclusive lock on ``<library>.lock``
  (``fcntl.flock``); a second process that needs the same library waits for it and then loads the published one.
  The kernel releases the lock of a process that dies, so a left-over lock file never blocks anybody; a holder
  that is alive but has not finished after :func:`lock_timeout` seconds is presumed hung, and the waiting
  process builds the library itself (announced).  Background builds take the same lock.
* *record before library*: a build is compiled into a temporary file, its checksum record is written (atomically)
  and only then is the library renamed into place; a reader that finds a library and a record that disagree (a
  publication in progress, or a damaged entry) takes the lock before it rebuilds anything, so a good library is
  never deleted by a process that looked between the two renames.
* a library whose bytes do not match its record, or that fails to load, is rebuilt (under the lock).

Compiler
--------
``$FLYCAS_CC`` (or ``$CC``, default ``cc``) with ``-fPIC -shared`` and the optimisation level ``$FLYCAS_OPT``
(default :data:`OPT_LEVEL`, chosen by measurement; ``FLYCAS_MARCH_NATIVE=1`` adds ``-march=native``).  When no
compiler is found, a :class:`CodegenWarning` is issued and the CasADi virtual-machine Function is returned instead.

A user never waits for the compiler unannounced: every foreground build prints one line on stderr saying what is
compiled, why, for how long (an estimate from the source size and the compile rates measured in this cache) and
where it is cached.  With ``"c"``, sources so large that the optimised build would take long (above
:data:`FAST_FIRST_BYTES`, e.g. the 3-D right-hand side with its Jacobian) are first built at ``-O0`` (a few seconds)
and used at once, while the optimised build runs in the background and replaces it in the cache for every later
process.  Background builds run at a lower CPU priority (``nice`` :data:`BACKGROUND_NICE`), so that they do not
slow the run that started them.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pathlib
import platform
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca

try:  # POSIX; elsewhere builds are not locked across processes (the record-before-library order still holds)
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

__all__ = [
    "BACKENDS",
    "OPT_LEVEL",
    "FAST_FIRST_BYTES",
    "BACKGROUND_NICE",
    "library_of",
    "build_library",
    "CodegenWarning",
    "CompilerSettings",
    "cache_dir",
    "compiler_available",
    "default_backend",
    "resolve_backend",
    "backend_for_workload",
    "generate_source",
    "compile_function",
    "build_stats",
    "forget_loaded",
    "library_path",
    "native_target",
    "lock_timeout",
    "wait_for_background_builds",
]

BACKENDS = ("vm", "c", "auto")

OPT_LEVEL = "-O1"
"""Default optimisation level.  Measured on the longitudinal right-hand side with its Jacobian (380 kB of C, gcc
12): -O1 compiles in 3.0 s and runs one RHS in 0.61 us; -O2 4.3 s / 0.60 us; -O3 4.9 s / 0.60 us; -O0 0.6 s / 1.34
us.  The generated code is straight-line scalar arithmetic, which -O2/-O3 do not speed up further."""

FAST_OPT = "-O0"

FAST_FIRST_BYTES = 800_000
"""With backend 'c', generated sources larger than this are built at -O0 first and optimised in the background
(module docstring): the 3-D right-hand side with its Jacobian (1.3 MB) takes 18 s at -O1 but 2.4 s at -O0."""

BACKGROUND_NICE = 10
"""The niceness increment of background builds: under CPU contention they get about a tenth of a core's share
(the Linux scheduler's weights: 110 against 1024), so the run that started them is not slowed down."""

_SECONDS_PER_BYTE = {"-O0": 2.0e-6, "-O1": 1.2e-5, "-O2": 1.8e-5, "-O3": 2.0e-5}  # measured, gcc 12, for notices
_COMPILER_START_S = 0.05  # a compiler call on an empty file (gcc 12: 30-60 ms); rates are measured above it
_MIN_RATE_BYTES = 50_000  # smaller builds are dominated by the compiler's start: their rate is not recorded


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


_stats = {"compiles": 0, "hits": 0, "rebuilds": 0, "deferred": 0, "lock_waits": 0}
_lock = threading.Lock()
_loaded: dict[str, ca.Function] = {}
_deferred: set[str] = set()  # libraries whose build this process left to the background (announced once each)
_background: list[subprocess.Popen] = []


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
        _deferred.clear()


def build_stats() -> dict[str, int]:
    """Counters of this process: compiler calls, cache hits, rebuilds of corrupt entries, requests left to a
    background build (``deferred``), waits for another process's build (``lock_waits``)."""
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
    """'auto' when a C compiler is available (compiled code from the cache, never a wait: module docstring), else
    'vm'; ``$FLYCAS_BACKEND`` overrides it."""
    env = os.environ.get("FLYCAS_BACKEND")
    if env:
        return resolve_backend(env)
    return "auto" if compiler_available() else "vm"


def resolve_backend(backend: str | None) -> str:
    """Validate a backend name; None means :func:`default_backend`."""
    if backend is None:
        return default_backend()
    if backend not in BACKENDS:
        from .errors import FlycasError

        raise FlycasError(f"backend = {backend!r}: expected one of {BACKENDS}")
    return backend


def backend_for_workload(backend: str | None, solves: float, break_even_solves: float) -> str:
    """The backend for a computation of ``solves`` similar solves whose results must not depend on the cache.

    The requested ``backend`` when one is given (or ``$FLYCAS_BACKEND`` says 'c' or 'vm'); otherwise 'c' --
    compile first, waiting for the compiler -- when ``solves`` reaches ``break_even_solves``, the number of solves
    from which compiling first is faster overall on an empty cache (measured for the computation by its owner, e.g.
    :data:`flycas.sweep.COMPILE_FIRST_POINTS`), and 'vm' below it.  Unlike 'auto' the choice depends on the
    workload alone, not on what the cache holds, so the same computation always runs the same code (C and the VM
    agree to round-off, not bit for bit)."""
    resolved = resolve_backend(backend)
    if resolved != "auto":
        return resolved
    return "c" if solves >= break_even_solves else "vm"


def generate_source(functions: Sequence[ca.Function], with_jacobian: bool = True) -> str:
    """C source of ``functions`` (and their Jacobians ``jac_<name>`` when ``with_jacobian``)."""
    cg = ca.CodeGenerator("flycas_gen.c", {"with_header": True})
    for f in functions:
        cg.add(f)
        if with_jacobian:
            cg.add(f.jacobian())
    return cg.dump()


@functools.lru_cache(maxsize=8)
def _compiler_version(exe: str) -> str:
    """The first line of ``exe --version`` (once per process: every cache key holds it)."""
    try:
        out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=30)
        return out.stdout.splitlines()[0] if out.stdout else ""
    except (OSError, subprocess.SubprocessError):
        return ""


@functools.lru_cache(maxsize=8)
def native_target(exe: str) -> str:
    """What ``-march=native`` means for the compiler ``exe`` on this CPU, as text for the cache key.

    GCC's resolved target options (``-march=native -Q --help=target``: the architecture and every instruction-set
    extension, enabled or not); else Clang's target CPU and features (from ``-###``); else the machine, CPU model
    and CPU flags of ``/proc/cpuinfo``."""
    def run(args):
        try:
            out = subprocess.run([exe, *args], capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.SubprocessError):
            return ""
        return out.stdout + out.stderr if out.returncode == 0 else ""

    text = run(["-march=native", "-Q", "--help=target"])
    if "-march=" in text:
        return "gcc-target:" + text
    text = run(["-march=native", "-###", "-E", "-x", "c", os.devnull])
    if "target-cpu" in text:
        words = [w.strip('"') for w in text.split()]
        keep = [w for i, w in enumerate(words) if i and words[i - 1] in ("-target-cpu", "-target-feature")]
        return "clang-target:" + " ".join(keep)
    info = [platform.machine(), platform.processor()]
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.split(":")[0].strip() in ("model name", "flags", "Features", "CPU part") and line not in info:
                info.append(line)
    except OSError:
        pass
    return "cpu:" + "\n".join(info)


def _sha256_file(path: pathlib.Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def library_path(source: str, settings: CompilerSettings | None = None, link: Sequence = ()) -> pathlib.Path:
    """Where the library for this source, these settings and these linked libraries lives in the cache (the key
    holds the CPU's target description for ``-march=native`` builds: :func:`native_target`)."""
    settings = settings or CompilerSettings()
    exe = settings.executable() or settings.compiler
    parts = [source, exe, _compiler_version(exe), *settings.all_flags(), *[str(p) for p in link]]
    if settings.march_native:
        parts.append(native_target(exe))
    key = hashlib.sha256("\0".join(parts).encode())
    return cache_dir() / f"flycas-{key.hexdigest()[:24]}.so"


def _rate_file() -> pathlib.Path:
    return cache_dir() / "compile_rate.json"


def _estimated_seconds(n_bytes: int, opt: str) -> float:
    """How long compiling ``n_bytes`` of C at ``opt`` should take: the compiler's start plus the size at the rate
    of the last large build timed at that level in this cache, else at :data:`_SECONDS_PER_BYTE`."""
    try:
        per_byte = 1.0 / float(json.loads(_rate_file().read_text())[opt])
    except (OSError, ValueError, KeyError, TypeError, ZeroDivisionError):
        per_byte = _SECONDS_PER_BYTE.get(opt, 2.0e-5)
    return _COMPILER_START_S + n_bytes * per_byte


def _record_rate(n_bytes: int, seconds: float, opt: str) -> None:
    if n_bytes < _MIN_RATE_BYTES:
        return
    try:
        from .io import write_json_atomic

        try:
            rates = dict(json.loads(_rate_file().read_text()))
        except (OSError, ValueError, TypeError):
            rates = {}
        rates[opt] = n_bytes / max(seconds - _COMPILER_START_S, 1e-3)
        write_json_atomic(_rate_file(), rates)
    except OSError:
        pass  # the estimate is a courtesy; a read-only cache must not stop a build


def _how_long(seconds: float) -> str:
    return "under a second" if seconds < 1.0 else f"about {seconds:.0f} s"


def _notify(message: str) -> None:
    """Tell the user what flycas is waiting for (stderr; FLYCAS_QUIET=1 silences it)."""
    if os.environ.get("FLYCAS_QUIET", "") in ("", "0"):
        print(message, file=sys.stderr, flush=True)


# --- the cross-process build lock ---------------------------------------------------------------------------
def lock_timeout(estimated_s: float = 0.0) -> float:
    """Seconds a process waits for another one's build of the same library before it presumes that build hung and
    compiles the library itself: ``$FLYCAS_BUILD_LOCK_TIMEOUT_S``, else 120 s or five times the estimated build
    time, whichever is longer."""
    env = os.environ.get("FLYCAS_BUILD_LOCK_TIMEOUT_S")
    if env:
        try:
            return max(float(env), 0.0)
        except ValueError:
            pass
    return max(120.0, 5.0 * estimated_s)


class _BuildLock:
    """An exclusive lock on the build of one library, ``fcntl.flock`` on ``<library>.lock``, shared by all processes
    of this machine using the cache.  The file holds the owner's pid, host and start time (for messages); it is
    never deleted (deleting a flock file races with a process that has just opened it), and a dead owner's lock is
    released by the kernel, so a left-over file is not a held lock."""

    def __init__(self, lib: pathlib.Path):
        self.path = lib.with_suffix(".lock")
        self._fd: int | None = None

    def try_acquire(self) -> bool:
        if fcntl is None:  # pragma: no cover - no cross-process lock on this platform
            return True
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return False
        os.ftruncate(fd, 0)
        since = time.strftime("%Y-%m-%d %H:%M:%S")
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()} since {since}\n".encode())
        self._fd = fd
        return True

    def acquire(self, timeout: float) -> bool:
        """Wait up to ``timeout`` seconds for the lock; False if it is still held then."""
        deadline = time.monotonic() + timeout
        pause = 0.02
        while True:
            if self.try_acquire():
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(pause)
            pause = min(2 * pause, 0.25)

    def holder(self) -> str:
        try:
            return self.path.read_text().strip() or "another process"
        except OSError:
            return "another process"

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None


# --- building and publishing ---------------------------------------------------------------------------------
def _log_build(lib: pathlib.Path, settings: CompilerSettings, n_bytes: int, seconds: float, origin: str) -> None:
    """One line per compile in the cache's ``builds.jsonl`` (appended in one write: lines never interleave)."""
    line = json.dumps({"time": round(time.time(), 3), "pid": os.getpid(), "host": socket.gethostname(),
                       "library": lib.name, "opt": settings.opt, "bytes": n_bytes, "seconds": round(seconds, 3),
                       "origin": origin}) + "\n"
    try:
        fd = os.open(lib.parent / "builds.jsonl", os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, line.encode())
        finally:
            os.close(fd)
    except OSError:
        pass  # a record for people; a read-only cache must not stop a build


def _build(source: str, lib: pathlib.Path, settings: CompilerSettings, link: Sequence = (),
           origin: str = "foreground") -> float:
    """Compile ``source`` into ``lib``: into a temporary file, then the checksum record, then the library renamed
    into place (module docstring: record before library); returns the seconds it took."""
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
        tmp_meta = pathlib.Path(tmp) / "meta.json"
        tmp_meta.write_text(json.dumps({"sha256": digest, "compiler": exe, "flags": settings.all_flags()}))
        os.replace(tmp_meta, lib.with_suffix(".json"))  # the record first ...
        os.replace(out, lib)  # ... then the library: a reader never sees a library without its record
    _stats["compiles"] += 1
    seconds = time.perf_counter() - start
    n_bytes = len(source.encode())
    if origin == "foreground":  # background builds run at a lower priority: their rate says little
        _record_rate(n_bytes, seconds, settings.opt)
    _log_build(lib, settings, n_bytes, seconds, origin)
    return seconds


def build_library(source: str, lib: pathlib.Path, settings: CompilerSettings | None = None, link: Sequence = ()
                  ) -> None:
    """Compile ``source`` into the shared library ``lib`` (with its checksum record, published after it), no
    notice, no lock."""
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
    """Entry point of a detached build: argv = [source file, library, opt, compiler, *link].  At lower priority,
    under the library's lock; nothing to do if another process published the library meanwhile."""
    src, lib, opt, compiler, *link = argv
    lib = pathlib.Path(lib)
    try:
        try:
            os.nice(BACKGROUND_NICE)
        except (AttributeError, OSError):  # pragma: no cover - no nice on this platform
            pass
        source = pathlib.Path(src).read_text()
        settings = CompilerSettings(compiler=compiler, opt=opt)
        lock = _BuildLock(lib)
        held = lock.acquire(lock_timeout(_estimated_seconds(len(source), opt)))
        try:
            if not _entry_ok(lib):
                _build(source, lib, settings, link, origin="background")
        finally:
            if held:
                lock.release()
    finally:
        pathlib.Path(src).unlink(missing_ok=True)


_BACKGROUND_MAIN = (
    "import importlib.util, sys\n"
    "spec = importlib.util.spec_from_file_location('flycas_background_build', sys.argv[1])\n"
    "mod = sys.modules[spec.name] = importlib.util.module_from_spec(spec)\n"
    "spec.loader.exec_module(mod)\n"
    "mod._background_build(sys.argv[2:])\n")
"""The detached build process: this module loaded by its path, without the flycas package (whose import costs about
a second of CPU that the run which started the build would share its cores with)."""


def _start_background(source: str, lib: pathlib.Path, settings: CompilerSettings, link: Sequence) -> bool:
    """Start the build of ``lib`` in a detached process at lower priority (unless a build of it is running: its
    lock is held); True if started."""
    try:
        probe = _BuildLock(lib)
        if not probe.try_acquire():
            return False  # somebody is building it and will publish it
        probe.release()
        fd, src = tempfile.mkstemp(suffix=".c", prefix=".flycas-src-", dir=lib.parent)
        with os.fdopen(fd, "w") as fh:
            fh.write(source)
        cmd = [sys.executable, "-c", _BACKGROUND_MAIN, __file__, src, str(lib), settings.opt,
               settings.executable() or settings.compiler, *[str(p) for p in link]]
        _background.append(subprocess.Popen(cmd, start_new_session=True, stdin=subprocess.DEVNULL,
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, close_fds=True))
        return True
    except OSError:
        return False


def wait_for_background_builds(timeout: float | None = None) -> bool:
    """Wait for the background builds this process started (at most ``timeout`` seconds in all); True if none is
    left running.  Scripts and tests that want the cache filled before they exit call it; otherwise the builds
    finish on their own after this process has ended."""
    deadline = None if timeout is None else time.monotonic() + timeout
    for proc in list(_background):
        left = None if deadline is None else max(deadline - time.monotonic(), 0.0)
        try:
            proc.wait(left)
        except subprocess.TimeoutExpired:
            return False
        _background.remove(proc)
    return True


def _announced_build(name: str, source: str, lib: pathlib.Path, settings: CompilerSettings, link: Sequence,
                     note: str = "") -> None:
    """:func:`_build` with one line on stderr before (what, how long, where cached, why) and one after."""
    n_bytes = len(source.encode())
    est = _estimated_seconds(n_bytes, settings.opt)
    _notify(f"flycas: compiling {name} to C once ({n_bytes / 1e3:.0f} kB, {settings.opt}, {_how_long(est)}; once "
            f"per model structure, cached in {lib.parent}){note} ...")
    seconds = _build(source, lib, settings, link)
    _notify(f"flycas: compiled {name} in {seconds:.1f} s")


def _external(f: ca.Function, lib: pathlib.Path) -> ca.Function | None:
    try:
        return ca.external(f.name(), str(lib))
    except RuntimeError:  # present and recorded but unloadable (wrong architecture, ...)
        return None


def _load(f: ca.Function, lib: pathlib.Path, source: str, settings: CompilerSettings, link: Sequence,
          note: str = "") -> ca.Function:
    """Load ``lib``, building it first (under its lock) if it is missing, damaged or unloadable."""
    if _entry_ok(lib):
        ext = _external(f, lib)
        if ext is not None:
            _stats["hits"] += 1
            return ext
    lock = _BuildLock(lib)
    est = _estimated_seconds(len(source.encode()), settings.opt)
    held = lock.try_acquire()
    if not held:
        _stats["lock_waits"] += 1
        timeout = lock_timeout(est)
        _notify(f"flycas: waiting for {lock.holder()}, which is compiling {f.name()} into {lib.parent} (at most "
                f"{timeout:.0f} s) ...")
        held = lock.acquire(timeout)
        if not held:
            _notify(f"flycas: {lib.with_suffix('.lock')} is still held by {lock.holder()} after {timeout:.0f} s; "
                    f"that build is presumed hung: compiling {f.name()} here as well")
    try:
        if _entry_ok(lib):  # published by the process we waited for
            ext = _external(f, lib)
            if ext is not None:
                _stats["hits"] += 1
                return ext
        if lib.exists():
            _stats["rebuilds"] += 1
            note = note or " (rebuilding a damaged cache entry)"
        _announced_build(f.name(), source, lib, settings, link, note)
    finally:
        lock.release()
    return ca.external(f.name(), str(lib))


def _defer(f: ca.Function, lib: pathlib.Path, source: str, settings: CompilerSettings, link: Sequence) -> None:
    """Leave the build of ``lib`` to a background process (started unless one is running), announced once: a
    second request in this process neither starts another build nor repeats the notice."""
    if str(lib) in _deferred:
        return
    started = _start_background(source, lib, settings, link)
    _deferred.add(str(lib))
    _stats["deferred"] += 1
    est = _estimated_seconds(len(source.encode()), settings.opt)
    how = "is being compiled" if started else "is being compiled by another process"
    _notify(f"flycas: {f.name()} runs on the CasADi virtual machine in this run, without waiting for the compiler "
            f"({len(source.encode()) / 1e3:.0f} kB of C, {_how_long(est)}); it {how} in the background into "
            f"{lib.parent} for later runs (backend='c' compiles first)")


def compile_function(f: ca.Function, settings: CompilerSettings | None = None, with_jacobian: bool = True,
                     fallback: bool = True, link: Sequence = (), fast_first: bool | None = None,
                     wait: bool = True) -> ca.Function:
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
    wait : False: never wait for the compiler -- if the library is not in the cache, return ``f`` itself (the
        virtual machine) and compile the library in a detached background process for later requests and
        processes (announced on stderr once per library; the 'auto' backend, module docstring)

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
            if not wait and not _entry_ok(lib):
                if settings.executable() is None:
                    raise FileNotFoundError(settings.compiler)
                _defer(f, lib, source, settings, link)
                return f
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
