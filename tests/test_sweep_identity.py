"""The checkpoint identity of ``flycas.sweep``: what a sweep is (``SweepSpec`` and its digest), what code computed
it (``code_identity``, ``sources_digest``), and the checkpoint file that holds both (``_line``/``_parse_line``,
``_header``, ``read_checkpoint`` on good, torn, corrupt and foreign files).  Issue 32: these tests own that part of
the module in benchmarks/mutation_scan.py (``SCOPES``), fast enough for a scan: no orbit is solved here -- the
checkpoints are written by the module's own writer from hand-made chain records.  The resumes of real sweeps are
tests/test_sweep.py's and tests/test_sweep_code.py's."""

import dataclasses
import hashlib
import json
import math
import pathlib
import re

import numpy as np
import pytest

import flycas
from flycas import sweep as S
from flycas.control import Controller
from flycas.model import ModelOptions
from flycas.orbit import Collocation, MultipleShooting
from flycas.params import FlyParams
from flycas.sweep import CheckpointError, CodeChangedError, SweepSpec

NAN = float("nan")
OTHER = {"flycas_version": "0.1.9", "code_sha256": "5eed" * 16, "backend": "c"}
"""A code record of another flycas (an older release, another backend)."""
SPEC = SweepSpec(axes=(("stroke_amplitude_deg", (65.0, 75.0)), ("hinge_height_mm", (0.5, 1.0))),
                 locate_boundary=False)
"""Two chains (one per stroke amplitude), four points."""


def _canon(obj) -> str:
    """A canonical text of JSON data, NaN included (dict equality fails on NaN, which is not equal to itself)."""
    return json.dumps(obj, sort_keys=True, allow_nan=True)


def _point(vz: float, ok: bool = True) -> dict:
    """A point record as a chain stores it: every field of POINT_FIELDS (a failed point has NaN values)."""
    p = {k: (NAN if not ok else 0.1 * (i + 1)) for i, k in enumerate(S.POINT_FIELDS)}
    p.update(success=ok, iterations=7 if ok else 50, mean_vz=vz if ok else NAN,
             multipliers_real=[0.5, NAN], multipliers_imag=[0.0, NAN])
    return p


def _chain(cid: int, code: dict) -> dict:
    """A finished chain as run_chain returns it (with a failed point and a crossing), written by ``code``."""
    return {"chain": cid, "points": [[0, _point(0.25 + cid)], [1, _point(0.0, ok=False)]],
            "crossings": [{"value": 0.75, "type": "fold", "xtol": 1e-7}],
            "stats": {"newton": 3, "ipopt": 0, "halvings": 1}, "code": code}


def _write(path: pathlib.Path, spec=SPEC, header_code=None, chains=None) -> list[str]:
    """A checkpoint as run_sweep writes it: the header line, then one line per chain; its lines are returned."""
    code = S.code_identity(S.sweep_backend(spec)) if header_code is None else header_code
    chains = [_chain(c.id, code) for c in S.chains_of(spec)] if chains is None else chains
    lines = [S._line(S._header(spec, code))] + [S._line(c) for c in chains]
    path.write_text("".join(lines))
    return lines


# --- what code computed a sweep: code_identity and sources_digest -----------------------------------------------
def test_code_identity_is_the_version_the_installed_sources_and_the_backend():
    """code_identity(backend) holds exactly its three documented fields: the installed flycas version, the digest
    of the installed package's sources (found here independently, from flycas.__file__) and the backend given."""
    root = pathlib.Path(flycas.__file__).resolve().parent
    for backend in ("c", "vm"):
        code = S.code_identity(backend)
        assert code == {"flycas_version": flycas.__version__, "code_sha256": S.sources_digest(root),
                        "backend": backend}
    assert re.fullmatch(r"[0-9a-f]{64}", S.code_identity("c")["code_sha256"])


def _tree(root: pathlib.Path, files: dict[str, str]) -> pathlib.Path:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


PACKAGE = {"__init__.py": "", "cli.py": "# a front end\n", "model.py": "g = 9.81\n",
           "periodic/__init__.py": "", "periodic/__pycache__/stale.py": "z = 3\n", "periodic/floquet.py": "y = 2\n",
           "plots.py": "# plotting\n", "sweep.py": "n = 1\n", "problem_files/fly.toml": "kind = 'orbit'\n"}
