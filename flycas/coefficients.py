"""Translational force-coefficient models of a blade element: lift C_L(alpha) and drag C_D(alpha).

The blade-element loop of :func:`flycas.aero.blade_element_loads` asks a coefficient model, per element, for the
two scalars it needs (docs/MODEL.md, "Aerodynamics")::

    gamma = (c/2) |u| C_L     lift circulation per unit span, f_L = -rho gamma (u_c n - u_n c)
    kdrag = (c/2) |u| C_D     drag factor,                    f_D = -rho kdrag u

from the element's chordwise and normal velocity components u_c = u.c_hat, u_n = u.n_hat (relative to the air),
q2 = u_c^2 + u_n^2 + eps^2 and |u| = sqrt(q2).  The rotational circulation -C_R c w_s / 2 (Kramer effect) and
the added mass are common to all models and stay in :mod:`flycas.aero`.

Models
------
:class:`WangCoefficients` (default)
    C_L = C_T sin 2 alpha, C_D = A - B cos 2 alpha with the parameters C_T, drag_A, drag_B (Wang 2005; seed paper
    section 2.1.1), in the closed form gamma = C_T c u_c u_n/|u|, kdrag = c (A q2 - B (u_c^2 - u_n^2)) / (2|u|):
    exactly today's expressions, smooth, with the flat-plate symmetries built in.
:class:`DickinsonCoefficients`
    The robofly fits of Dickinson, Lehmann & Sane (1999), "Wing rotation and the aerodynamic basis of insect
    flight", Science 284, 1954-1960: C_L = 0.225 + 1.58 sin(2.13 alpha - 7.20 deg),
    C_D = 1.92 - 1.55 cos(2.04 alpha - 9.82 deg), alpha in degrees inside the brackets, fitted for
    0 <= alpha <= 90 deg.
:class:`ExpressionCoefficients`
    C_L and C_D given as text, CasADi expressions of ``alpha`` [rad] (and of ``pi`` and the parameters C_T,
    drag_A, drag_B, which stay sweepable), e.g. ``lift = "1.8*sin(2*alpha)"``.

Tabulated models and the flat-plate extension
---------------------------------------------
Dickinson's fits and user expressions are functions of the *acute* angle between the velocity and the chord line,
alpha in [0, 90 deg], as measured with the leading edge first.  They are extended to every flow direction by the
flat-plate symmetries (lift perpendicular to u with its normal component opposing u_n; drag along -u)::

    gamma = (c/2) |u| sign(u_c u_n) C_L(alpha),   kdrag = (c/2) |u| C_D(alpha),   alpha = atan(|u_n| / |u_c|)

Because C_L(0) and C_L(90 deg) of a fit need not vanish (Dickinson's: 0.027 and 0.101), this is discontinuous
where u_n or u_c change sign.  The solvers need smooth right-hand sides, so |x| is replaced by the smooth
x tanh(x / (delta |u|)) in alpha, and sign(u_c u_n) by tanh(u_c / (delta |u|)) tanh(u_n / (delta |u|))
(``delta`` = :attr:`DickinsonCoefficients.delta`, default 0.05).  Away from the ends the change is exponentially
small: relative 2 exp(-2 sin(alpha)/delta) in |u_n| and the lift sign (1.9e-3 at alpha = 10 deg, 2e-6 at 20 deg;
likewise with cos alpha near 90 deg), so the published curves are used as published on about 15-75 deg, and the
lift changes sign smoothly over a few delta rad about 0 and 90 deg.  (With delta = 0.05 the model fly's hover
amplitude under Dickinson's fits is within 0.002 deg of its value at delta = 0.02, and the periodic orbits pass
the independent periodicity check with the default shooting mesh; a sqrt(x^2 + delta^2 |u|^2) regularisation
would shift alpha by delta^2 / sin 2 alpha everywhere.)  Every orbit's error estimate reports, beside its
discretisation error, what halving delta changes (``sign_smoothing``, :mod:`flycas.accuracy`).

Validity ranges
---------------
Each model states the Reynolds-number range of its data (``reynolds_range``, used by
:mod:`flycas.plausibility`): Wang's flat-plate forms come from falling plates at Re ~ 10^3 (Andersen, Pesavento &
Wang 2005) and are used for the fruit fly at Re ~ 10^2, hence [1e2, 1e3]; the robofly was a dynamically scaled
Drosophila wing (Dickinson et al. 1999), so its range is taken as the fruit fly's, [1e2, 2e2] (the model fly's
Re is 128, :func:`flycas.scaling.dimensionless_numbers`; the robofly's published Re was not retrieved).
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import casadi as ca

from .errors import FlycasError
from .params import ParamView

__all__ = ["WangCoefficients", "DickinsonCoefficients", "ExpressionCoefficients", "COEFFICIENT_MODELS",
           "coefficients_from", "parse_alpha_expression", "EXPRESSION_NAMES"]

_DEG = math.pi / 180.0


@dataclass(frozen=True)
class WangCoefficients:
    """C_L = C_T sin 2 alpha, C_D = A - B cos 2 alpha (the seed paper's model; parameters C_T, drag_A, drag_B)."""

    model: str = field(default="wang", init=False)
    reynolds_range = (1e2, 1e3)
    """From the fruit fly (Re ~ 10^2) to the falling plates the forms were fitted to (Re ~ 10^3, Andersen,
    Pesavento & Wang 2005)."""

    def element(self, u_c, u_n, q2, speed, chord, P: ParamView):
        """(gamma, kdrag) of an element of chord ``chord`` (module docstring); the exact expressions of docs/MODEL.md."""
        gamma = P.C_T * chord * u_c * u_n / speed
        kdrag = 0.5 * chord * (P.drag_A * q2 - P.drag_B * (u_c * u_c - u_n * u_n)) / speed
        return gamma, kdrag

    def lift_drag(self, alpha, P: ParamView):
        """(C_L, C_D) at the acute angle of attack alpha [rad]."""
        return P.C_T * ca.sin(2 * alpha), P.drag_A - P.drag_B * ca.cos(2 * alpha)


class _AcuteAngleModel:
    """Shared machinery of models given as C_L(alpha), C_D(alpha) on alpha in [0, pi/2] (module docstring)."""

    def lift_drag(self, alpha, P: ParamView):  # pragma: no cover - abstract
        raise NotImplementedError

    def element(self, u_c, u_n, q2, speed, chord, P: ParamView):
        width = self.delta * speed
        tc, tn = ca.tanh(u_c / width), ca.tanh(u_n / width)
        alpha = ca.atan2(u_n * tn, u_c * tc)  # |x| ~ x tanh(x / (delta |u|))
        sign = tc * tn
        C_L, C_D = self.lift_drag(alpha, P)
        half = 0.5 * chord * speed
        return half * sign * C_L, half * C_D

    def _check_delta(self) -> None:
        if not (isinstance(self.delta, (int, float)) and not isinstance(self.delta, bool)
                and 0 < float(self.delta) <= 0.5):
            raise FlycasError(f"{self.model} coefficients: delta = {self.delta!r}: expected a number in (0, 0.5] "
                              "(width of the smoothed |u_c|, |u_n| and sign, relative to |u|)")


@dataclass(frozen=True)
class DickinsonCoefficients(_AcuteAngleModel):
    """The robofly fits of Dickinson, Lehmann & Sane (1999), Science 284, 1954-1960 (module docstring)::

        C_L = 0.225 + 1.58 sin(2.13 alpha - 7.20 deg),   C_D = 1.92 - 1.55 cos(2.04 alpha - 9.82 deg)

    with alpha in degrees inside the brackets, for 0 <= alpha <= 90 deg (a flat robotic Drosophila wing in
    mineral oil, translating at constant speed).  The constants are the published ones and are not parameters.
    """

    delta: float = 0.05
    model: str = field(default="dickinson", init=False)
    reynolds_range = (1e2, 2e2)
    """The fruit fly's Reynolds numbers, to which the robofly was dynamically scaled (module docstring)."""

    def __post_init__(self) -> None:
        self._check_delta()

    def lift_drag(self, alpha, P: ParamView):
        """(C_L, C_D) at the acute angle of attack alpha [rad] (the published fits)."""
        C_L = 0.225 + 1.58 * ca.sin(2.13 * alpha - 7.20 * _DEG)
        C_D = 1.92 - 1.55 * ca.cos(2.04 * alpha - 9.82 * _DEG)
        return C_L, C_D


EXPRESSION_NAMES = ("alpha", "pi", "C_T", "drag_A", "drag_B")
"""Names a user expression may use: the acute angle of attack [rad], pi, and the aerodynamic parameters."""

_FUNCTIONS = {"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "exp": ca.exp, "log": ca.log, "sqrt": ca.sqrt,
              "tanh": ca.tanh, "atan": ca.atan, "asin": ca.asin, "acos": ca.acos, "abs": ca.fabs,
              "fabs": ca.fabs}
_BINOPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
           ast.Div: lambda a, b: a / b, ast.Pow: lambda a, b: a ** b}


