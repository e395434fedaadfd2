"""The definition of a periodic-orbit problem's ODE: :class:`PeriodicODE`, autonomous or forced.

Two kinds of ODE have periodic orbits, and both are first-class:

*autonomous*  ``dx/dt = f(x, p)``
    A limit cycle's period T is an unknown of the boundary value problem.  Time shifts of an orbit are orbits, so
    one scalar *phase condition* (:mod:`flycas.periodic.conditions`) selects one of them, and the monodromy matrix
    has the trivial multiplier 1 (eigenvector f(x(0))), which the solution identifies and reports as such.
*forced*  ``dx/dt = f(x, t, p)``, T-periodic in t
    The period is that of the forcing: a constant, or a CasADi Function of the parameters (a wing-beat frequency
    may be a parameter, even a free one).  The orbit starts at t = 0; there is no phase condition and no trivial
    multiplier.

Every transcription works in the phase tau = t/T in [0, 1], on ``dx/dtau = T f``: the same mesh serves every
period, and the period can be an unknown.

Optionally an ODE carries *averages*: a CasADi Function g with the signature of f whose mean over one period,
``(1/T) int_0^T g dt = int_0^1 g dtau``, is reported by name and can be prescribed by an extra condition (the mean
climb speed of a flier, the mean power of an oscillator).

Identity
--------
Two PeriodicODEs are equal, and hash equal, when their :attr:`PeriodicODE.digest` is -- a SHA-256 of the serialized Functions,
the period, the names and the scales.  Transcriptions and solvers are cached on it, so two ODEs that differ only
in a constant get their own discretisations and their own orbits (a label chosen by the user could not promise
that).
"""

from __future__ import annotations

import hashlib
import math
from typing import Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import FlycasError

__all__ = ["PeriodicODE", "AUTONOMOUS", "FORCED"]

AUTONOMOUS, FORCED = "autonomous", "forced"


def _names(names, n: int, what: str, prefix: str) -> tuple[str, ...]:
    if names is None:
        return tuple(f"{prefix}{i}" for i in range(n))
    names = tuple(str(v) for v in names)
    if len(names) != n:
        raise FlycasError(f"{what}: {len(names)} names for {n} entries")
    if len(set(names)) != n:
        raise FlycasError(f"{what} must be distinct, got {names}")
    return names


def _scale(values, names: Sequence[str], what: str, default: float = 1.0) -> np.ndarray:
    """Positive typical magnitudes, given as a sequence (in the order of ``names``) or a {name: value} dict."""
    n = len(names)
    if values is None:
        return np.full(n, float(default))
    if isinstance(values, Mapping):
        unknown = set(values) - set(names)
        if unknown:
            raise FlycasError(f"{what}: unknown name {sorted(unknown)[0]!r} (names: {', '.join(names)})")
        out = np.array([float(values.get(k, default)) for k in names])
    else:
        out = np.asarray(values, dtype=float).ravel()
        if out.shape != (n,):
            raise FlycasError(f"{what}: expected {n} values, got shape {out.shape}")
    if not np.all(np.isfinite(out) & (out > 0)):
        raise FlycasError(f"{what}: every scale must be a finite positive number, got {out.tolist()}")
    return out


def _check_function(f, n_in: int, what: str) -> None:
    if not isinstance(f, ca.Function):
        raise FlycasError(f"{what}: expected a casadi.Function, got {type(f).__name__}")
    if f.n_in() != n_in:
        raise FlycasError(f"{what}: expected {n_in} inputs, {f.name()} has {f.n_in()}")
    for i in range(f.n_in()):
        if f.size2_in(i) != 1:
            raise FlycasError(f"{what}: input {f.name_in(i)!r} must be a column vector, is {f.size_in(i)}")


