"""Problem files: every key of every section is checked -- an unknown or misspelt key is an error naming it, with
the nearest valid key, through the parser and through the CLI (exit 2)."""

import subprocess
import sys

import pytest

from flycas.errors import FlycasError
from flycas.problems import SCHEMA, parse_problem

KIND_OF_SECTION = {"optimize": "optimize", "sweep": "sweep"}


def _misspelt(key: str) -> str:
    return key + "x" if len(key) > 3 else key + "s"


CASES = [(section, key) for section, keys in SCHEMA.items() for key in keys]


@pytest.mark.parametrize("section,key", CASES, ids=lambda v: v or "top")
def test_misspelt_key_in_every_section_is_an_error_with_a_hint(section, key):
    bad = _misspelt(key)
    doc = {"kind": KIND_OF_SECTION.get(section, "orbit")}
    if section:
        doc[section] = {bad: 1}
    else:
        doc[bad] = 1
    with pytest.raises(FlycasError) as err:
        parse_problem(doc, source="p.toml")
    msg = str(err.value)
    assert msg.startswith("p.toml") and repr(bad) in msg, msg
    assert f"did you mean {key!r}" in msg, msg


@pytest.mark.parametrize("text,bad,good", [
    ('kind = "orbit"\n[solver]\nmax_itr = 5\n', "max_itr", "max_iter"),
    ('kind = "orbit"\n[transcription]\nintervalls = 10\n', "intervalls", "intervals"),
    ('kind = "orbit"\n[model]\nnspan = 8\n', "nspan", "n_span"),
    ('kind = "orbit"\nkindd = "orbit"\n', "kindd", "kind"),
])
def test_misspelt_key_through_the_cli_exit_2(tmp_path, text, bad, good):
    path = tmp_path / "p.toml"
    path.write_text(text)
    r = subprocess.run([sys.executable, "-m", "flycas", "orbit", str(path)], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and repr(bad) in lines[0] and repr(good) in lines[0], r.stderr


# --- issue 32: both ends of every range of a problem-file key, the open ones just inside and just outside ----------
def _range_keys():
    """(file kind, section, key, lo, hi, open_lo, open_hi) of every number key checked by a range -- the fly's and the
    equilibrium problem files' (flycas.schema.Key checks), and the parameter and controller tables' ParamSpecs --
    read from the checks themselves, so that a key added later is covered too."""
    import inspect
    import math

    from flycas import equilibrium_problems
    from flycas.schema import NUMBER
    from flycas.control.controller import CONTROLLER_SPECS
    from flycas.params import SPECS

    out = []
    for kind, schema in (("fly", SCHEMA), ("equilibrium", equilibrium_problems.SCHEMA)):
        for section, keys in schema.items():
            for key, k in keys.items():
                if k.check is None or k.type is not NUMBER:
                    continue
                free = inspect.getclosurevars(k.check).nonlocals
                if "sp" in free:  # a controller value: its ParamSpec
                    sp = free["sp"]
                    out.append((kind, section, key, sp.lo, sp.hi, sp.lo_open, sp.hi_open))
                elif {"lo", "hi"} <= set(free):
                    out.append((kind, section, key, float(free["lo"]), float(free["hi"]), bool(free.get("open_lo")),
                                False))
    out += [("param", sp.group, sp.name, sp.lo, sp.hi, sp.lo_open, sp.hi_open) for sp in SPECS + CONTROLLER_SPECS
            if sp.integer_set is None and (math.isfinite(sp.lo) or math.isfinite(sp.hi))]
    return out


def test_every_range_end_is_open_or_closed_as_documented():
    """Just inside each end is accepted; just outside (the next float) is refused; an end is accepted exactly when it
    is closed.  Every kind is tried: the fly's and the equilibrium files' open lower ends, the parameters' open lower
    and upper ends (ParamSpec), through the same check a problem file's value meets."""
    import math

    import numpy as np

    from flycas import equilibrium_problems
    from flycas.params import spec
    from flycas.control.controller import controller_spec

    rows = _range_keys()
    kinds = {(r[0], r[5], r[6]) for r in rows}
    assert {("fly", True, False), ("equilibrium", True, False), ("param", True, False), ("param", False, True),
            ("param", True, True)} <= kinds, kinds
    for kind, section, key, lo, hi, open_lo, open_hi in rows:
        if kind == "param":
            sp = spec(key) if not key.startswith("controller_") else controller_spec(key)

            def ok(v, sp=sp):
                try:
                    sp.check(v)
                    return True
                except FlycasError:
                    return False
        else:
            schema = SCHEMA if kind == "fly" else equilibrium_problems.SCHEMA

            def ok(v, k=schema[section][key]):
                return k.check(v) is None
        for end, is_open, inward in ((lo, open_lo, math.inf), (hi, open_hi, -math.inf)):
            if not math.isfinite(end):
                continue
            outward = -inward
            assert ok(float(np.nextafter(end, inward))), (kind, section, key, end, "just inside")
            assert not ok(float(np.nextafter(end, outward))), (kind, section, key, end, "just outside")
            assert ok(end) == (not is_open), (kind, section, key, end, "open" if is_open else "closed")


@pytest.mark.parametrize("kind, section, key, lo, hi", [("orbit", "solver", "tol", 0.0, 1e-2),
                                                       ("optimize", "optimize", "radius", 0.0, 10.0)])
def test_open_range_ends_through_a_problem_file(kind, section, key, lo, hi):
    """The same ends as parse_problem meets them: (lo, hi] -- lo refused with the range in the message, the next float
    above it and hi accepted."""
    import numpy as np

    def doc(v):
        return {"kind": kind, section: {key: v}}

    with pytest.raises(FlycasError, match=rf"\[{section}\] {key} = 0.0: expected a number in \(0, {hi:g}\]"):
        parse_problem(doc(lo))
    parse_problem(doc(float(np.nextafter(lo, 1.0))))
    parse_problem(doc(hi))
    with pytest.raises(FlycasError, match=key):
        parse_problem(doc(float(np.nextafter(hi, 2 * hi))))
