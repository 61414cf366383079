"""The command line: subcommands, JSON output, one-line errors and exit codes."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from helisym.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "helisym.cli", *args], capture_output=True, text=True)


def test_modes_json(capsys):
    assert main(["modes", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    labels = [m["label"] for m in data["modes"]]
    assert len(labels) == 5 and "flap 1" in labels and "lag 1" in labels
    flap1 = next(m for m in data["modes"] if m["label"] == "flap 1")
    assert flap1["per_rev"] == pytest.approx(flap1["frequency_rad_s"] / 27.0)


def test_modes_table(capsys):
    assert main(["modes", "--n-elements", "6"]) == 0
    out = capsys.readouterr().out
    assert "flap 1" in out and "/rev" in out


def test_invalid_aircraft_is_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[main_rotor]\nradius_ft = -1.0\n")
    r = run("modes", "--aircraft", str(bad))
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "main_rotor.radius_ft" in lines[0] and "Traceback" not in r.stderr


def test_bad_option_value_is_one_line(tmp_path):
    r = run("modes", "--n-elements", "0")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_aircraft_check(capsys, tmp_path):
    assert main(["aircraft"]) == 0
    assert "valid" in capsys.readouterr().out
    assert main(["aircraft", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["main_rotor"]["n_blades"] == 4


def test_study_refuses_to_overwrite(tmp_path):
    (tmp_path / "report.md").write_text("mine")
    r = run("study", "--out", str(tmp_path), "--quiet")
    assert r.returncode == 2 and "report.md" in r.stderr
    assert (tmp_path / "report.md").read_text() == "mine"


def test_a_sigint_turned_into_an_error_exits_130(monkeypatch, capsys):
    """A ctrl-C that CasADi swallowed and turned into another error (see helisym.model.interrupt)
    still ends the command as interrupted: status 130, one line."""
    import signal

    import helisym.cli as cli

    def command(args):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            pass
        raise ValueError("IPOPT: NonIpopt_Exception_Thrown")

    monkeypatch.setattr(cli, "_cmd_aircraft", command)
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert main(["aircraft"]) == 130
    finally:
        signal.signal(signal.SIGINT, inherited)
    assert capsys.readouterr().err == "helisym: interrupted\n"
