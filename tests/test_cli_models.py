"""``eomotion move`` on axis models: --axis, --plant, --jmax; their figures and one-line errors."""

import json

import pytest

from eomotion.cli.app import main

JERK = {"kind": "jerk_limited", "amax": 30, "vmax": 3, "ymax": 1.9, "jmax": 2000}
TWO_MASS = {"kind": "two_mass", "amax": 30, "vmax": 3, "ymax": 1.9, "frequency_hz": 8,
            "damping": 0.02, "load_share": 0.3}


def _file(tmp_path, name, data):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_eompc_on_a_two_mass_axis_leaves_no_vibration_and_a_bound_below(capsys, tmp_path):
    code, out, err = run(capsys, "move", "--generator", "eompc", "--from", "-0.5", "--to", "0.5",
                         "--time", "0.8", "--axis", _file(tmp_path, "belt.json", TWO_MASS),
                         "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert data["axis"]["kind"] == data["plant"]["kind"] == "two_mass"
    assert data["residual_vibration_m"] <= 1e-4 and data["limits_ok"]  # achieved 6e-16 m
    assert 0 < data["bound_kJ"] < data["loss_kJ"]  # a lower bound (0.2139 below 0.2382 kJ)


def test_ptos_plans_rigid_on_a_two_mass_axis_and_vibrates(capsys, tmp_path):
    code, out, _ = run(capsys, "move", "--generator", "ptos", "--from", "-0.5", "--to", "0.5",
                       "--time", "0.8", "--plant", _file(tmp_path, "belt.json", TWO_MASS),
                       "--json")
    data = json.loads(out)
    assert code == 0 and data["axis"]["kind"] == "rigid" and data["plant"]["kind"] == "two_mass"
    assert data["residual_vibration_m"] > 1e-2  # achieved 40.8 mm
    assert data["bound_kJ"] is None  # not the plan's own dynamics: no bound is claimed


@pytest.mark.parametrize("how", ["file", "jmax"])
def test_jerk_limited_eompc_keeps_its_jerk_and_velocity(capsys, tmp_path, how):
    extra = (["--axis", _file(tmp_path, "jerk.json", JERK)] if how == "file"
             else ["--jmax", "2000"])
    code, out, _ = run(capsys, "move", "--generator", "eompc", "--from", "-0.5", "--to", "0.5",
                       "--time", "0.8", *extra, "--json")
    data = json.loads(out)
    assert code == 0 and data["axis"]["kind"] == "jerk_limited"
    assert data["peak_jerk"] <= 2000 * (1 + 1e-9)  # achieved 1396 m/s³
    assert data["peak_velocity"] <= 3.0 * (1 + 1e-9)
    assert data["error_at_deadline_m"] <= 1e-4


def _bad(tmp_path):
    return [
        (["--generator", "eompc", "--axis", _file(tmp_path, "a.json", "{not json")],
         "--axis"),
        (["--generator", "eompc", "--axis", _file(tmp_path, "b.json", {"kind": "belt"})],
         "kind"),
        (["--generator", "eompc", "--axis",
          _file(tmp_path, "c.json", {**TWO_MASS, "frequency_hz": -1})], "frequency_hz"),
        (["--generator", "eompc", "--axis", str(tmp_path / "missing.json")], "--axis"),
        (["--generator", "eompc", "--axis", _file(tmp_path, "d.json", JERK), "--amax", "20"],
         "--amax"),
        (["--generator", "ptos", "--jmax", "2000"], "--jmax"),
        (["--generator", "ptos", "--axis", _file(tmp_path, "e.json", JERK)], "--axis"),
        (["--generator", "tompc", "--plant",
          _file(tmp_path, "f.json", {"kind": "rigid", "amax": 10, "vmax": 1, "ymax": 0.5})],
         "--plant"),
        (["--generator", "tompc", "--plant", _file(tmp_path, "g.json", JERK)], "--plant"),
        (["--generator", "eompc", "--adapt", "--jmax", "2000"], "--adapt"),
        (["--generator", "eompc", "--axis", _file(tmp_path, "h.json", {
            "kind": "matrices", "a": [[0, 1], [0, 0]], "b": [0, 1], "states": ["y", "v"],
            "position": 0, "velocity": 1, "state_max": [1, None], "input_max": 5})],
         "state_max"),
        (["--generator", "eompc", "--axis", _file(tmp_path, "i.json", {
            "kind": "matrices", "a": [[0, 1], [0, 0]], "b": [0, 0], "states": ["y", "v"],
            "position": 0, "velocity": 1, "state_max": [1, 1], "input_max": 5})],
         "controllable"),
    ]


def test_bad_model_input_is_one_line_exit_2(capsys, tmp_path):
    for argv, needle in _bad(tmp_path):
        code, out, err = run(capsys, "move", "--to", "0.5", *argv)
        assert code == 2 and out == "", (argv, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (argv, err)
        assert needle in err, (argv, err)
