"""Shipped problem files for other insects: every number cites its source, and the insect hovers in the model."""

import dataclasses
import re

import pytest

from flycas.model import ModelOptions
from flycas.orbit import MultipleShooting, Newton, solve_orbit
from flycas.problems import find_problem, load_problem, shipped_problems

INSECTS = ["honeybee_hover"]


@pytest.mark.parametrize("name", INSECTS)
def test_every_number_cites_a_source(name):
    text = find_problem(name).read_text()
    tags = set(re.findall(r"^#\s+\[(\w+)\]", text, flags=re.M))  # the source list in the header
    section = None
    for line in text.splitlines():
        if line.startswith("["):
            section = line.strip()
        if section == "[params]" and "=" in line and not line.startswith("#"):
            m = re.search(r"#\s*(?:\[(\w+)\]|initial guess)", line)
            assert m, f"{name}: {line.strip()!r} has no source"
            assert m.group(1) is None or m.group(1) in tags, f"{name}: unknown source in {line.strip()!r}"
    assert name in shipped_problems()


def test_honeybee_hovers_and_is_unstable_like_the_fly():
    prob = load_problem("honeybee_hover")
    prob = dataclasses.replace(prob, model=ModelOptions(n_span=12))
    o = solve_orbit(prob.periodic_problem(), MultipleShooting(16, 8), Newton(), backend="vm")
    assert o.success, o.message
    chord = o.params.get("wing_chord_mm")
    assert 1.5 < chord < 4.0 and o.params.get("stroke_amplitude_deg") == 43.35
    assert 1.0 < o.max_abs_multiplier < 1.1
    # the trimmed chord is narrower than twice the geometrically scaled chordwise COM offset: the pitch axis runs
    # ahead of the leading edge, the one plausibility warning (issue 28)
    assert len(o.plausibility) == 1 and "pitch axis" in o.plausibility[0] and \
        f"{o.params.get('wing_com_chord_mm') - chord / 2:.3g} mm ahead of the leading edge" in o.plausibility[0]