"""A package tree: numeric modules, front ends, a stray file in a bytecode cache, a data file; in path order each
skipped entry (cli.py, the cache, plots.py) has numeric modules after it."""


def test_sources_digest_of_no_sources_is_the_sha256_of_nothing(tmp_path):
    """With no Python source (only a data file and front ends) the digest is the SHA-256 of the empty input."""
    _tree(tmp_path, {"cli.py": "x = 1\n", "notes.txt": "not a source\n"})
    assert S.sources_digest(tmp_path) == hashlib.sha256(b"").hexdigest()


def test_sources_digest_changes_with_every_numeric_source(tmp_path):
    """An edit of any numeric module -- at the top, in a subpackage, before or after a skipped file in path order
    -- or a new module changes the digest; each edit gives a digest of its own."""
    base = _tree(tmp_path / "a", PACKAGE)
    seen = {S.sources_digest(base)}
    for rel in ("__init__.py", "model.py", "periodic/floquet.py", "sweep.py", "periodic/new.py"):
        tree = _tree(tmp_path / rel.replace("/", "_"), PACKAGE)
        _tree(tree, {rel: PACKAGE.get(rel, "") + "# edited, or new\n"})
        seen.add(S.sources_digest(tree))
    assert len(seen) == 6


def test_sources_digest_is_of_paths_and_bytes_not_of_the_front_ends_data_or_caches(tmp_path):
    """The front ends of _NOT_NUMERIC, data files and .py files in __pycache__ do not enter the digest; the same
    bytes under another path, or moved from one module to the next, are other sources."""
    digest = S.sources_digest(_tree(tmp_path / "a", PACKAGE))
    for rel in ("cli.py", "__main__.py", "bench.py", "plots.py", "figures.py", "diagrams.py", "animation.py",
                "periodic/__pycache__/stale.py", "periodic/__pycache__/new.py", "problem_files/fly.toml"):
        tree = _tree(tmp_path / ("x" + rel.replace("/", "_")), PACKAGE)
        _tree(tree, {rel: "import os  # edited, or new\n"})
        assert S.sources_digest(tree) == digest, rel
    renamed = _tree(tmp_path / "r", PACKAGE)
    (renamed / "model.py").rename(renamed / "models.py")
    assert S.sources_digest(renamed) != digest
    moved = _tree(tmp_path / "m", {**PACKAGE, "model.py": "g = 9.81\ny = 2\n", "periodic/floquet.py": ""})
    split = _tree(tmp_path / "s", {**PACKAGE, "model.py": "g = 9.81\n", "periodic/floquet.py": "y = 2\n"})
    assert S.sources_digest(moved) != S.sources_digest(split)


def test_sources_digest_does_not_depend_on_creation_order_or_file_times(tmp_path):
    """The same files written in the opposite order, later, give the same digest (sources in path order)."""
    a = _tree(tmp_path / "a", PACKAGE)
    b = _tree(tmp_path / "b", dict(reversed(list(PACKAGE.items()))))
    assert S.sources_digest(a) == S.sources_digest(b)


# --- what a sweep is: SweepSpec, its dictionary and its digest --------------------------------------------------
VARIED = SweepSpec(axes=(("hinge_height_mm", (0.5, 1.0)),), params=FlyParams().with_values(wing_pitch_phase_deg=72.5),
                   transcription=Collocation(12, 3), backend="vm", model=ModelOptions(n_span=12),
                   floquet_method="product", max_halvings=2, locate_boundary=False, boundary_xtol=1e-6,
                   controller=Controller(gain_pitch=0.3, latency_beats=1.25))
"""Every field of SweepSpec away from its default."""


def test_every_field_of_sweepspec_is_away_from_its_default_in_varied():
    """VARIED (the round-trip case) really moves every field: a field left at its default would not be tested."""
    for f in dataclasses.fields(SweepSpec):
        if f.name != "axes":
            default = f.default_factory() if f.default is dataclasses.MISSING else f.default
            assert getattr(VARIED, f.name) != default, f.name


@pytest.mark.parametrize("spec", [SPEC, VARIED, dataclasses.replace(VARIED, controller=None)],
                         ids=["defaults", "every field", "open loop"])
