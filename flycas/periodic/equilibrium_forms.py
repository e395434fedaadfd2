"""The derivatives of an autonomous ODE's right-hand side at a point, as CasADi Functions: :func:`forms`.

Equilibria, their continuation and the normal forms of their bifurcations need, at a point (x, p) of
``dx/dt = f(x, p)``, exact derivatives only -- CasADi's algorithmic differentiation, never finite differences:

``J(x, p)``              df/dx, (ns, ns)
``fp(x, p)``             df/dp, (ns, n_p)
``B(x, p, u, v)``        the second derivative d^2 f/dx^2 [u, v] (a symmetric bilinear form; Kuznetsov's B)
``C(x, p, u, v, w)``     the third derivative d^3 f/dx^3 [u, v, w] (a symmetric trilinear form; Kuznetsov's C)
``Jp(x, p, u, dp)``      the mixed derivative d/dp (J u) [dp]: how the Jacobian's action changes with p

each built as nested directional derivatives (``jtimes``), so that a form costs a few evaluations of f's graph and
never the full derivative tensor.  The forms take real vectors; :meth:`Forms.B_complex` and
:meth:`Forms.C_complex` extend them to complex arguments by multilinearity (B(u_r + i u_i, v) = B(u_r, v) + i
B(u_i, v), ...), which is how the normal-form coefficients of :mod:`flycas.periodic.hopf` use them.

The Functions are SX graphs when f can be evaluated on SX symbols (every expression graph without calls to
external code), MX graphs otherwise; they are cached by the ODE's content digest.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from ..errors import FlycasError
from .ode import PeriodicODE

__all__ = ["Forms", "forms", "check_autonomous"]


def check_autonomous(ode, what: str = "ode") -> None:
    """Raise FlycasError unless ``ode`` is an autonomous :class:`~flycas.periodic.ode.PeriodicODE`."""
    if not isinstance(ode, PeriodicODE):
        raise FlycasError(f"{what}: expected a PeriodicODE, got {type(ode).__name__}")
    if not ode.autonomous_kind:
        raise FlycasError(f"{what}: equilibria are defined for autonomous ODEs (PeriodicODE.autonomous); "
                          f"{ode.name!r} is forced")


class Forms:
    """The derivative Functions of one autonomous ODE (module docstring).  Build with :func:`forms`."""

    def __init__(self, ode: PeriodicODE):
        self.ns, self.n_p = ode.ns, ode.n_p
        for Sym in (ca.SX, ca.MX):
            try:
                self._build(ode, Sym)
                break
            except RuntimeError:
                if Sym is ca.MX:
                    raise
        self.sym = Sym

    def _build(self, ode, Sym) -> None:
        n, m = ode.ns, ode.n_p
        x, p = Sym.sym("x", n), Sym.sym("p", m)
        u, v, w, dp = Sym.sym("u", n), Sym.sym("v", n), Sym.sym("w", n), Sym.sym("dp", m)
        f = ode.f(x, p)
        Ju = ca.jtimes(f, x, u)
        Buv = ca.jtimes(Ju, x, v)
        Cuvw = ca.jtimes(Buv, x, w)
        self.f = ca.Function("f", [x, p], [f], ["x", "p"], ["f"])
        self.J = ca.Function("J", [x, p], [ca.jacobian(f, x)], ["x", "p"], ["J"])
        self.fp = ca.Function("fp", [x, p], [ca.jacobian(f, p)], ["x", "p"], ["fp"])
        self.B = ca.Function("B", [x, p, u, v], [Buv], ["x", "p", "u", "v"], ["B"])
        self.C = ca.Function("C", [x, p, u, v, w], [Cuvw], ["x", "p", "u", "v", "w"], ["C"])
        self.Jp = ca.Function("Jp", [x, p, u, dp], [ca.jtimes(Ju, p, dp)], ["x", "p", "u", "dp"], ["Jp"])

    # --- numeric evaluation --------------------------------------------------------------------------------
    def rhs(self, x, p) -> np.ndarray:
        return np.asarray(self.f(x, p), dtype=float).ravel()

    def jacobian(self, x, p) -> np.ndarray:
        return np.asarray(self.J(x, p), dtype=float).reshape(self.ns, self.ns)

    def param_jacobian(self, x, p) -> np.ndarray:
        return np.asarray(self.fp(x, p), dtype=float).reshape(self.ns, self.n_p)

    def B_complex(self, x, p, u, v) -> np.ndarray:
        """B(u, v) for complex u, v (bilinearity)."""
        u, v = np.asarray(u, dtype=complex), np.asarray(v, dtype=complex)
        b = lambda a, c: np.asarray(self.B(x, p, a, c), dtype=float).ravel()  # noqa: E731
        re = b(u.real, v.real) - b(u.imag, v.imag)
        im = b(u.real, v.imag) + b(u.imag, v.real)
        return re + 1j * im

    def C_complex(self, x, p, u, v, w) -> np.ndarray:
        """C(u, v, w) for complex u, v, w (trilinearity: eight real evaluations)."""
        parts = [np.asarray(a, dtype=complex) for a in (u, v, w)]
        out = np.zeros(self.ns, dtype=complex)
        for mask in range(8):
            args, coef = [], 1.0 + 0j
            for k, a in enumerate(parts):
                if mask >> k & 1:
                    args.append(a.imag)
                    coef *= 1j
                else:
                    args.append(a.real)
            if all(np.any(a) for a in args):
                out += coef * np.asarray(self.C(x, p, *args), dtype=float).ravel()
        return out

    def Jp_complex(self, x, p, u, dp) -> np.ndarray:
        """d/dp (J u)[dp] for a complex u."""
        u = np.asarray(u, dtype=complex)
        j = lambda a: np.asarray(self.Jp(x, p, a, dp), dtype=float).ravel()  # noqa: E731
        return j(u.real) + 1j * j(u.imag)


@functools.lru_cache(maxsize=32)
def forms(ode: PeriodicODE) -> Forms:
    """The :class:`Forms` of an autonomous ODE, cached by its content digest."""
    check_autonomous(ode)
    return Forms(ode)
