"""``helisym trim --json`` carries the trim's named outputs (issue #15)."""
from __future__ import annotations

import json

import pytest

from helisym.cli import main


def test_trim_json_has_the_outputs(capsys):
    assert main(["trim", "--speed", "100", "--aero", "quasi_steady", "--n-modes", "3", "--n-aero-stations", "8",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    o = out["outputs"]
    assert {"main_rotor_power", "tail_rotor_power", "main_rotor_thrust", "coning", "max_mach",
            "margin_delta_lat_pct"} <= set(o)
    assert 3e5 < o["main_rotor_power"] < 3e6


def test_trim_at_another_rotor_speed(capsys):
    """``--rotor-speed-pct``: the trim at 96 % of the nominal speed (main and tail rotor), its
    speed in the JSON's condition; outside 50..130 % a one-line error and exit 2."""
    args = ["trim", "--speed", "100", "--aero", "quasi_steady", "--n-modes", "3", "--n-aero-stations", "8", "--json"]
    assert main(args) == 0
    nominal = json.loads(capsys.readouterr().out)
    assert main(args + ["--rotor-speed-pct", "96"]) == 0
    slow = json.loads(capsys.readouterr().out)
    assert slow["condition"]["rotor_speed"] == pytest.approx(0.96 * 27.0, rel=1e-12)
    assert slow["rotor_speed_rad_s"] == pytest.approx(0.96 * 27.0, rel=1e-12)
    assert nominal["rotor_speed_rad_s"] == 27.0
    # a slower rotor needs more collective for the same thrust
    assert slow["angles_deg"]["theta_0"] > nominal["angles_deg"]["theta_0"] + 0.1
    assert main(args + ["--rotor-speed-pct", "140"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--rotor-speed-pct: got 140" in err and "50..130 %" in err