def test_a_spec_survives_its_dictionary_and_json(spec):
    """from_dict(to_dict()) is the same spec, also through JSON (as a checkpoint header stores it): every field,
    the controller's presence and absence."""
    d = spec.to_dict()
    assert SweepSpec.from_dict(d) == spec
    back = SweepSpec.from_dict(json.loads(json.dumps(d)))
    assert back == spec and back.digest() == spec.digest()


def test_an_open_loop_spec_writes_no_controller():
    """The open loop writes no 'controller' entry (older open-loop checkpoints keep their digests); a closed loop
    writes the controller's own dictionary."""
    assert "controller" not in SPEC.to_dict()
    assert VARIED.to_dict()["controller"] == VARIED.controller.to_dict()
    assert SweepSpec.from_dict({**SPEC.to_dict(), "controller": None}) == SPEC


def test_the_dictionary_names_the_axes_and_settings_in_user_terms():
    """to_dict holds the axes by user-facing name and user units (JSON lists), the parameters, transcription and
    model as their own dictionaries, and the settings as given."""
    d = VARIED.to_dict()
    assert d == {"axes": [["hinge_height_mm", [0.5, 1.0]]], "params": VARIED.params.to_dict(),
                 "transcription": Collocation(12, 3).describe(), "backend": "vm",
                 "model": dataclasses.asdict(ModelOptions(n_span=12)), "floquet_method": "product",
                 "max_halvings": 2, "locate_boundary": False, "boundary_xtol": 1e-6,
                 "controller": VARIED.controller.to_dict()}
    json.dumps(d, allow_nan=False)  # plain JSON data


def _changes():
    """One change of each field of VARIED (and of its axes), each a different sweep."""
    return {
        "axis values": dict(axes=(("hinge_height_mm", (0.5, 1.1)),)),
        "axis name": dict(axes=(("stroke_amplitude_deg", (65.0, 70.0)),)),
        "an added axis": dict(axes=(("stroke_amplitude_deg", (65.0,)), ("hinge_height_mm", (0.5, 1.0)))),
        "fixed parameter": dict(params=FlyParams().with_values(wing_pitch_phase_deg=72.0)),
        "transcription intervals": dict(transcription=Collocation(14, 3)),
        "transcription method": dict(transcription=MultipleShooting()),
        "backend": dict(backend="c"),
        "no backend": dict(backend=None),
        "model": dict(model=ModelOptions(n_span=10)),
        "floquet method": dict(floquet_method="schur"),
        "max halvings": dict(max_halvings=3),
        "locate boundary": dict(locate_boundary=True),
        "boundary xtol": dict(boundary_xtol=2e-6),
        "controller gain": dict(controller=Controller(gain_pitch=0.31, latency_beats=1.25)),
        "controller latency": dict(controller=Controller(gain_pitch=0.3, latency_beats=1.5)),
        "no controller": dict(controller=None),
    }


def test_the_digest_changes_with_each_field_of_the_spec():
    """Each change of any field (an axis, a fixed parameter, the transcription, the backend, the model, the Floquet
    method, the continuation and boundary settings, the controller) gives a digest of its own."""
    changes = _changes()
    assert {f.name for f in dataclasses.fields(SweepSpec)} == {k for c in changes.values() for k in c}
    digests = {"base": VARIED.digest()} | {w: dataclasses.replace(VARIED, **c).digest() for w, c in changes.items()}
    assert len(set(digests.values())) == len(digests), digests
    assert all(re.fullmatch(r"[0-9a-f]{64}", d) for d in digests.values())


def test_the_digest_stays_with_formatting_only_changes():
    """The same sweep spelt otherwise -- integer, NumPy or list axis values, rebuilt from a JSON header -- has the
    same digest, and equal specs built separately agree (no object identity, no memory address in it)."""
    ref = SweepSpec(axes=(("stroke_amplitude_deg", (65.0, 75.0)), ("hinge_height_mm", (0.5, 1.0))),
                    locate_boundary=False)
    spelt = [SweepSpec(axes=[["stroke_amplitude_deg", [65, 75]], ["hinge_height_mm", np.array([0.5, 1.0])]],
                       locate_boundary=False),
             SweepSpec(axes=(("stroke_amplitude_deg", (np.float64(65), np.int64(75))),
                             ("hinge_height_mm", [0.5, 1])), locate_boundary=False),
             SweepSpec.from_dict(json.loads(json.dumps(ref.to_dict(), indent=3)))]
    for s in spelt:
        assert s.digest() == ref.digest() == SPEC.digest()


