"""Variational extensions of a periodic ODE: the orbit together with a Floquet eigenfunction.

The defining conditions of fold, period-doubling and Neimark-Sacker bifurcations of periodic orbits are linear
boundary value problems along the orbit (Doedel, Govaerts & Kuznetsov, SIAM J. Numer. Anal. 41, 2002; the "fully
extended systems" of AUTO).  Appending them to the orbit's ODE gives an ordinary :class:`PeriodicODE` whose states
are the orbit *and* the eigenfunction, so every transcription discretises both in one go.  Runge-Kutta and
collocation methods commute with linearisation: the eigenfunction part of the discretised extended ODE is exactly
the linearisation of the discretised orbit, so its multiplier is a multiplier of the very interval Jacobians that
:mod:`flycas.periodic.floquet` uses -- to round-off, not merely to the transcription's accuracy.

:func:`eigen_ode` -- a multiplier e^{i theta} (Neimark-Sacker; period doubling at theta = pi; the fold of a forced
orbit at theta = 0).  States (x, v_r, v_i), one extra parameter ``theta`` [rad]::

    dx/dt = f(x, p),    dv_r/dt = f_x v_r,    dv_i/dt = f_x v_i,
    v(T) = e^{i theta} v(0)   with v = v_r + i v_i, i.e.  v_r(T) = cos(theta) v_r(0) - sin(theta) v_i(0),
                                                         v_i(T) = sin(theta) v_r(0) + cos(theta) v_i(0),

so M v(0) = e^{i theta} v(0) with M the monodromy matrix.  The transcription imposes periodicity on every state;
:mod:`flycas.periodic.system` twists the eigenfunction's wrap-around equation by the rotation (theta does not
enter the right-hand side).  The scale of v is fixed by the average ``eigen_norm`` = |v_r / s|^2 + |v_i / s|^2 (s the
state scale; its period mean is set to 1) and its complex phase by a gauge against a reference eigenfunction.  The
Floquet form p = e^{-i theta t / T} v, which is periodic and would need no twist, was measured to be worse: the
transcription of dp/dt = f_x p - i (theta / T) p is not the linearisation of the transcribed orbit (a discrepancy of
the transcription's order, 2e-10 in the period-doubling parameter of the Rossler system on 40 x 4 collocation).
Period doubling is the same system at theta = pi: there M v = -v for a real v, and with theta free the system stays
regular (the derivatives of the eigenvalue condition in the parameter and in theta are real and imaginary
respectively), with theta = pi on the solution -- one system serves both curves, at twice the unknowns of the real
antiperiodic formulation.

:func:`jordan_ode` -- the fold of an autonomous orbit, where the trivial multiplier 1 becomes double.  States
(x, q), one extra parameter ``kappa``::

    dx/dt = f(x, p),    dq/dt = f_x q + kappa f(x, p),    q periodic,  int q . x_ref' dtau = 0,
    int |q / s|^2 dtau + kappa^2 = 1

(AUTO's fold of periodic orbits): (q, kappa T) is the null vector (delta x, delta T) of the periodic BVP's
Jacobian at fixed parameters, orthogonal to the flow direction -- exactly so for the transcribed problem, whose
derivative in T is the transcribed f.  Generically kappa != 0 and q is the generalised eigenvector of the Jordan
block at 1; for an isochronous orbit (a period independent of the amplitude, as in the Hopf normal form) kappa = 0
and q is a second eigenvector of 1.  The normalisation is the average ``eigen_norm`` = |q / s|^2 + kappa^2 (kappa is
constant in time, so its period mean is kappa^2).  Away from a fold no such (q, kappa) exists.

Both carry the ODE's own averages first (so extra conditions on them still apply), then their own.  Their
right-hand sides are about 2.6 times the ODE's, and the Jacobian that the compiled backend generates with them is
large: for the model fly 3.9 MB of C, 140 s to compile at -O3 but 14 s at -O1, which runs as fast (51 vs 58 us per
point of the Jacobian, measured) -- so :class:`VariationalODE` compiles at -O1.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from .ode import AUTONOMOUS, PeriodicODE

__all__ = ["VariationalODE", "eigen_ode", "jordan_ode", "EIGEN", "JORDAN", "THETA", "KAPPA", "EIGEN_NORM"]

EIGEN, JORDAN = "eigen", "jordan"
THETA = "theta"
"""The name of the eigen extension's extra parameter, the argument of the multiplier [rad]."""
KAPPA = "kappa"
"""The name of the jordan extension's extra parameter, delta T / T of the fold's null vector."""
EIGEN_NORM = "eigen_norm"
"""The name of the eigen extension's normalisation average."""

COMPILE_FLAGS = ("-O1", "-fPIC", "-shared")


