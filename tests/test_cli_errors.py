"""Errors as values: an input error carries its argument, the command line names it by the
command's option from a table, and anything else is a bug (exit 1, one line, the traceback on
request)."""

from __future__ import annotations

import pickle
import subprocess
import sys

import pytest

from eomotion.cli import move, rally
from eomotion.cli.app import main, said
from eomotion.core import _checks
from eomotion.core.errors import INPUT_ERRORS, InputError, InputTypeError

HINT = "EOMOTION_DEBUG=1"


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _raising(exc: BaseException):
    def raiser(*args, **kwargs):
        raise exc

    return raiser


# -- the error values --------------------------------------------------------------------------

def test_an_input_error_is_a_value_error_and_says_its_argument():
    err = InputError("amax", "must be > 0, got -1")
    assert isinstance(err, ValueError) and not isinstance(err, TypeError)
    assert err.argument == "amax" and str(err) == "amax must be > 0, got -1"
    assert str(InputError("axis", ": a two-mass model")) == "axis: a two-mass model"
    typed = InputTypeError("target", "must be a real number, got str '1'")
    assert isinstance(typed, TypeError) and not isinstance(typed, ValueError)
    assert isinstance(err, INPUT_ERRORS) and isinstance(typed, INPUT_ERRORS)


def test_the_checks_raise_input_errors_naming_their_argument():
    with pytest.raises(InputError) as exc:
        _checks.within("amax", 5.0, 0.01, 1.0, "m/s²")
    assert exc.value.argument == "amax" and str(exc.value).startswith("amax must be in [0.01, 1]")
    with pytest.raises(InputTypeError) as typed:
        _checks.finite("vmax", "3")
    assert typed.value.argument == "vmax"
    with pytest.raises(InputTypeError) as typed:
        _checks.integer("hits", 2.5)
    assert typed.value.argument == "hits"


def test_a_message_is_said_with_other_names_without_touching_its_text():
    err = InputError("window", say=lambda n: f"raise {n('amax')} or give {n('window')}")
    assert str(err) == "raise amax or give window"
    table = {"amax": "--amax", "window": "--window"}
    assert err.message(lambda a: table.get(a, a)) == "raise --amax or give --window"
    # a value that happens to spell an argument's name is left alone: no rewriting
    path = InputError("path", message="'amax must be' exists already; refusing to overwrite it",
                      allow="overwrite")
    assert str(path).endswith("(pass overwrite=True)")
    assert said(path, {"amax": "--amax"}) == ("'amax must be' exists already; refusing to "
                                               "overwrite it (use --force)")


def test_an_input_error_crosses_a_process_boundary_with_its_argument():
    err = InputError("window", say=lambda n: f"give {n('window')}")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is InputError and back.argument == "window" and str(back) == "give window"


def test_the_table_maps_an_argument_to_the_command_option():
    assert said(InputError("y0", "must be in [-1.9, 1.9] m, got 3"), move.OPTIONS) == \
        "--from must be in [-1.9, 1.9] m, got 3"
    assert said(InputError("homing_time", "must be > 0, got 0"), rally.OPTIONS) == \
        "--homing must be > 0, got 0"
    # an argument no option of the command gives keeps its own name
    assert said(InputError("c3", "must be >= 0, got -1"), move.OPTIONS) == "c3 must be >= 0, got -1"


# -- the command line ------------------------------------------------------------------------

def test_an_input_error_from_deep_inside_is_named_by_its_option(capsys, monkeypatch):
    import eomotion.analysis.moves

    monkeypatch.setattr(eomotion.analysis.moves, "simulate", _raising(InputError(
        "bandwidth_hz", say=lambda n: f"{n('bandwidth_hz')} must be <= 100 Hz with "
                                      f"{n('mass_ratio')} 0.5")))
    code, out, err = run(capsys, "move", "--to", "1")
    assert code == 2 and out == ""
    assert err.splitlines() == ["eomotion: error: --bandwidth must be <= 100 Hz with "
                                "--mass-ratio 0.5"]


def test_a_real_move_refused_by_the_library_names_the_option(capsys):
    # the library's deadline check (run_move) raises InputError("deadline"): the table says --time
    code, _, err = run(capsys, "move", "--to", "1", "--time", "1e-8")
    assert code == 2 and err.startswith("eomotion: error: --time (at least one 1 ms period of "
                                        "PTOS) must be in [0.001, 600] s, got 1e-08")


@pytest.mark.parametrize("exc", [ValueError("an internal check failed"),
                                 TypeError("unsupported operand"),
                                 ZeroDivisionError("float division by zero"),
                                 KeyError("energy_kJ")])
def test_an_internal_error_is_one_line_exit_1_with_the_debug_hint(capsys, monkeypatch, exc):
    import eomotion.analysis.moves

    monkeypatch.delenv("EOMOTION_DEBUG", raising=False)
    monkeypatch.setattr(eomotion.analysis.moves, "simulate", _raising(exc))
    code, out, err = run(capsys, "move", "--to", "1")
    lines = err.strip().splitlines()
    assert code == 1 and out == "" and len(lines) == 1, err
    assert lines[0].startswith("eomotion: internal error of eomotion (") and HINT in lines[0]
    assert type(exc).__name__ in lines[0] and "--debug" in lines[0] and "Traceback" not in err


@pytest.mark.parametrize("how", ["env", "flag"])
def test_debug_prints_the_traceback_of_an_internal_error(capsys, monkeypatch, how):
    import eomotion.analysis.moves

    monkeypatch.setattr(eomotion.analysis.moves, "simulate",
                        _raising(ZeroDivisionError("float division by zero")))
    if how == "env":
        monkeypatch.setenv("EOMOTION_DEBUG", "1")
        code, out, err = run(capsys, "move", "--to", "1")
    else:
        monkeypatch.delenv("EOMOTION_DEBUG", raising=False)
        code, out, err = run(capsys, "--debug", "move", "--to", "1")
    assert code == 1 and out == ""
    assert "Traceback (most recent call last)" in err and "ZeroDivisionError" in err
    assert err.strip().splitlines()[-1].startswith("eomotion: internal error of eomotion")
    assert HINT not in err.strip().splitlines()[-1]  # the traceback is there already


def test_debug_leaves_bad_input_one_line(capsys, monkeypatch):
    monkeypatch.setenv("EOMOTION_DEBUG", "1")
    code, _, err = run(capsys, "--debug", "move", "--to", "9")
    assert code == 2 and err.splitlines() == ["eomotion: error: --to must be in [-1.9, 1.9] m, "
                                              "got 9.0"]


def test_an_internal_error_in_a_child_process_exits_1():
    # the console entry point, end to end: a bug is not a usage error to a calling script
    code = ("import sys, eomotion.analysis.moves as m\n"
            "def bug(*a, **k):\n"
            "    raise ValueError('an internal check failed')\n"
            "m.simulate = bug\n"
            "from eomotion.cli import main\n"
            "sys.exit(main(['move', '--to', '1']))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 1 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
