"""An autonomous ODE from expression strings: :func:`ode_from_expressions` (the ``[ode] rhs`` of problem files).

Each right-hand side is a Python-syntax arithmetic expression in the state and parameter names, parsed by
Python's ``ast`` and translated node by node into a CasADi SX graph -- never evaluated by Python, so a problem file
cannot run code through it.  Allowed: numbers; the names of states and parameters; the constants ``pi`` and ``e``;
``+ - * /``, powers ``**`` or ``^``, unary minus; and the functions ``sin cos tan asin acos atan atan2 sinh cosh
tanh exp log log10 sqrt abs min max``.  Anything else is a :class:`~flycas.errors.FlycasError` naming the
expression and what was not allowed.
"""

from __future__ import annotations

import ast
import math
from typing import Mapping, Sequence

import casadi as ca

from .errors import FlycasError
from .periodic import PeriodicODE

__all__ = ["ode_from_expressions", "FUNCTIONS"]

FUNCTIONS = {"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "asin": ca.asin, "acos": ca.acos, "atan": ca.atan,
             "atan2": ca.atan2, "sinh": ca.sinh, "cosh": ca.cosh, "tanh": ca.tanh, "exp": ca.exp, "log": ca.log,
             "log10": ca.log10, "sqrt": ca.sqrt, "abs": ca.fabs, "min": ca.fmin, "max": ca.fmax}
_ARITY = {"atan2": 2, "min": 2, "max": 2}
_CONSTANTS = {"pi": math.pi, "e": math.e}
_BINARY = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b, ast.Mult: lambda a, b: a * b,
           ast.Div: lambda a, b: a / b, ast.Pow: lambda a, b: a ** b}


def _names(values, what: str) -> tuple[str, ...]:
    if not isinstance(values, (list, tuple)) or not values or not all(isinstance(v, str) for v in values):
        raise FlycasError(f"{what}: expected a non-empty list of names")
    for v in values:
        if not v.isidentifier() or v in FUNCTIONS or v in _CONSTANTS:
            raise FlycasError(f"{what}: {v!r} is not a usable name (an identifier, not a function or constant)")
    if len(set(values)) != len(values):
        raise FlycasError(f"{what}: names must be distinct, got {list(values)}")
    return tuple(values)


def _translate(node, symbols: Mapping[str, ca.SX], text: str, where: str):
    def bad(what):
        return FlycasError(f"{where} = {text!r}: {what} is not allowed (numbers, names, + - * / ** ^ and "
                           f"{', '.join(FUNCTIONS)})")

    if isinstance(node, ast.Expression):
        return _translate(node.body, symbols, text, where)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise bad(f"the constant {node.value!r}")
        return ca.SX(float(node.value))
    if isinstance(node, ast.Name):
        if node.id in symbols:
            return symbols[node.id]
        if node.id in _CONSTANTS:
            return ca.SX(_CONSTANTS[node.id])
        import difflib

        close = difflib.get_close_matches(node.id, list(symbols) + list(_CONSTANTS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise FlycasError(f"{where} = {text!r}: unknown name {node.id!r}{hint} (states and parameters: "
                          f"{', '.join(symbols)})")
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _BINARY[type(node.op)](_translate(node.left, symbols, text, where),
                                      _translate(node.right, symbols, text, where))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _translate(node.operand, symbols, text, where)
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and not node.keywords:
        name = node.func.id
        if name not in FUNCTIONS:
            raise bad(f"the function {name!r}")
        n = _ARITY.get(name, 1)
        if len(node.args) != n:
            raise FlycasError(f"{where} = {text!r}: {name} takes {n} argument{'s' if n > 1 else ''}")
        return FUNCTIONS[name](*(_translate(a, symbols, text, where) for a in node.args))
    raise bad(f"'{ast.unparse(node) if hasattr(ast, 'unparse') else type(node).__name__}'")


def ode_from_expressions(states: Sequence[str], params: Sequence[str], rhs: Sequence[str], *,
                         state_scale=None, param_scale=None, param_defaults=None, name: str = "expressions",
                         where: str = "rhs", all_params_used: bool = False) -> PeriodicODE:
    """A :meth:`PeriodicODE.autonomous <flycas.periodic.PeriodicODE.autonomous>` dx/dt = f(x, p) whose components
    are the expression strings ``rhs`` in ``states`` and ``params`` (module docstring).  ``all_params_used``: a
    parameter that no expression uses is an error (in a problem file, most likely a misspelt name).

    Examples
    --------
    >>> from flycas.ode_expressions import ode_from_expressions
    >>> ode = ode_from_expressions(["u", "v"], ["a", "b"], ["a - (b + 1) * u + u^2 * v", "b * u - u^2 * v"])
    >>> ode.ns, ode.param_names
    (2, ('a', 'b'))
    """
    states = _names(states, "states")
    params = _names(list(params), "parameters") if len(params) else ()
    clash = set(states) & set(params)
    if clash:
        raise FlycasError(f"{sorted(clash)[0]!r} is both a state and a parameter")
    if not isinstance(rhs, (list, tuple)) or len(rhs) != len(states) or not all(isinstance(r, str) for r in rhs):
        raise FlycasError(f"{where}: expected {len(states)} expression strings, one per state "
                          f"({', '.join(states)})")
    x, p = ca.SX.sym("x", len(states)), ca.SX.sym("p", len(params))
    symbols = {n: x[i] for i, n in enumerate(states)} | {n: p[i] for i, n in enumerate(params)}
    out = []
    for i, text in enumerate(rhs):
        label = f"{where}[{i}] (d{states[i]}/dt)"
        try:
            tree = ast.parse(text.replace("^", "**"), mode="eval")
        except SyntaxError as err:
            raise FlycasError(f"{label} = {text!r}: not an expression ({err.msg})") from None
        out.append(_translate(tree, symbols, text, label))
    if all_params_used:
        for i, n in enumerate(params):
            if not any(ca.depends_on(o, p[i]) for o in out):
                raise FlycasError(f"{where}: the parameter {n!r} appears in no expression")
    f = ca.Function(name, [x, p], [ca.vertcat(*out)], ["x", "p"], ["dxdt"])
    return PeriodicODE.autonomous(f, states, params, state_scale=state_scale, param_scale=param_scale,
                                  param_defaults=param_defaults, name=name)
