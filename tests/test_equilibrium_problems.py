"""Problem files of kind 'equilibrium' (any ODE's equilibria, Hopf points and cycles) and ``flycas continue`` on
them: validation naming the key, the expression language that cannot run code, the shipped studies' numbers."""

import json
import math

import pytest

from flycas import cli
from flycas.equilibrium_problems import parse_equilibrium_problem, run_equilibrium_problem
from flycas.errors import FlycasError
from flycas.ode_expressions import ode_from_expressions
from flycas.periodic import solve_equilibrium
from flycas.problems import load_problem, parse_problem

BRUSSELATOR = {
    "kind": "equilibrium",
    "ode": {"states": ["u", "v"], "rhs": ["a - (b + 1) * u + u^2 * v", "b * u - u^2 * v"]},
    "params": {"a": 1.0, "b": 1.5},
    "equilibrium": {"guess": [1.2, 1.2]},
    "continuation": {"parameter": "b", "stop": 3.0},
}


def _with(**changes):
    doc = json.loads(json.dumps(BRUSSELATOR))
    for key, value in changes.items():
        section, _, name = key.partition("__")
        if value is None:
            doc[section].pop(name) if name else doc.pop(section)
        elif name:
            doc.setdefault(section, {})[name] = value
        else:
            doc[section] = value
    return doc


def test_expressions_build_the_same_ode_as_casadi():
    ode = ode_from_expressions(["x", "y"], ["mu"], ["mu * x - y - x * (x^2 + y**2)", "x + mu*y - y*(x^2+y^2)"])
    out = ode.f([0.3, -0.2], [0.5])
    r2 = 0.3 ** 2 + 0.2 ** 2
    assert float(out[0]) == pytest.approx(0.5 * 0.3 + 0.2 - 0.3 * r2, abs=1e-15)
    assert float(out[1]) == pytest.approx(0.3 - 0.5 * 0.2 + 0.2 * r2, abs=1e-15)
    ode = ode_from_expressions(["x"], ["k"], ["-k * sin(x) + exp(-x) * atan2(x, 2) + pi"])
    assert float(ode.f([0.4], [1.5])) == pytest.approx(-1.5 * math.sin(0.4) + math.exp(-0.4) * math.atan2(0.4, 2)
                                                       + math.pi, rel=1e-15)


@pytest.mark.parametrize("rhs, needle", [
    (["__import__('os').system('true')", "0"], "not allowed"),
    (["__import__('os')", "0"], "the function '__import__' is not allowed"),
    (["open('/etc/passwd')", "0"], "the function 'open' is not allowed"),
    (["u.real", "0"], "not allowed"),
    (["c * u", "0"], "unknown name 'c'"),
    (["bb * u", "0"], "did you mean 'b'"),
    (["sin(u, v)", "0"], "takes 1 argument"),
    (["u +", "0"], "not an expression"),
    (["'u'", "0"], "not allowed"),
    (["u"], "expected 2 expression strings"),
])
def test_expressions_that_are_not_arithmetic_are_refused(rhs, needle):
    with pytest.raises(FlycasError, match=needle):
        parse_equilibrium_problem(_with(ode__rhs=rhs), "p.toml")


@pytest.mark.parametrize("changes, needle", [
    ({"continuation__parameter": "bb"}, "did you mean 'b'"),
    ({"continuation__stepp": 0.1}, "did you mean 'step'"),
    ({"continuation__stop": 1.5}, "the branch starts there"),
    ({"continuation__detect": ["hopff"]}, "did you mean 'hopf'"),
    ({"equilibrium__guess": [1.0]}, "expected 2 values"),
    ({"equilibrium__guess": {"u": 1.0, "w": 2.0}}, "unknown state 'w'"),
    ({"equilibrium__tol": 0.5}, r"\(0, 0.01\]"),
    ({"params__c": 1.0}, "'c' appears in no expression"),
    ({"cyclse": {"stop": 2.5}}, r"did you mean \[cycles\]"),
    ({"cycles": {"hopf": "first"}}, "'all' or a list of indices"),
    ({"ode__function": "no_such_module_xyz:f"}, "applies to an ODE given by rhs"),
    ({"continuation": None}, r"needs an \[continuation\] section"),
])
def test_bad_files_name_the_key(changes, needle):
    with pytest.raises(FlycasError, match=needle):
        parse_equilibrium_problem(_with(**changes), "p.toml")


