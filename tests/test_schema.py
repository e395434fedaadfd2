"""The problem-file schema (:mod:`flycas.schema`): a table checked key by key, every refusal naming where, the
section, the key, its value and what was expected (the problem files' and the equilibrium problem files' own
tests check their schemas through this)."""

import pytest

from flycas.errors import FlycasError
from flycas.schema import NUMBER, Key, has_type, type_name, validate_table


def test_types_in_words():
    """Each type as an error message says it: the TOML types, a number, a choice of types, and any other type by
    its repr."""
    assert [type_name(t) for t in (str, int, float, bool, list, dict, NUMBER)] == [
        "a string", "an integer", "a number", "true or false", "a list", "a table", "a number"]
    assert type_name((str, list)) == "a string or a list"
    assert type_name((int, set)) == f"an integer or {set!r}"
    assert type_name(set) == str(set)


def test_booleans_are_neither_numbers_nor_integers():
    """TOML's true/false are bools, which Python counts as ints: has_type does not."""
    assert has_type(True, bool) and has_type(False, bool)
    assert not has_type(True, int) and not has_type(False, NUMBER) and not has_type(True, (int, str))
    assert has_type(3, NUMBER) and has_type(3.5, NUMBER) and has_type(3, int) and not has_type(3.5, int)
    assert not has_type("3", NUMBER)


SCHEMA = {
    "intervals": Key(int, "the number of intervals", lambda v: None if v >= 1 else ">= 1"),
    "period": Key(NUMBER, "the period guess [ms]", lambda v: None if v > 0 else "> 0"),
    "name": Key(str, "a label", required=True),
}


def test_a_valid_table_comes_back_as_given():
    """The keys and values of a valid table, and nothing for the optional keys it leaves out."""
    assert validate_table("f.toml", "orbit", {"name": "a", "period": 2}, SCHEMA) == {"name": "a", "period": 2}
    out = validate_table("f.toml", "orbit", {"name": "a", "intervals": 4, "period": 1.5}, SCHEMA)
    assert out == {"name": "a", "intervals": 4, "period": 1.5} and type(out["period"]) is float


def test_a_numeric_check_sees_a_float():
    """A NUMBER key's check gets the value as a float (an integer in the file is a number like any other); other
    keys' checks get the value as it is."""
    seen = []
    schema = {"x": Key(NUMBER, "x", lambda v: seen.append(type(v))), "n": Key(int, "n", lambda v: seen.append(type(v)))}
    validate_table("f.toml", "s", {"x": 3, "n": 3}, schema)
    assert seen == [float, int]


@pytest.mark.parametrize("section, table, message", [
    ("orbit", {"name": "a", "intervalls": 4}, "f.toml: [orbit] unknown key 'intervalls'; did you mean 'intervals'?"),
    ("orbit", {"name": "a", "zzz": 4}, "f.toml: [orbit] unknown key 'zzz'; valid keys: intervals, period, name"),
    ("", {"name": "a", "zzz": 4}, "f.toml: unknown key 'zzz'; valid keys: intervals, period, name"),
    ("orbit", {"name": "a", "intervals": 2.5},
     "f.toml: [orbit] intervals = 2.5: expected an integer (the number of intervals)"),
    ("orbit", {"name": "a", "intervals": True},
     "f.toml: [orbit] intervals = True: expected an integer (the number of intervals)"),
    ("orbit", {"name": "a", "period": "1"}, "f.toml: [orbit] period = '1': expected a number (the period guess [ms])"),
    ("", {"name": 1}, "f.toml: name = 1: expected a string (a label)"),
    ("orbit", {"name": "a", "intervals": 0}, "f.toml: [orbit] intervals = 0: expected >= 1"),
    ("orbit", {"name": "a", "period": -2}, "f.toml: [orbit] period = -2: expected > 0"),
    ("orbit", {"period": 2.0}, "f.toml: [orbit] missing required key 'name' (a label)"),
    ("", {}, "f.toml: missing required key 'name' (a label)"),
])
def test_every_refusal_names_the_file_section_key_value_and_expectation(section, table, message):
    """The first problem of a table raises FlycasError with the whole message (no section label for the top
    level)."""
    with pytest.raises(FlycasError) as e:
        validate_table("f.toml", section, table, SCHEMA)
    assert str(e.value) == message