class PeriodicODE:
    """An ODE whose periodic orbits :func:`flycas.periodic.solve_periodic` computes.

    Build one with :meth:`autonomous` or :meth:`forced`; the constructor is not public API.

    Attributes
    ----------
    kind : 'autonomous' or 'forced'
    f : casadi.Function, (x, p) -> dx/dt or (x, t, p) -> dx/dt
    ns, n_p, nq : numbers of states, parameters and averages
    state_names, param_names, average_names : tuples of str
    state_scale, param_scale : (ns,), (n_p,) typical magnitudes; unknowns and residuals are divided by them so
        that they are O(1) for the solvers
    param_defaults : (n_p,) values used for parameters a solve does not name, or None (then all must be named)
    digest : SHA-256 of the content (see the module docstring)
    """

    def __init__(self, kind, f, period, averages, state_names, param_names, average_names, state_scale,
                 param_scale, param_defaults, name):
        self.kind = kind
        self.f = f
        n_in = 2 if kind == AUTONOMOUS else 3
        _check_function(f, n_in, "f")
        self.ns = f.size1_in(0)
        self.n_p = f.size1_in(n_in - 1)
        if kind == FORCED and f.size1_in(1) != 1:
            raise FlycasError(f"f: the time input {f.name_in(1)!r} must be a scalar")
        if f.n_out() != 1 or f.size_out(0) != (self.ns, 1):
            raise FlycasError(f"f must return one ({self.ns}, 1) vector dx/dt, {f.name()} returns "
                              f"{[f.size_out(i) for i in range(f.n_out())]}")
        self.state_names = _names(state_names, self.ns, "state_names", "x")
        self.param_names = _names(param_names, self.n_p, "param_names", "p")
        self.averages = averages
        if averages is not None:
            _check_function(averages, n_in, "averages")
            if averages.n_out() != 1 or averages.size2_out(0) != 1:
                raise FlycasError("averages must return one column vector")
            if averages.size1_in(0) != self.ns or averages.size1_in(n_in - 1) != self.n_p:
                raise FlycasError("averages must take the same inputs as f")
            self.nq = averages.size1_out(0)
        else:
            self.nq = 0
        self.average_names = _names(average_names, self.nq, "average_names", "mean_")
        reserved = {"period"} & set(self.average_names)
        if reserved:
            raise FlycasError("'period' is reserved: it names the period in conditions")
        self.state_scale = _scale(state_scale, self.state_names, "state_scale")
        self.param_scale = _scale(param_scale, self.param_names, "param_scale")
        if param_defaults is not None:
            param_defaults = np.asarray(param_defaults, dtype=float).ravel()
            if param_defaults.shape != (self.n_p,):
                raise FlycasError(f"param_defaults: expected {self.n_p} values")
        self.param_defaults = param_defaults
        self.name = str(name or f.name())
        if kind == FORCED:
            if isinstance(period, ca.Function):
                _check_function(period, 1, "period")
                if period.size1_in(0) != self.n_p or period.size_out(0) != (1, 1):
                    raise FlycasError(f"period must map the {self.n_p} parameters to one number")
                self.period_function = period
            else:
                T = float(period)
                if not (math.isfinite(T) and T > 0):
                    raise FlycasError(f"period = {period!r}: expected a positive number or a casadi.Function of p")
                p = ca.SX.sym("p", self.n_p)
                self.period_function = ca.Function("period", [p], [ca.DM(T)])
        else:
            self.period_function = None
        self._phase_rhs: dict[str, ca.Function] = {}
        self._digest: str | None = None

    # --- constructors ------------------------------------------------------------------------------------------
    @classmethod
    def autonomous(cls, f: ca.Function, state_names=None, param_names=None, *, averages: ca.Function | None = None,
                   average_names=None, state_scale=None, param_scale=None, param_defaults=None,
                   name: str | None = None) -> "PeriodicODE":
        """An autonomous ODE dx/dt = f(x, p); its periodic orbits have an unknown period.

        Parameters
        ----------
        f : casadi.Function (x[ns], p[n_p]) -> dx/dt[ns]
        state_names, param_names : names of the states and parameters (default x0.., p0..)
        averages : optional casadi.Function (x, p) -> g[nq]; the period means of g are reported by name
        average_names : names of the averages (default mean_0, ...)
        state_scale, param_scale : typical magnitudes (sequence or {name: value}; default 1)
        param_defaults : values for parameters a solve does not name (default: every parameter must be named)
        name : a label for messages (not used for identity)

        Examples
        --------
        >>> import casadi as ca
        >>> from flycas.periodic import PeriodicODE
        >>> x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
        >>> f = ca.Function("vdp", [x, p], [ca.vertcat(x[1], p * (1 - x[0]**2) * x[1] - x[0])])
        >>> ode = PeriodicODE.autonomous(f, ["x", "y"], ["mu"])
        >>> ode.kind, ode.ns, ode.n_p
        ('autonomous', 2, 1)
        """
        return cls(AUTONOMOUS, f, None, averages, state_names, param_names, average_names, state_scale,
                   param_scale, param_defaults, name)

    @classmethod
    def forced(cls, f: ca.Function, period, state_names=None, param_names=None, *,
               averages: ca.Function | None = None, average_names=None, state_scale=None, param_scale=None,
               param_defaults=None, name: str | None = None) -> "PeriodicODE":
        """A T-periodically forced ODE dx/dt = f(x, t, p).

        Parameters
        ----------
        f : casadi.Function (x[ns], t, p[n_p]) -> dx/dt[ns], T-periodic in t
        period : the forcing period T (same time unit as t): a positive number, or a casadi.Function
            (p) -> T when it depends on a parameter
        state_names, param_names, averages, average_names, state_scale, param_scale, param_defaults, name :
            as for :meth:`autonomous`, with averages of signature (x, t, p) -> g
        """
        return cls(FORCED, f, period, averages, state_names, param_names, average_names, state_scale,
                   param_scale, param_defaults, name)

    # --- identity ----------------------------------------------------------------------------------------------
    @property
    def digest(self) -> str:
        """SHA-256 of everything that defines the ODE (the serialized Functions, names, scales)."""
        if self._digest is None:
            h = hashlib.sha256()
            parts = [self.kind, self.f.serialize(),
                     self.period_function.serialize() if self.period_function is not None else "",
                     self.averages.serialize() if self.averages is not None else "",
                     repr(self.state_names), repr(self.param_names), repr(self.average_names),
                     self.state_scale.tobytes().hex(), self.param_scale.tobytes().hex(),
                     "" if self.param_defaults is None else self.param_defaults.tobytes().hex()]
            for part in parts:
                h.update(part.encode() if isinstance(part, str) else part)
                h.update(b"\0")
            self._digest = h.hexdigest()
        return self._digest

    def __hash__(self) -> int:
        return hash(self.digest)

    def __getstate__(self):
        # results are plain data: a pickled ODE carries its Functions (serialised by CasADi) and names, not the
        # compiled right-hand sides of this process (rebuilt, or found in the library cache, on first use)
        state = dict(self.__dict__)
        state["_phase_rhs"] = {}
        state.pop("_compiled_rhs", None)
        return state

    def __eq__(self, other) -> bool:
        return isinstance(other, PeriodicODE) and other.digest == self.digest

    def __repr__(self) -> str:
        return (f"PeriodicODE.{self.kind}({self.name!r}, states={list(self.state_names)}, "
                f"params={list(self.param_names)})")

    @property
    def autonomous_kind(self) -> bool:
        return self.kind == AUTONOMOUS

    # --- values ------------------------------------------------------------------------------------------------
    def param_vector(self, params) -> np.ndarray:
        """The (n_p,) parameter vector from a {name: value} dict (or a sequence in the order of param_names)."""
        if params is None:
            params = {}
        if isinstance(params, Mapping):
            unknown = [k for k in params if k not in self.param_names]
            if unknown:
                import difflib

                close = difflib.get_close_matches(str(unknown[0]), self.param_names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise FlycasError(f"params: unknown parameter {unknown[0]!r}{hint} "
                                  f"(parameters: {', '.join(self.param_names)})")
            missing = [k for k in self.param_names if k not in params]
            if missing and self.param_defaults is None:
                raise FlycasError(f"params: no value for {', '.join(missing)} (the ODE has no defaults)")
            base = self.param_defaults if self.param_defaults is not None else np.zeros(self.n_p)
            out = np.array([float(params[k]) if k in params else base[i] for i, k in enumerate(self.param_names)])
        else:
            out = np.asarray(params, dtype=float).ravel()
            if out.shape != (self.n_p,):
                raise FlycasError(f"params: expected {self.n_p} values ({', '.join(self.param_names)}), "
                                  f"got shape {out.shape}")
        if not np.all(np.isfinite(out)):
            bad = self.param_names[int(np.argmin(np.isfinite(out)))]
            raise FlycasError(f"params: {bad} = {out[self.param_names.index(bad)]!r} is not finite")
        return out

    def param_dict(self, p) -> dict[str, float]:
        return {k: float(v) for k, v in zip(self.param_names, np.asarray(p, dtype=float).ravel())}

    def period_of(self, p) -> float:
        """The forcing period at the parameter vector ``p`` (forced ODEs only)."""
        if self.period_function is None:
            raise FlycasError("an autonomous ODE has no forcing period: its period is an unknown")
        return float(self.period_function(np.asarray(p, dtype=float)))

    # --- phase time ------------------------------------------------------------------------------------------
    def phase_rhs(self, backend: str = "vm") -> ca.Function:
        """(x, tau, p, T) -> (dx/dtau, dq/dtau) = T (f, g) at t = T tau: the right-hand side every transcription uses.

        ``backend`` 'vm' gives an SX Function for CasADi's virtual machine (inlined, common subexpressions merged);
        'c' the same compiled to C (:func:`flycas.backend.compile_function`, cached by content hash); 'auto' the
        compiled one if its library is in the cache, else the SX Function while the library is compiled in the
        background (:mod:`flycas.backend`: a one-off problem does not wait for the compiler).
        """
        if backend not in self._phase_rhs:
            if backend == "vm":
                self._phase_rhs[backend] = self._build_phase_rhs()
            elif backend in ("c", "auto"):  # [backend policy hook 1 of 2: the right-hand side]
                from ..backend import compile_function

                f = compile_function(self.phase_rhs("vm"), wait=backend == "c")
                if backend == "c" or f.class_name() == "External":
                    self._phase_rhs[backend] = f
                return f  # 'auto' on the VM is not remembered: a later request may find the finished library
            else:
                from ..backend import resolve_backend

                resolve_backend(backend)  # raises with the allowed names
        return self._phase_rhs[backend]

    def _build_phase_rhs(self) -> ca.Function:
        for Sym in (ca.SX, ca.MX):
            try:
                x, tau, p, T = Sym.sym("x", self.ns), Sym.sym("tau"), Sym.sym("p", self.n_p), Sym.sym("T")
                args = (x, p) if self.kind == AUTONOMOUS else (x, T * tau, p)
                dx = T * self.f(*args)
                dq = T * self.averages(*args) if self.averages is not None else Sym.zeros(0, 1)
                outs = ca.cse([dx, dq]) if Sym is ca.SX else [dx, dq]
                return ca.Function(f"{self.name}_phase", [x, tau, p, T], outs, ["x", "tau", "p", "T"],
                                   ["dx", "dq"])
            except RuntimeError:
                if Sym is ca.MX:
                    raise
        raise AssertionError("unreachable")
