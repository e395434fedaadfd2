"""benchmarks/mutation.py stays runnable: every mutant's text occurs exactly once in the file it mutates, and every
test it names exists.  (Running the mutants themselves takes minutes: that is the benchmark's job.)  Code moves --
issue 16 moved the drag law into flycas/coefficients.py -- otherwise break the catalogue silently until someone runs
the whole benchmark."""

import importlib.util
import json
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("flycas_mutation_catalogue", ROOT / "benchmarks" / "mutation.py")
mutation = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = mutation  # dataclasses resolve the module by name
_spec.loader.exec_module(mutation)


@pytest.mark.parametrize("m", mutation.MUTANTS, ids=[m.name for m in mutation.MUTANTS])
def test_mutant_applies_once_and_names_existing_tests(m):
    text = (ROOT / m.path).read_text()
    assert text.count(m.old) == 1, f"{m.path}: the mutated text occurs {text.count(m.old)} times"
    assert m.new != m.old
    for t in m.tests:
        path, _, name = t.partition("::")
        source = (ROOT / path).read_text()
        assert not name or f"def {name.split('[')[0]}(" in source, t


def test_at_least_thirty_mutants():
    assert len(mutation.MUTANTS) >= 30


_scan_spec = importlib.util.spec_from_file_location("flycas_mutation_scan", ROOT / "benchmarks" / "mutation_scan.py")
mutation_scan = importlib.util.module_from_spec(_scan_spec)
sys.modules[_scan_spec.name] = mutation_scan
_scan_spec.loader.exec_module(mutation_scan)


def test_scan_owner_map_names_existing_modules_and_tests():
    """benchmarks/mutation_scan.py's module -> owner tests map stays true as files move (issue 32)."""
    for module, tests in mutation_scan.OWNERS.items():
        assert (ROOT / module).is_file(), module
        assert tests and all((ROOT / t.split("::")[0]).is_file() for t in tests), (module, tests)
        for node in (t for t in tests if "::" in t):  # one test of a file, by its pytest node id
            path, name = node.split("::")
            assert f"def {name}(" in (ROOT / path).read_text(), node


_dotted = mutation_scan._dotted


def test_scan_scopes_and_verdicts_name_mutants_of_scanned_modules():
    """Every SCOPES pattern, EQUIVALENT and UNTESTED entry names a mutant (mutmut's ``pkg.mod.x_func__mutmut_N``)
    of a module in OWNERS, each verdict with a reason: a renamed module or a typo would otherwise make a scope
    empty or a reason silently unused."""
    dotted = {_dotted(m) for m in mutation_scan.OWNERS}
    for module, patterns in mutation_scan.SCOPES.items():
        assert module in mutation_scan.OWNERS, module
        assert patterns and all(p.startswith(_dotted(module) + ".x") for p in patterns), (module, patterns)
    assert not set(mutation_scan.EQUIVALENT) & set(mutation_scan.UNTESTED)
    for module, node_ids in mutation_scan.LEFT_OUT.items():  # a renamed test would silently be scanned again
        for node in node_ids:
            path, name = node.split("::")
            assert path in mutation_scan.OWNERS[module], (module, node)
            assert f"def {name}(" in (ROOT / path).read_text(), node
    for name, reason in {**mutation_scan.EQUIVALENT, **mutation_scan.UNTESTED}.items():
        assert name.rsplit(".", 1)[0] in dotted and "__mutmut_" in name, name
        assert len(reason.split()) >= 3, (name, reason)


def _diff(old, new):
    return f"--- a\n+++ a\n@@ -1,3 +1,3 @@\n x = 1\n-{old}\n+{new}\n y = 2"


@pytest.mark.parametrize("old, new, kind", [
    ('raise FlycasError(f"n = {n!r}: expected >= 3")', 'raise FlycasError(f"XXn = {n!r}: expected >= 3XX")', "message"),
    ('raise FlycasError(f"n = {n!r}: expected >= 3")', "raise FlycasError(None)", "code"),
    ('key = "stroke_deg"', 'key = "STROKE_DEG"', "literal"),
    ("if n < 3:", "if n <= 3:", "code"),
    ('x = f(a, "b")', 'x = f(a, "c", d)', "code"),
])
def test_scan_tells_message_and_literal_survivors_from_code(old, new, kind):
    """A survivor that changes only a string is tagged 'message' in an error or notice and 'literal' elsewhere;
    any other change is 'code' (it counts against the score whatever its tag: the tag says where a test is
    missing)."""
    assert mutation_scan.classify(_diff(old, new)) == kind


def test_a_resumed_sample_keeps_the_recorded_kills_and_runs_the_rest(tmp_path):
    """``--resume``: of a sample, the mutants an earlier record judged killed (mutmut's exit code 1) keep that
    verdict; survivors (0), mutants without tests (33) and unjudged ones (None) run again.  A record of another
    mutant set (the code changed, so the names mean other mutations) is refused."""
    record = {"m.x_f__mutmut_1": 1, "m.x_f__mutmut_2": 0, "m.x_f__mutmut_3": 33, "m.x_f__mutmut_4": None,
              "m.x_f__mutmut_5": 1}
    meta = tmp_path / "m.meta"
    meta.write_text(json.dumps({"exit_code_by_key": record}))
    sample = ("m.x_f__mutmut_1", "m.x_f__mutmut_2", "m.x_f__mutmut_3", "m.x_f__mutmut_4")
    kept, todo = mutation_scan._resumed(meta, json.dumps(sorted(record)), sample)
    assert set(kept) == {"m.x_f__mutmut_1"} and kept["m.x_f__mutmut_1"]["status"] == "killed"
    assert todo == ("m.x_f__mutmut_2", "m.x_f__mutmut_3", "m.x_f__mutmut_4")
    with pytest.raises(SystemExit, match="not the ones generated"):
        mutation_scan._resumed(meta, json.dumps(sorted(record)[:-1]), sample)
    # the record this run writes holds the kept kills too, so a second resume keeps them
    run = tmp_path / "run.meta"  # this run's own record: the kept one not run
    run.write_text(json.dumps({"exit_code_by_key": {**record, "m.x_f__mutmut_1": None, "m.x_f__mutmut_2": 1}}))
    dest = tmp_path / "again.meta"
    mutation_scan._save_record(run, dest, kept)
    again = json.loads(dest.read_text())["exit_code_by_key"]
    assert again["m.x_f__mutmut_1"] == 1 and again["m.x_f__mutmut_2"] == 1 and again["m.x_f__mutmut_3"] == 33
