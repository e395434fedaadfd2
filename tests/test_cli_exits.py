"""The exit paths of ``flycas.cli.main``: for every way a command can end -- bad input, an interrupt, a missing
package, a broken installation, an engine failure, a closed pipe, a warning -- the exit code and the one line a
user reads (issue 32: these tests own ``main`` and its helpers in benchmarks/mutation_scan.py, fast enough for a
scan: no orbit is solved here)."""

import warnings

import pytest

from flycas import cli
from flycas.errors import FlycasError, PlausibilityWarning
from .test_cli import _one_line, run  # main() in this process, and the one line on stderr


def test_engine_failures_are_exit_1_not_bad_input(capsys, monkeypatch):
    def broken(args):
        raise ValueError("a singular matrix deep inside")

    monkeypatch.setattr(cli, "_cmd_params", broken)
    code, _, err = run(capsys, "params")
    assert code == 1 and "computation failed" in err and "--debug" in err
    monkeypatch.setattr(cli, "_cmd_params", lambda args: (_ for _ in ()).throw(FlycasError("bad thing = 3")))
    code, _, err = run(capsys, "params")
    assert code == 2 and "bad thing = 3" in err


def test_an_interrupt_wrapped_by_a_c_extension_is_exit_130(capsys, monkeypatch):
    # a Ctrl-C raised inside CasADi's DM.__array__ reaches Python as a SystemError from the KeyboardInterrupt
    def wrapped(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as err:
            raise SystemError("<function DM.__array__> returned a result with an exception set") from err

    monkeypatch.setattr(cli, "_cmd_params", wrapped)
    code, _, err = run(capsys, "params")
    assert code == 130 and _one_line(err) == "flycas: interrupted"


def _raising(monkeypatch, exc):
    def cmd(args):
        raise exc

    monkeypatch.setattr(cli, "_cmd_params", cmd)


@pytest.mark.parametrize("exc, code, line", [
    (FlycasError("hinge_height_mm = 99 mm is outside\nsecond line"), 2, "flycas: error: hinge_height_mm = 99 mm is outside"),
    (FlycasError("flycas sweep: already prefixed"), 2, "flycas sweep: already prefixed"),
    (FlycasError(""), 2, "flycas: error: FlycasError"),
    (KeyboardInterrupt("interrupted: 3 of 5 chains are saved"), 130, "flycas: interrupted: 3 of 5 chains are saved"),
    (KeyboardInterrupt(), 130, "flycas: interrupted"),
    (ImportError("No module named 'distributed'", name="distributed"), 2,
     "flycas: error: flycas params needs the Python package distributed, which is not installed: "
     "pip install 'flycas[dask]'"),
    (ImportError("No module named 'flycas.aero'", name="flycas.aero"), 1,
     "flycas: error: No module named 'flycas.aero' -- flycas is not installed completely; reinstall it "
     "(pip install flycas)"),
    (RuntimeError(""), 1, "flycas: error: the computation failed (RuntimeError: RuntimeError); this is not a problem "
     "with your input as far as flycas can tell -- rerun with --debug for the traceback"),
])
def test_each_exit_path_prints_one_line_and_its_code(capsys, monkeypatch, exc, code, line):
    """Bad input exits 2 with the first line of its message (prefixed once); an interrupt 130 with what was saved;
    a missing optional package 2 with the pip command, a missing core module 1; an engine failure 1 -- each as
    exactly one line on stderr, and nothing on stdout."""
    _raising(monkeypatch, exc)
    got, out, err = run(capsys, "params")
    assert (got, _one_line(err), out) == (code, line, "")


def test_an_engine_message_is_cut_to_300_characters(capsys, monkeypatch):
    _raising(monkeypatch, RuntimeError("x" * 1000 + "\nsecond"))
    code, _, err = run(capsys, "params")
    assert code == 1 and "(RuntimeError: " + "x" * 300 + ")" in _one_line(err)


def test_a_closed_pipe_is_a_quiet_success(capsys, monkeypatch):
    """``flycas params | head -1``: the reader closing the pipe is not an error."""
    _raising(monkeypatch, BrokenPipeError())
    assert run(capsys, "params") == (0, "", "")


@pytest.mark.parametrize("exc", [FlycasError("bad value"), RuntimeError("deep inside")])
def test_debug_prints_the_traceback_of_every_error(capsys, monkeypatch, exc):
    _raising(monkeypatch, exc)
    _, _, quiet = run(capsys, "params")
    _, _, loud = run(capsys, "params", "--debug")
    assert "Traceback" not in quiet and "Traceback (most recent call last)" in loud and "in cmd" in loud


def test_no_subcommand_prints_the_help_and_exits_2(capsys):
    code, out, err = run(capsys)
    assert code == 2 and out == "" and err.startswith("usage: flycas") and "simulate" in err


def test_warnings_are_one_line_and_plausibility_only_with_debug(capsys, monkeypatch):
    """A warning inside a command is one ``flycas: warning:`` line (no source line); a PlausibilityWarning is part
    of the report that prints it and shows as a warning only with --debug."""
    def cmd(args):
        warnings.warn("a thing to know", UserWarning)
        warnings.warn("beyond the model", PlausibilityWarning)
        return 0

    monkeypatch.setattr(cli, "_cmd_params", cmd)
    code, _, err = run(capsys, "params")
    assert code == 0 and err == "flycas: warning: a thing to know\n"
    code, _, err = run(capsys, "params", "--debug")
    assert code == 0 and err == "flycas: warning: a thing to know\nflycas: warning: beyond the model\n"


@pytest.mark.parametrize("path, needle", [
    ("out.txt", "expected a file name ending in .nc"),
    ("no_such_dir/out.nc", "does not exist"),
])
def test_an_output_path_is_checked_before_any_computation(tmp_path, path, needle):
    with pytest.raises(FlycasError, match=needle):
        cli._check_out(str(tmp_path / path), (".nc",))
    existing = tmp_path / "done.nc"
    existing.write_text("x")
    cli._check_out(str(existing), (".nc",))  # force (the default) allows an overwrite
    cli._check_out(str(tmp_path / "OUT.NC"), (".nc",))  # the suffix in any case
    cli._check_out(None, (".nc",))
    with pytest.raises(FlycasError, match="exists; choose another name, or pass --force"):
        cli._check_out(str(existing), (".nc",), force=False)


@pytest.mark.parametrize("command, problem, needle", [
    ("orbit", "fig2d", "kind = 'sweep'; `flycas orbit` needs kind = 'orbit' (use `flycas sweep` for this file)"),
    ("optimize", "hover", "kind = 'orbit'; `flycas optimize` needs kind = 'optimize' (use `flycas orbit` for this file)"),
    ("orbit", "brusselator", "kind = 'equilibrium'; `flycas orbit` needs kind = 'orbit' (use `flycas continue` for "
                             "this file)"),
    ("orbit", "continue_h", "kind = 'continue'; `flycas orbit` needs kind = 'orbit' (use `flycas continue` for this "
                            "file)"),
])
def test_a_problem_of_another_kind_names_the_command_that_runs_it(capsys, command, problem, needle):
    code, _, err = run(capsys, command, problem)
    assert code == 2 and _one_line(err).endswith(f"{problem}.toml: {needle}")


def test_every_allowed_output_suffix_is_named():
    with pytest.raises(FlycasError, match=r"expected a file name ending in \.nc or \.json$"):
        cli._check_out("out.txt", (".nc", ".json"))


def test_a_warning_goes_where_the_warnings_module_sends_it():
    """``showwarning``'s contract: ``file`` None means stderr, a given file is written to."""
    import io

    buf = io.StringIO()
    cli._one_line_warning("to a file", UserWarning, "x.py", 1, file=buf)
    assert buf.getvalue() == "flycas: warning: to a file\n"


def test_the_interrupt_search_ends_on_a_cycle_of_causes():
    """Exceptions whose causes form a cycle (``raise a from b`` after ``raise b from a``) are searched once each:
    the answer is False, not an endless loop (run in a thread, so that a loop fails the test instead of hanging)."""
    import threading

    a, b = RuntimeError("a"), ValueError("b")
    a.__cause__, b.__cause__ = b, a
    k = KeyboardInterrupt()
    c = RuntimeError("c")
    c.__cause__, k.__context__ = a, c
    answers = []
    t = threading.Thread(target=lambda: answers.extend([cli._caused_by_interrupt(a), cli._caused_by_interrupt(c)]),
                         daemon=True)
    t.start()
    t.join(10.0)
    assert not t.is_alive() and answers == [False, False]
    wrapped = SystemError("x")
    wrapped.__cause__ = RuntimeError("y")
    wrapped.__cause__.__context__ = k
    assert cli._caused_by_interrupt(wrapped)


def test_without_arguments_main_reads_the_command_line(capsys, monkeypatch):
    """``flycas.cli.main()`` (the console script) parses ``sys.argv[1:]``."""
    import json
    import sys

    monkeypatch.setattr(sys, "argv", ["flycas", "params", "--json"])
    code = cli.main()
    out = capsys.readouterr().out
    assert code == 0 and "hinge_height_mm" in json.loads(out)


def test_a_missing_package_before_a_command_is_known_is_still_named(capsys, monkeypatch):
    """An optional package missing while the command line is parsed (no command known yet): the message names the
    package and the extra, and no command."""
    class Parser:
        def parse_args(self, argv):
            raise ImportError("No module named 'distributed'", name="distributed")

    monkeypatch.setattr(cli, "build_parser", Parser)
    code, _, err = run(capsys, "params")
    assert code == 2 and _one_line(err) == ("flycas: error: flycas needs the Python package distributed, which is "
                                            "not installed: pip install 'flycas[dask]'")