def test_a_function_ode_and_the_kind_dispatch():
    doc = {"kind": "equilibrium", "ode": {"function": "flycas.periodic.examples:brusselator"},
           "params": {"b": 1.8}, "equilibrium": {"guess": [1.0, 1.8]}, "continuation": {"parameter": "b", "stop": 2.2}}
    prob = parse_problem(doc, "f.toml")
    assert prob.kind == "equilibrium" and prob.params == {"a": 1.0, "b": 1.8}
    with pytest.raises(FlycasError, match="cannot import"):
        parse_problem(dict(doc, ode={"function": "no_such_module_xyz:f"}), "f.toml")
    with pytest.raises(FlycasError, match="'c' is not a parameter of the ODE"):
        parse_problem(dict(doc, params={"c": 1.0}), "f.toml")
    with pytest.raises(FlycasError, match="no callable"):
        parse_problem(dict(doc, ode={"function": "flycas.periodic.examples:nothing"}), "f.toml")


def test_another_parameter_and_stop_for_the_command_line():
    prob = parse_equilibrium_problem(_with(continuation__user_values=[2.0]), "p.toml")
    moved = prob.with_continuation(parameter="a", stop=0.5)
    assert moved.continuation == {"parameter": "a", "stop": 0.5}     # the old parameter's values do not carry over
    assert prob.with_continuation(stop=2.5).continuation["user_values"] == [2.0]
    with pytest.raises(FlycasError, match="did you mean 'a'"):
        prob.with_continuation(parameter="aa")
    with pytest.raises(FlycasError, match="starts there"):
        prob.with_continuation(stop=1.5)


def test_the_shipped_brusselator_study_locates_the_hopf_point_and_its_cycles():
    prob = load_problem("brusselator")
    eq = solve_equilibrium(prob.ode, prob.params, prob.guess)
    assert eq.success
    seen = []
    study = run_equilibrium_problem(prob, backend="vm", progress=lambda stage, rec: seen.append((stage, rec.params["b"])))
    assert study.success, study.message
    assert {s for s, _ in seen} == {"branch", "cycles"} and seen[-1] == ("cycles", 3.0)
    (hp,) = study.branch.hopf_points
    assert abs(hp.value - 2.0) <= 1e-10 and hp.criticality == "supercritical"
    ((i, cycles),) = study.cycles
    assert cycles.success and cycles.points[-1].params["b"] == 3.0
    d = json.loads(json.dumps(study.to_dict(), allow_nan=True))
    assert d["branch"]["bifurcations"][0]["kind"] == "hopf"
    assert d["cycles"][0]["user_points"][0]["value"] == 2.5


def _run(capsys, *args):
    code = cli.main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_flycas_continue_on_an_equilibrium_problem(capsys, tmp_path):
    path = tmp_path / "bru.toml"
    path.write_text('kind = "equilibrium"\n[ode]\nstates = ["u", "v"]\nrhs = ["a - (b + 1) * u + u^2 * v", '
                    '"b * u - u^2 * v"]\n[params]\na = 1.0\nb = 1.5\n[equilibrium]\nguess = [1.0, 1.5]\n'
                    '[continuation]\nparameter = "b"\nstop = 2.5\n')
    out = tmp_path / "study.json"
    code, stdout, err = _run(capsys, "continue", str(path), "--set", "a=1.2", "--out", str(out), "--quiet")
    assert code == 0, err
    assert "hopf" in stdout and "b = 2.44" in stdout        # 1 + a^2 = 2.44
    d = json.loads(out.read_text())
    assert abs(d["branch"]["bifurcations"][0]["value"] - 2.44) <= 1e-10
    code, _, err = _run(capsys, "continue", str(path), "--set", "c=1")
    assert code == 2 and "not a parameter" in err and len(err.strip().splitlines()) == 1
    code, _, err = _run(capsys, "continue", str(path), "--out", str(tmp_path / "x.nc"))
    assert code == 2 and ".json" in err
    code, _, err = _run(capsys, "orbit", str(path))
    assert code == 2 and "flycas continue" in err
    code, stdout, _ = _run(capsys, "problems")
    assert code == 0 and "brusselator_fd" in stdout and "equilibrium" in stdout