class VariationalODE(PeriodicODE):
    """A :class:`PeriodicODE` built by :func:`eigen_ode` or :func:`jordan_ode` (see the module docstring).

    Extra attributes: ``base`` (the ODE it extends), ``extension`` ('eigen' or 'jordan'), ``n_x`` (the number of
    orbit states, the first ones), ``n_copies`` (eigenfunction components: 2 or 1).
    """

    base: PeriodicODE
    extension: str
    n_x: int
    n_copies: int

    def phase_rhs(self, backend: str = "vm") -> ca.Function:
        """As :meth:`PeriodicODE.phase_rhs`; the compiled one is built at -O1 (module docstring)."""
        if backend not in ("c", "auto"):
            return super().phase_rhs(backend)
        if getattr(self, "_compiled_rhs", None) is None:  # [backend policy: as hook 1 in PeriodicODE.phase_rhs]
            from ..backend import CompilerSettings, compile_function

            f = compile_function(super().phase_rhs("vm"), settings=CompilerSettings(flags=COMPILE_FLAGS),
                                 wait=backend == "c")
            if backend == "auto" and f.class_name() != "External":
                return f  # on the VM for now, the library compiled in the background (not remembered)
            self._compiled_rhs = f
        return self._compiled_rhs


def _symbols(ode: PeriodicODE, Sym):
    x = Sym.sym("x", ode.ns)
    p = Sym.sym("p", ode.n_p)
    t = Sym.sym("t")
    args = (x, p) if ode.kind == AUTONOMOUS else (x, t, p)
    return x, t, p, args


def _build(ode: PeriodicODE, extension: str) -> VariationalODE:
    n = ode.ns
    s = ca.DM(ode.state_scale)
    for Sym in (ca.SX, ca.MX):
        try:
            x, t, p, args = _symbols(ode, Sym)
            fx = ode.f(*args)
            if extension == EIGEN:
                qr, qi = Sym.sym("v_r", n), Sym.sym("v_i", n)
                pe = ca.vertcat(p, Sym.sym(THETA))  # theta enters the twisted boundary condition only
                rhs = ca.vertcat(fx, ca.jtimes(fx, x, qr), ca.jtimes(fx, x, qi))
                X = ca.vertcat(x, qr, qi)
                own = [ca.sumsqr(qr / s) + ca.sumsqr(qi / s)]
            else:
                q, kappa = Sym.sym("q", n), Sym.sym(KAPPA)
                pe = ca.vertcat(p, kappa)
                rhs = ca.vertcat(fx, ca.jtimes(fx, x, q) + kappa * fx)
                X = ca.vertcat(x, q)
                own = [ca.sumsqr(q / s) + kappa ** 2]
            base_avg = [ode.averages(*args)] if ode.averages is not None else []
            ins = [X, pe] if ode.kind == AUTONOMOUS else [X, t, pe]
            outs = [rhs]
            avg = ca.vertcat(*(base_avg + own)) if (base_avg or own) else None
            if Sym is ca.SX:
                outs = ca.cse(outs)
                avg = ca.cse(avg) if avg is not None else None
            f = ca.Function(f"{ode.name}_{extension}", ins, outs)
            g = ca.Function(f"{ode.name}_{extension}_averages", ins, [avg]) if avg is not None else None
            break
        except RuntimeError:
            if Sym is ca.MX:
                raise
    copies = 2 if extension == EIGEN else 1
    names = list(ode.state_names)
    if extension == EIGEN:
        names += [f"v_r_{k}" for k in ode.state_names] + [f"v_i_{k}" for k in ode.state_names]
    else:
        names += [f"q_{k}" for k in ode.state_names]
    avg_names = list(ode.average_names) + [EIGEN_NORM]
    pnames = list(ode.param_names) + [THETA if extension == EIGEN else KAPPA]
    pscale = np.r_[ode.param_scale, [1.0]]
    pdef = None if ode.param_defaults is None else np.r_[ode.param_defaults, [0.0]]
    scale = np.tile(ode.state_scale, copies + 1)
    common = dict(averages=g, average_names=avg_names or None, state_scale=scale, param_scale=pscale,
                  param_defaults=pdef, name=f"{ode.name}_{extension}")
    if ode.kind == AUTONOMOUS:
        out = VariationalODE.autonomous(f, names, pnames, **common)
    else:
        pe = ca.SX.sym("p", len(pnames))
        period = ca.Function("period", [pe], [ode.period_function(pe[: ode.n_p])])
        out = VariationalODE.forced(f, period, names, pnames, **common)
    out.base, out.extension, out.n_x, out.n_copies = ode, extension, n, copies
    return out


@functools.lru_cache(maxsize=16)
def eigen_ode(ode: PeriodicODE) -> VariationalODE:
    """The orbit with a Floquet eigenfunction of multiplier e^{i theta} (module docstring); cached by content."""
    return _build(ode, EIGEN)


@functools.lru_cache(maxsize=16)
def jordan_ode(ode: PeriodicODE) -> VariationalODE:
    """The orbit with the generalised eigenvector of an autonomous fold (module docstring); cached by content."""
    if ode.kind != AUTONOMOUS:
        from ..errors import FlycasError

        raise FlycasError("jordan_ode: the fold of a forced orbit is a multiplier +1 (use eigen_ode, theta = 0)")
    return _build(ode, JORDAN)
