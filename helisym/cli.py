"""The ``helisym`` command line.

``helisym study --out DIR`` runs the main study; ``helisym modes`` prints the blade frequencies;
``helisym aircraft [FILE]`` validates an aircraft file and prints its key numbers; ``helisym trim
--speed KN`` trims the helicopter and prints its controls and attitudes. A user error
(invalid file, impossible request, existing output, an output folder that cannot be made or is in
use) exits with status 2 and a one-line message on stderr, never a traceback; a failure of the
machine (a full disk) with status 1 and one line; ctrl-C exits with 130 and leaves no partial
output file. Set ``HELISYM_DEBUG=1`` to see the
traceback instead.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Sequence

__all__ = ["main"]


# shared with the subcommand modules (cli_margins, cli_frequency_match), which cli imports:
# they live in cli_common so that no subcommand imports this module back
from helisym.cli_common import (COUNT_LIMITS, UserError, _aircraft, check_counts, check_number,  # noqa: E402,F401
                                model_for_condition)


def _cmd_modes(args) -> int:
    from helisym.model.blade import modal_analysis, mode_table

    check_counts(args)
    check_number("--rotor-speed-fraction", args.rotor_speed_fraction, 0.0, 2.0, "(of the nominal rotor speed)")
    check_number("--collective-deg", args.collective_deg, -90.0, 90.0, "deg")
    ac = _aircraft(args.aircraft)
    omega = ac.main_rotor.rotor_speed * args.rotor_speed_fraction
    res = modal_analysis(ac.main_rotor, omega, n_elements=args.n_elements, n_modes=args.n_modes,
                         collective=math.radians(args.collective_deg))
    rows = mode_table(res)
    if args.json:
        print(json.dumps({
            "aircraft": ac.name, "rotor_speed_rad_s": omega, "n_elements": args.n_elements,
            "modes": [{"label": r[0], "frequency_rad_s": r[1], "frequency_hz": r[2], "per_rev": r[3]}
                      for r in rows]}, indent=2))
    else:
        print(f"{ac.name}: blade modes at {omega:.3f} rad/s ({100 * args.rotor_speed_fraction:.0f} % "
              f"rotor speed), {args.n_elements} elements")
        print(f"{'mode':<12}{'rad/s':>10}{'Hz':>10}{'/rev':>9}")
        for label, w, hz, nu in rows:
            print(f"{label:<12}{w:>10.3f}{hz:>10.3f}{nu:>9.3f}")
    return 0


def _cmd_aircraft(args) -> int:
    ac = _aircraft(args.file)
    if args.json:
        print(json.dumps(ac.to_dict(), indent=2))
        return 0
    mr = ac.main_rotor
    print(f"{ac.name}: valid")
    print(f"  main rotor: {mr.n_blades} blades, R = {mr.radius:.3f} m, c = {mr.chord:.3f} m, "
          f"Omega = {mr.rotor_speed:.2f} rad/s, sigma = {mr.solidity:.4f}, e/R = {mr.hinge_offset / mr.radius:.4f}")
    print(f"  gross weight {ac.mass.gross_weight:.0f} N ({ac.mass.mass:.0f} kg)")
    return 0


def _cmd_study(args) -> int:
    from helisym.study import run_study

    ac = _aircraft(args.aircraft)
    result = run_study(args.out, ac, overwrite=args.overwrite, progress=not args.quiet)
    if not args.quiet:
        print(f"study written to {result.out} ({len(result.files)} files, {result.elapsed:.1f} s)")
    return 0


def _cmd_codegen(args) -> int:
    from helisym.codegen import DEFAULT_FUNCTIONS, generate
    from helisym.io import make_folder
    from helisym.model.assembly import build_model

    check_counts(args)
    import re

    if not re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)?", args.prefix):
        raise UserError(f"--prefix: got {args.prefix!r}; expected a C identifier prefix (letters, digits, '_', "
                        "not starting with a digit) or ''")
    if args.trim_speed is not None:
        from helisym.trim import FlightCondition

        try:
            FlightCondition.from_knots(args.trim_speed)
        except ValueError as exc:
            raise UserError(f"--trim-speed: {exc}") from None
    ac = _aircraft(args.aircraft)
    make_folder(args.out)                 # a folder that cannot be made fails before the build
    model = build_model(ac, aero=args.aero, n_modes=args.n_modes, n_aero_stations=args.n_aero_stations,
                        n_unsteady_stations=args.n_unsteady_stations)
    functions = DEFAULT_FUNCTIONS + (("jac_f_y", "jac_f_u") if args.jacobians else ())
    tr = None
    if args.trim_speed is not None:
        from helisym.trim import FlightCondition, trim

        tr = trim(model, FlightCondition.from_knots(args.trim_speed), solver="newton")
    res = generate(model, args.out, overwrite=args.overwrite, functions=functions, trim=tr, prefix=args.prefix)
    print(f"wrote {len(res.files)} files to {res.out} ({res.c_bytes / 1e6:.2f} MB of C: "
          f"{', '.join(res.functions)}); build with: make -C {res.out}")
    return 0


def _cmd_trim(args) -> int:
    import dataclasses

    from helisym.trim import FlightCondition, TrimError, trim

    check_counts(args)
    speed = None
    if args.rotor_speed_pct is not None:
        from helisym.trim.condition import ROTOR_SPEED_RANGE

        pct = check_number("--rotor-speed-pct", args.rotor_speed_pct, 100 * ROTOR_SPEED_RANGE[0],
                           100 * ROTOR_SPEED_RANGE[1], "%")
        speed = _aircraft(args.aircraft).main_rotor.rotor_speed * pct / 100.0
    cond = FlightCondition.from_knots(args.speed, altitude_ft=args.altitude_ft, weight_lb=args.weight_lb,
                                      climb_deg=args.climb_deg, turn_rate_deg_s=args.turn_rate_deg_s,
                                      lateral=args.lateral, rotor_speed=speed)
    model = model_for_condition(args, cond)
    method = args.method or ("inner_outer" if args.aero == "unsteady" else "simultaneous")
    try:
        res = trim(model, cond, harmonics=args.harmonics, method=method, solver=args.solver)
    except TrimError as exc:
        raise UserError(str(exc)) from None
    if args.json:
        out = {"aircraft": model.aircraft.name, "model": dataclasses.asdict(model.config), **res.as_dict()}
        print(json.dumps(out, indent=2))
        return 0
    h_ft = model.config.altitude / 0.3048
    print(f"{model.aircraft.name}: trim at {cond.airspeed_kn:.1f} kn, {h_ft:,.0f} ft, {model.aircraft.mass.gross_weight / 4.4482216152605:,.0f} lb "
          f"({args.aero}, {model.config.n_modes} modes, H = {res.harmonics}, N = {res.n_points}, {res.lateral_mode}"
          f"{f', Omega {res.omega:.3f} rad/s' if speed is not None else ''})")
    rows = [("collective theta_0", res.controls["theta_0"]), ("longitudinal cyclic theta_1s", res.controls["theta_1s"]),
            ("lateral cyclic theta_1c", res.controls["theta_1c"]), ("tail rotor theta_t", res.controls["theta_t"]),
            ("roll attitude phi", res.attitude["phi"]), ("pitch attitude theta", res.attitude["theta"]),
            ("angle of attack alpha_F", res.flow_angles["alpha_F"]), ("sideslip beta_F", res.flow_angles["beta_F"])]
    for label, v in rows:
        print(f"  {label:<30}{math.degrees(v):>9.3f} deg")
    pct = res.stick_percent
    for (name, v), label in zip(res.stick.items(), ("collective stick (up +)", "longitudinal stick (aft +)",
                                                     "lateral stick (right +)", "pedals (right +)")):
        print(f"  {label:<30}{v:>9.3f} in  ({pct[name]:5.1f} % of travel)")
    st = res.stats
    print(f"  max |residual| {res.max_residual:.1e}; {st.solver} ({st.method}) {st.iterations} iterations, "
          f"{st.total_s:.1f} s")
    return 0


def _add_trim_parser(sub) -> None:
    """The ``helisym trim`` sub-command's options."""
    t = sub.add_parser("trim", help="trim the helicopter by harmonic balance and print controls and attitudes")
    t.add_argument("--speed", type=float, required=True, metavar="KN", help="true airspeed [kn]")
    t.add_argument("--aero", choices=("quasi_steady", "unsteady"), default="quasi_steady",
                   help="airfoil aerodynamics (default quasi_steady)")
    t.add_argument("--altitude-ft", type=float, help="ISA altitude [ft] (default 5,250 ft, the seed study's)")
    t.add_argument("--weight-lb", type=float, help="gross weight [lb] (default: the aircraft's)")
    t.add_argument("--climb-deg", type=float, default=0.0, help="flight-path angle [deg]")
    t.add_argument("--turn-rate-deg-s", type=float, default=0.0, help="turn rate [deg/s], positive right")
    t.add_argument("--rotor-speed-pct", type=float, metavar="PCT",
                   help="main-rotor speed [%% of nominal] (tail rotor geared; default 100)")
    t.add_argument("--lateral", choices=("auto", "zero_sideslip", "zero_roll", "coordinated"), default="auto",
                   help="lateral trim equation (auto: zero sideslip below 50 kn, zero roll above)")
    t.add_argument("--harmonics", type=int, default=2, help="harmonics of the blade series")
    t.add_argument("--solver", choices=("ipopt", "newton"), default="newton", help="nonlinear solver")
    t.add_argument("--method", choices=("simultaneous", "inner_outer"),
                   help="default: inner_outer for unsteady, simultaneous otherwise")
    t.add_argument("--n-modes", type=int, default=5, help="blade modes")
    t.add_argument("--n-aero-stations", type=int, default=32, help="blade-element stations")
    t.add_argument("--n-unsteady-stations", type=int, default=5, help="unsteady-airfoil stations")
    t.add_argument("--aircraft", help="aircraft TOML overriding the embedded UH-60A default")
    t.add_argument("--json", action="store_true", help="machine-readable output")
    t.set_defaults(func=_cmd_trim)