# --- one checkpoint line: _line and _parse_line -------------------------------------------------------------------
def test_a_line_carries_its_record_exactly_nan_and_infinity_included():
    """_parse_line(_line(obj)) is obj, non-finite values (failed points) and nested containers included."""
    for obj in (_chain(3, OTHER), {"b": [1, {"z": -math.inf, "a": math.inf}], "a": NAN, "é": "ü"}, {}):
        assert _canon(S._parse_line(S._line(obj))) == _canon(obj)


def test_a_line_is_one_json_line():
    """A checkpoint line is one line of JSON ending in its newline (JSON Lines: appends stay well-formed)."""
    text = S._line(_chain(0, OTHER))
    assert text.endswith("\n") and text.count("\n") == 1
    assert set(json.loads(text)) == {"sha256", "data"}


def test_the_checksum_is_of_the_content_not_the_formatting():
    """A line rewritten with other whitespace and another key order (same content) still reads: the checksum is
    of the canonical JSON of the record."""
    obj = {"zeta": 1, "alpha": [2, NAN], "mid": {"y": 1, "x": 2}}
    d = json.loads(S._line(obj))
    reordered = {"data": {k: d["data"][k] for k in reversed(list(d["data"]))}, "sha256": d["sha256"]}
    text = json.dumps(reordered, separators=(",", ":"), allow_nan=True) + "\n"
    assert text != S._line(obj)
    assert _canon(S._parse_line(text)) == _canon(obj)


@pytest.mark.parametrize("text", [
    "", "\n", "not json\n", "[1, 2]\n", '"text"\n', "17\n", "null\n", '{"data": {"chain": 0}}\n',
    '{"sha256": "00", "chain": 0}\n', '{"sha256": "00", "data": {"chain": 0}}\n'])
def test_a_line_that_is_not_a_record_is_refused(text):
    """Not JSON, JSON of another shape (array, string, number, null), an object without checksum or data, or a
    wrong checksum: None (never an exception, never the data)."""
    assert S._parse_line(text) is None


