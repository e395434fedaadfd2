"""A cycle-averaged linear model of hovering pitch stability, and its passive-stability condition.

Near hover the longitudinal dynamics of a flapping flier are often reduced to the wing-beat averages of the forces
(Taylor & Thomas 2003; Sun & Xiong 2005; the pitch-instability theory of Ristroph et al. 2013, J. R. Soc.
Interface 10, 20130237, which predicts "passive stabilization with high body drag").  With the horizontal speed u,
the pitch theta (top forward positive, docs/MODEL.md) and the pitch rate q::

    m  du/dt = X_u u + X_theta theta + X_q q
    I  dq/dt = M_u u + M_theta theta + M_q q,        dtheta/dt = q

where X_theta = mean lift (tilting the lift vector), M_theta the weight torque of the wings above the COM, and
X_u, X_q, M_u, M_q the beat-averaged aerodynamic derivatives.  The characteristic polynomial is
s^3 + a2 s^2 + a1 s + a0 with a2 = -(X_u/m + M_q/I), a1 = (X_u M_q - X_q M_u)/(m I) - M_theta/I and
a0 = (X_u M_theta - X_theta M_u)/(m I) (= -g M_u / I for X_theta = m g, M_theta = 0); by Routh-Hurwitz the hover is
passively stable iff

    a2 > 0,   a0 > 0,   a2 a1 > a0.

For wings alone, modelled as one drag b_w (u + d q) at the height d of their centre of drag, X_u = -b_w,
X_q = M_u = -b_w d, M_q = -b_w d^2, so a1 = 0: hovering is unstable.  A surface with linear drag b_s at height z_s
adds -b_s, -b_s z_s, -b_s z_s, -b_s z_s^2, and a1 = b_w b_s (d - z_s)^2 / (m I) > 0 -- the surface stabilises through
the *separation* of its drag from the wings' centre of drag, not through damping alone: a surface at the wings'
centre of drag (z_s = d) never helps, and a0 > 0 needs the combined centre of drag above the COM.  Quadratic drag
has no derivative at rest, so only the linear (low-Reynolds-number) part of a surface's drag enters at hover.

:func:`linear_pitch_model` measures the derivatives on the full model (tethered fly, central differences of the
beat-averaged aerodynamic loads, :mod:`flycas.model`), so the condition can be compared with the Floquet
multipliers of the periodic orbit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from . import dynamics as dyn
from .model import FlyModel, ModelOptions
from .params import FlyParams, ParamView
from .states import rest_state

__all__ = ["LinearPitchModel", "linear_pitch_model", "critical_surface_drag"]


@dataclass(frozen=True)
class LinearPitchModel:
    """The cycle-averaged linear pitch model (module docstring).  Units: mg, mm, ms, rad.

    Attributes
    ----------
    m, I : mass [mg] and mean pitch inertia about the COM [mg mm^2] of body and wings
    X_u, X_theta, X_q, M_u, M_theta, M_q : derivatives [mg/ms, mg mm/ms^2, mg mm/ms, mg mm/ms, mg mm^2/ms^2,
        mg mm^2/ms]
    period : wing-beat period T [ms]
    """

    m: float
    I: float
    X_u: float
    X_theta: float
    X_q: float
    M_u: float
    M_theta: float
    M_q: float
    period: float

    @property
    def matrix(self) -> np.ndarray:
        """d/dt (u, theta, q) = A (u, theta, q)."""
        m, I = self.m, self.I
        return np.array([[self.X_u / m, self.X_theta / m, self.X_q / m], [0.0, 0.0, 1.0],
                         [self.M_u / I, self.M_theta / I, self.M_q / I]])

    @property
    def coefficients(self) -> tuple[float, float, float]:
        """(a2, a1, a0) of the characteristic polynomial s^3 + a2 s^2 + a1 s + a0."""
        c = np.poly(self.matrix)
        return float(c[1]), float(c[2]), float(c[3])

    @property
    def routh_hurwitz_margin(self) -> float:
        """min(a2, a0, a2 a1 - a0) scaled to [1/ms^3]: positive iff passively stable."""
        a2, a1, a0 = self.coefficients
        return min(a2 ** 3, a0, a2 * a1 - a0)

    @property
    def stable(self) -> bool:
        return self.routh_hurwitz_margin > 0

    def multipliers(self) -> np.ndarray:
        """exp(lambda T) of the eigenvalues, sorted by modulus (comparable with the Floquet multipliers)."""
        mu = np.exp(np.linalg.eigvals(self.matrix) * self.period)
        return mu[np.argsort(-np.abs(mu))]

    def with_surface(self, b: float, z: float) -> "LinearPitchModel":
        """Add a linear drag b [mg/ms] acting at height z [mm] on the body axis."""
        return replace(self, X_u=self.X_u - b, X_q=self.X_q - b * z, M_u=self.M_u - b * z, M_q=self.M_q - b * z * z)

    @property
    def centre_of_drag_mm(self) -> float:
        """Height of the centre of horizontal drag above the COM, M_u / X_u [mm]."""
        return self.M_u / self.X_u


@functools.lru_cache(maxsize=8)
def _averaged_loads(options: ModelOptions):
    """(x, t, p) -> [F_x, M_y, F_z, M_y_weight] of the tethered fly (a_b = beta_b = 0), lab = body at theta = 0."""
    model = FlyModel.build(options)
    x, t, p = ca.SX.sym("x", 13), ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    out = model.body_loads(x, t, p, ca.SX.zeros(3), ca.SX.zeros(3))
    names = model.body_loads.name_out()
    F, tau = out[names.index("F_aero")], out[names.index("tau_aero")]
    Fb, tb = model.body_aero_loads(x, t, p)
    weight_tau = out[names.index("tau_wing_weight")]
    return ca.Function("tethered_xz", [x, t, p], [ca.vertcat(F[0] + Fb[0], tau[1] + tb[1], F[2] + Fb[2],
                                                             weight_tau[1])])


@functools.lru_cache(maxsize=8)
def _pitch_inertia(options: ModelOptions):
    """(t, p) -> I_yy of body + wings about the body COM at rest [mg mm^2]."""
    model = FlyModel.build(options)
    t, p = ca.SX.sym("t"), ca.SX.sym("p", model.n_p)
    P = ParamView(p)
    bs = dyn.split_state(ca.DM(rest_state()))
    I = dyn.body_inertia(P)[1, 1]
    for ws in dyn.wing_states(bs, t, P, kinematics=options.kinematics):
        Iw = dyn.wing_inertia_body(P, ws.motion)
        I = I + Iw[1, 1] + P.wing_mass * (ws.p[0] ** 2 + ws.p[2] ** 2)
    return ca.Function("pitch_inertia", [t, p], [I])


def linear_pitch_model(params: FlyParams, options: ModelOptions | None = None, n_time: int = 400,
                       du: float = 1e-3, dq: float = 1e-4, dtheta: float = 1e-3) -> LinearPitchModel:
    """Measure the cycle-averaged derivatives of the full model at ``params`` (module docstring).

    Beat averages by the periodic trapezoidal rule with ``n_time`` samples (spectrally accurate); derivatives by
    central differences with steps ``du`` [m/s], ``dq`` [rad/ms], ``dtheta`` [rad] (the loads are smooth: the
    truncation error is O(step^2), ~1e-6 relative).  Includes the body aerodynamics of ``options`` (whose
    quadratic parts have no derivative at rest).
    """
    options = ModelOptions() if options is None else options
    options.check_params(params)
    f = _averaged_loads(options).map(n_time)
    T = params.period
    ts = T * np.arange(n_time).reshape(1, -1) / n_time
    pv = np.tile(params.to_vector().reshape(-1, 1), (1, n_time))

    def mean(u=0.0, q=0.0, theta=0.0):
        x = rest_state(theta)
        c, s = math.cos(theta), math.sin(theta)
        x[3:6] = [c * u, 0.0, s * u]  # lab velocity (u, 0, 0) in body components
        x[11] = q
        return np.asarray(f(np.tile(x.reshape(-1, 1), (1, n_time)), ts, pv)).mean(axis=1)

    Fu = (mean(u=du) - mean(u=-du)) / (2 * du)
    Fq = (mean(q=dq) - mean(q=-dq)) / (2 * dq)
    Ft = (mean(theta=dtheta) - mean(theta=-dtheta)) / (2 * dtheta)
    rest = mean()
    I = float(np.mean(np.asarray(_pitch_inertia(options).map(n_time)(ts, pv))))
    return LinearPitchModel(m=params.total_mass, I=I, X_u=float(Fu[0]), X_theta=float(rest[2]), X_q=float(Fq[0]),
                            M_u=float(Fu[1]), M_theta=float(Ft[3]), M_q=float(Fq[1]), period=T)


def critical_surface_drag(model: LinearPitchModel, z: float, b_max: float = 1.0) -> float | None:
    """Smallest linear drag b [mg/ms] at height z [mm] making the linear model stable (None if none <= b_max)."""
    def margin(b):
        return model.with_surface(b, z).routh_hurwitz_margin

    from scipy.optimize import brentq  # imported here: scipy.optimize costs 0.4 s at import

    if margin(0.0) > 0:
        return 0.0
    bs = np.geomspace(1e-7, b_max, 200)
    vals = [margin(b) for b in bs]
    for k in range(1, len(bs)):
        if vals[k - 1] <= 0 < vals[k]:
            return float(brentq(margin, bs[k - 1], bs[k], xtol=1e-14, rtol=1e-12))
    return None