def parse_alpha_expression(text: str, names: Mapping[str, Any], what: str = "expression"):
    """Build a CasADi expression from text such as ``"1.8*sin(2*alpha)"`` without ``eval``.

    Only numbers, the names in ``names``, ``+ - * / **``, unary minus and the functions sin, cos, tan, exp, log, sqrt,
    tanh, atan, asin, acos, abs are allowed; anything else raises FlycasError naming the offending part.
    """
    if not isinstance(text, str) or not text.strip():
        raise FlycasError(f"{what}: expected a non-empty text expression of alpha, got {text!r}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as err:
        raise FlycasError(f"{what} = {text!r}: not a valid expression ({err.msg})") from None

    def build(node):
        if isinstance(node, ast.Expression):
            return build(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value,
                                                                                                       bool):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id not in names:
                raise FlycasError(f"{what} = {text!r}: unknown name {node.id!r} (allowed: "
                                  f"{', '.join(names)}, and the functions {', '.join(_FUNCTIONS)})")
            return names[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](build(node.left), build(node.right))
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            v = build(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _FUNCTIONS
                and len(node.args) == 1 and not node.keywords):
            return _FUNCTIONS[node.func.id](build(node.args[0]))
        raise FlycasError(f"{what} = {text!r}: {ast.unparse(node)!r} is not allowed (numbers, "
                          f"{', '.join(names)}, + - * / **, and {', '.join(_FUNCTIONS)})")

    return build(tree)


@dataclass(frozen=True)
class ExpressionCoefficients(_AcuteAngleModel):
    """C_L(alpha) and C_D(alpha) as user-supplied text expressions (module docstring).

    Parameters
    ----------
    lift, drag : str
        CasADi expressions of ``alpha`` [rad, acute angle of attack in [0, pi/2]], e.g. ``"1.5*sin(2*alpha)"``
        and ``"1.4 - cos(2*alpha)"``; they may use ``pi`` and the parameters ``C_T``, ``drag_A``, ``drag_B``.
        The text is the model's identity (caches key on it).
    delta : float
        Regularisation of the acute angle (module docstring).
    reynolds_range : (float, float)
        Reynolds numbers the expressions are meant for (for the plausibility check).
    """

    lift: str = "C_T*sin(2*alpha)"
    drag: str = "drag_A - drag_B*cos(2*alpha)"
    delta: float = 0.05
    reynolds_range: tuple[float, float] = (1e1, 1e4)
    model: str = field(default="expression", init=False)

    def __post_init__(self) -> None:
        self._check_delta()
        rr = tuple(self.reynolds_range)
        if len(rr) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in rr) \
                or rr[0] >= rr[1]:
            raise FlycasError(f"expression coefficients: reynolds_range = {self.reynolds_range!r}: expected two "
                              "positive numbers lo < hi")
        object.__setattr__(self, "reynolds_range", (float(rr[0]), float(rr[1])))
        a = ca.SX.sym("alpha")
        p = ca.SX.sym("p", 1)
        names = {"alpha": a, "pi": math.pi, "C_T": p[0], "drag_A": p[0], "drag_B": p[0]}
        for what in ("lift", "drag"):  # validate now, before any model is built
            parse_alpha_expression(getattr(self, what), names, f"[aero] {what}")

    def lift_drag(self, alpha, P: ParamView):
        names = {"alpha": alpha, "pi": math.pi, "C_T": P.C_T, "drag_A": P.drag_A, "drag_B": P.drag_B}
        return (parse_alpha_expression(self.lift, names, "[aero] lift"),
                parse_alpha_expression(self.drag, names, "[aero] drag"))


COEFFICIENT_MODELS = {"wang": WangCoefficients, "dickinson": DickinsonCoefficients,
                      "expression": ExpressionCoefficients}
"""The coefficient models by name."""


def coefficients_from(spec: Any):
    """A coefficient model from a model object, a name ('wang', 'dickinson') or a dict (as written by ``asdict``)."""
    if isinstance(spec, (WangCoefficients, DickinsonCoefficients, ExpressionCoefficients)):
        return spec
    if spec is None:
        return WangCoefficients()
    if isinstance(spec, str):
        spec = {"model": spec}
    if isinstance(spec, Mapping):
        d = dict(spec)
        name = d.pop("model", "wang")
        if name not in COEFFICIENT_MODELS:
            raise FlycasError(f"aerodynamic coefficient model {name!r}: expected one of "
                              f"{', '.join(COEFFICIENT_MODELS)}")
        if "reynolds_range" in d:
            d["reynolds_range"] = tuple(d["reynolds_range"])
        try:
            return COEFFICIENT_MODELS[name](**d)
        except TypeError as err:
            raise FlycasError(f"aerodynamic coefficient model {name!r}: {err}") from None
    raise FlycasError(f"aero coefficients = {spec!r}: expected 'wang', 'dickinson', a model object or a dict")