def test_a_changed_or_torn_record_is_refused():
    """One digit changed (still valid JSON: only the checksum tells), the checksum changed, or the line cut: None."""
    good = S._line(_chain(0, OTHER))
    d = json.loads(good)
    d["data"]["points"][0][1]["mean_vz"] += 1e-12
    assert S._parse_line(json.dumps(d, allow_nan=True)) is None
    d = json.loads(good)
    d["sha256"] = d["sha256"].upper()
    assert S._parse_line(json.dumps(d, allow_nan=True)) is None
    for cut in (1, len(good) // 2, len(good) - 3):
        assert S._parse_line(good[:cut]) is None, cut


# --- the header: what the checkpoint belongs to ---------------------------------------------------------------------
def test_the_header_describes_its_sweep_and_code():
    """The header is format 2, names its sweep by digest and in full (the spec rebuilt from it has that digest),
    and the code record it was given."""
    h = json.loads(json.dumps(S._header(VARIED, OTHER), allow_nan=True))
    assert h["flycas_sweep_checkpoint"] == 2 and h["code"] == OTHER
    assert h["spec_sha256"] == VARIED.digest() == SweepSpec.from_dict(h["spec"]).digest()
    assert SweepSpec.from_dict(h["spec"]) == VARIED


# --- read_checkpoint: good files ------------------------------------------------------------------------------------
def test_a_checkpoint_reads_back_its_chains_by_id(tmp_path):
    """The chains written are read back by their ids (not their positions), record for record; by default the code
    is that of this flycas with the sweep's own backend."""
    ck = tmp_path / "s.nc.checkpoint.jsonl"
    now = S.code_identity(S.sweep_backend(SPEC))
    _write(ck, chains=[_chain(1, now), _chain(0, now)])
    got = S.read_checkpoint(ck, SPEC)
    assert sorted(got) == [0, 1]
    for cid in (0, 1):
        assert _canon(got[cid]) == _canon(_chain(cid, now))
    assert _canon(S.read_checkpoint(ck, SPEC, code=now)) == _canon(got)


def test_a_checkpoint_of_a_given_code_reads_with_that_code(tmp_path):
    """With ``code`` given, a checkpoint written by that code reads (the default code would refuse it)."""
    ck = tmp_path / "o.jsonl"
    _write(ck, header_code=OTHER)
    assert sorted(S.read_checkpoint(ck, SPEC, code=OTHER)) == [0, 1]
    with pytest.raises(CodeChangedError):
        S.read_checkpoint(ck, SPEC)


def test_an_empty_checkpoint_or_a_header_alone_has_no_chains(tmp_path):
    """An empty file (a sweep killed before its header) and a header without chains: no finished chain."""
    ck = tmp_path / "e.jsonl"
    ck.write_text("")
    assert S.read_checkpoint(ck, SPEC) == {}
    _write(ck, chains=[])
    assert S.read_checkpoint(ck, SPEC) == {}


def test_a_format_1_header_with_its_code_is_read(tmp_path):
    """Format 1 headers are still read (with a code record matching, chains and all); format 3 is not ours."""
    ck = tmp_path / "v.jsonl"
    lines = _write(ck)
    for version, ok in ((1, True), (2, True), (3, False), (0, False), ("2", False)):
        head = S._header(SPEC, S.code_identity(S.sweep_backend(SPEC)))
        head["flycas_sweep_checkpoint"] = version
        ck.write_text(S._line(head) + "".join(lines[1:]))
        if ok:
            assert sorted(S.read_checkpoint(ck, SPEC)) == [0, 1], version
        else:
            with pytest.raises(CheckpointError, match="not a flycas sweep checkpoint"):
                S.read_checkpoint(ck, SPEC)


# --- read_checkpoint: torn, corrupt, foreign, of another sweep ----------------------------------------------------
def test_a_torn_last_line_is_dropped_with_a_warning_naming_the_line(tmp_path):
    """A last line cut by a killed writer -- anywhere, even just before its newline -- is dropped (that chain is
    recomputed) with a warning naming the file and the line; the chains before it are kept."""
    ck = tmp_path / "t.jsonl"
    lines = _write(ck)
    for tail in (lines[2][: len(lines[2]) // 2], lines[2][:-1], "\n"):
        ck.write_text(lines[0] + lines[1] + tail)
        with pytest.warns(UserWarning) as rec:
            got = S.read_checkpoint(ck, SPEC)
        assert sorted(got) == [0], tail
        assert [str(w.message) for w in rec] == [
            f"{ck}: line 3 is incomplete (interrupted write); that chain is recomputed"]


def test_a_corrupt_line_before_the_last_is_refused_naming_the_line_and_the_remedy(tmp_path):
    """A damaged line that is not the last (no killed writer does that) makes the whole checkpoint untrusted: the
    error names the file, the line number and the remedy."""
    ck = tmp_path / "c.jsonl"
    lines = _write(ck)
    for k, text in ((2, lines[0] + lines[1].replace('"newton": 3', '"newton": 4') + lines[2]),
                    (3, lines[0] + lines[1] + lines[2][:40] + "\n" + lines[2])):
        ck.write_text(text)
        with pytest.raises(CheckpointError) as err:
            S.read_checkpoint(ck, SPEC)
        assert str(err.value) == (f"{ck}: line {k} is corrupt (checksum mismatch); the checkpoint cannot be trusted "
                                  "-- delete it to start over")


def test_a_chain_twice_is_refused(tmp_path):
    """The same chain on two lines (two writers, or a bad merge): refused, naming the chain."""
    ck = tmp_path / "d.jsonl"
    now = S.code_identity(S.sweep_backend(SPEC))
    _write(ck, chains=[_chain(0, now), _chain(1, now), _chain(1, now)])
    with pytest.raises(CheckpointError) as err:
        S.read_checkpoint(ck, SPEC)
    assert str(err.value) == f"{ck}: chain 1 appears twice"


@pytest.mark.parametrize("first", [
    "", "\n", "plain text, not JSON\n", '{"flycas_sweep_checkpoint": 2}\n',
    json.dumps({"success": True, "orbit": {"period_ms": 4.8}}) + "\n"],
    ids=["a chain first", "blank", "text", "unchecksummed", "orbit json"])
def test_a_foreign_or_corrupt_header_is_refused(tmp_path, first):
    """A file that does not start with a checksummed header of ours -- a chain line, a blank line, text, a header
    without its checksum, another flycas file -- is not a checkpoint; the error names the file."""
    ck = tmp_path / "f.jsonl"
    lines = _write(ck)
    ck.write_text(first + "".join(lines[1:]))
    with pytest.raises(CheckpointError) as err:
        S.read_checkpoint(ck, SPEC)
    assert str(err.value) == f"{ck}: not a flycas sweep checkpoint, or its header is corrupt"
    assert not isinstance(err.value, CodeChangedError)


def test_a_corrupt_header_is_refused(tmp_path):
    """A header with one byte changed (still JSON): refused as corrupt, not read as some sweep."""
    ck = tmp_path / "h.jsonl"
    lines = _write(ck)
    ck.write_text(lines[0].replace("hinge_height_mm", "hinge_height_mn") + "".join(lines[1:]))
    with pytest.raises(CheckpointError, match="header is corrupt"):
        S.read_checkpoint(ck, SPEC)


def test_a_checkpoint_of_another_sweep_is_refused_with_the_remedy(tmp_path):
    """A checkpoint of another spec (here one axis value) is refused before any chain is read: the error names the
    file, says why and what to do."""
    ck = tmp_path / "a.jsonl"
    _write(ck, chains=[{"chain": 0}])  # its chains are never looked at
    other = SweepSpec(axes=(("stroke_amplitude_deg", (66.0, 75.0)), ("hinge_height_mm", (0.5, 1.0))),
                      locate_boundary=False)
    with pytest.raises(CheckpointError) as err:
        S.read_checkpoint(ck, other)
    assert str(err.value) == (f"{ck}: the checkpoint belongs to a different sweep (grid or settings changed); "
                              "delete it or restore the original problem")
    assert not isinstance(err.value, CodeChangedError)


# --- read_checkpoint: written by other code -----------------------------------------------------------------------
def _describe(code) -> str:
    return (f"flycas {code['flycas_version']} (sources {code['code_sha256'][:12]}, backend {code['backend']})"
            if code else "an unknown flycas version (a checkpoint from before flycas recorded its code)")


def _refusal(path, then, now) -> str:
    return (f"{path}: the checkpoint was written by {_describe(then)}, but this is {_describe(now)}: resuming would "
            "mix chains computed by two codes. Compute the sweep again with this code (CLI: --resume "
            "--if-code-changed recompute; Python: run_sweep(..., resume=True, on_code_change='recompute')), or "
            "resume with the code that wrote it")


def _recorded(record: dict, code: dict | None) -> dict:
    """``record`` with the code record ``code`` (None: none, as before flycas recorded its code)."""
    out = {k: v for k, v in record.items() if k != "code"}
    return out if code is None else {**out, "code": code}


def test_other_code_in_the_header_or_in_a_chain_is_refused_naming_both(tmp_path):
    """A header or any one chain written by other code (a version, the sources, the backend, or no record at
    all) raises CodeChangedError carrying both records, its message naming the file, both codes (version, the
    sources' first 12 hex digits, backend) and both ways on."""
    ck = tmp_path / "k.jsonl"
    now = S.code_identity("vm")
    others = [OTHER, dict(now, flycas_version="9.9"), dict(now, code_sha256="abcdef0123456789" * 4),
              dict(now, backend="c"), None]
    for then in others:
        for where in ("header", "chain 1"):
            header = _recorded(S._header(SPEC, now), then if where == "header" else now)
            chains = [_chain(0, now), _recorded(_chain(1, now), then if where == "chain 1" else now)]
            ck.write_text(S._line(header) + "".join(S._line(c) for c in chains))
            with pytest.raises(CodeChangedError) as err:
                S.read_checkpoint(ck, SPEC, code=now)
            assert err.value.then == then and err.value.now == now, (then, where)
            assert str(err.value) == _refusal(ck, then, now), (then, where)
            assert isinstance(err.value, CheckpointError) and isinstance(err.value, ValueError)