def build_parser() -> argparse.ArgumentParser:
    from helisym._version import __version__

    p = argparse.ArgumentParser(prog="helisym", description="Helicopter flight dynamics in CasADi.")
    p.add_argument("--version", action="version", version=f"helisym {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    s = sub.add_parser("study", help="run the main study and write its figures and tables")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--aircraft", help="aircraft TOML overriding the embedded UH-60A default")
    s.add_argument("--overwrite", action="store_true", help="replace existing output files")
    s.add_argument("--quiet", action="store_true", help="no progress output")
    s.set_defaults(func=_cmd_study)

    m = sub.add_parser("modes", help="print the blade natural frequencies")
    m.add_argument("--aircraft", help="aircraft TOML overriding the embedded UH-60A default")
    m.add_argument("--rotor-speed-fraction", type=float, default=1.0, help="fraction of nominal rotor speed")
    m.add_argument("--collective-deg", type=float, default=0.0, help="collective pitch [deg]")
    m.add_argument("--n-elements", type=int, default=4, help="finite elements per blade")
    m.add_argument("--n-modes", type=int, default=5, help="modes kept")
    m.add_argument("--json", action="store_true", help="machine-readable output")
    m.set_defaults(func=_cmd_modes)

    c = sub.add_parser("codegen", help="write C code of the model with a header, build file and example")
    c.add_argument("--out", required=True, help="output folder")
    c.add_argument("--aircraft", help="aircraft TOML overriding the embedded UH-60A default")
    c.add_argument("--aero", choices=("unsteady", "quasi_steady"), default="unsteady")
    c.add_argument("--n-modes", type=int, default=5)
    c.add_argument("--n-aero-stations", type=int, default=32)
    c.add_argument("--n-unsteady-stations", type=int, default=5)
    c.add_argument("--jacobians", action="store_true", help="also generate df/dy and df/du")
    c.add_argument("--trim-speed", type=float, metavar="KN",
                   help="trim at this airspeed first: the example runs at the trimmed state, and the trim "
                        "residual and its Jacobian are generated too")
    c.add_argument("--prefix", default="helisym_",
                   help="prefix of every global C symbol (default helisym_: helisym_f, helisym_residual, ...); "
                        "models with different prefixes link into one program")
    c.add_argument("--overwrite", action="store_true", help="replace existing files")
    c.set_defaults(func=_cmd_codegen)

    _add_trim_parser(sub)

    from helisym.cli_margins import add_parser as _add_margins_parser

    _add_margins_parser(sub)  # helisym margins (helisym/cli_margins.py)

    from helisym.correlation import add_parser as _add_correlate_parser

    _add_correlate_parser(sub)  # helisym correlate (helisym/correlation.py)

    from helisym.cli_frequency_match import add_parser as _add_frequency_match_parser

    _add_frequency_match_parser(sub)  # helisym frequency-match (helisym/cli_frequency_match.py)

    from helisym.maneuver.cli import add_parser as _add_maneuver_parser

    _add_maneuver_parser(sub)  # helisym maneuver (helisym/maneuver/cli.py)

    a = sub.add_parser("aircraft", help="validate an aircraft file and summarise it")
    a.add_argument("file", nargs="?", help="aircraft TOML (default: the embedded UH-60A)")
    a.add_argument("--json", action="store_true", help="print every parameter in SI as JSON")
    a.set_defaults(func=_cmd_aircraft)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``helisym`` command; returns the exit status.

    0: success; 2: bad input (an invalid aircraft file or argument, an impossible request, an
    existing output, an output folder that cannot be created or is in use by another run), with
    one line on stderr naming the thing and the reason; 1: a failure of the machine (a full disk,
    an I/O error), also one line; 130: interrupted (ctrl-C).
    """
    from helisym.io import OutputError
    from helisym.model.aircraft import AircraftDataError
    from helisym.model.interrupt import interruptible

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with interruptible():     # a ctrl-C that CasADi turned into a solver error still ends the run
            return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("helisym: interrupted", file=sys.stderr)
        return 130
    except (AircraftDataError, UserError, ValueError, FileExistsError, NotADirectoryError, IsADirectoryError,
            PermissionError, OutputError) as exc:
        return _fail(exc, 2)
    except OSError as exc:            # the machine, not the input: a full disk, an I/O error
        return _fail(exc, 1)


def _fail(exc: BaseException, status: int) -> int:
    """Print ``exc`` as one line on stderr (its traceback with ``HELISYM_DEBUG=1``); return ``status``."""
    if os.environ.get("HELISYM_DEBUG"):
        raise exc
    msg = " ".join(str(exc).split())
    from helisym.io import OutputError

    if isinstance(exc, OSError) and not isinstance(exc, OutputError) and exc.strerror:
        msg = f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    print(f"helisym: error: {msg}", file=sys.stderr)
    return status


if __name__ == "__main__":  # pragma: no cover
    # run the package module's main (python -m helisym.cli): the subcommand modules raise
    # helisym.cli.UserError, which this __main__ copy's main would not recognise
    from helisym.cli import main as _main

    sys.exit(_main())
