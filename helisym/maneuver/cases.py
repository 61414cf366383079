"""The maneuver cases of issue #17: ADS-33E mission-task elements and an inverse simulation.

Each case is a :class:`~helisym.maneuver.ocp.ManeuverProblem` built on a reduced model from the
task's definition; :func:`run_case` solves it, refines it on the averaged model
(:func:`helisym.maneuver.replay.refine`), replays the result on a full periodic model and writes
a JSON summary and a figure. ``helisym maneuver CASE`` and ``docs/examples/maneuver_*.py`` call it.

Task definitions (ADS-33E-PRF, *Aeronautical Design Standard, Performance Specification, Handling
Qualities Requirements for Military Rotorcraft*, US Army AMCOM, 2000, Sec. 3.11, the mission-task
elements; the standard's limits are its desired performance, in feet as it states them). The
standard's text was not available to this project (the public copy is an image-only scan): the
tasks and limits below are those commonly quoted from it, and its subsection numbers are not
given here because they could not be checked.

* **Acceleration-deceleration**: from a stabilized hover, accelerate to at least
  50 kn and decelerate back to a hover, as fast as the aircraft allows; altitude below 50 ft,
  lateral track within +-10 ft, heading within +-10 deg. Here: hover at 25 ft, height above it
  -15..+25 ft (ground clearance 10 ft), minimum time.
* **Hurdle hop**: level flight at 60 kn, pop up over a 50 ft obstacle 500 ft ahead and return to
  the entry height and speed, minimum time to a point 1,300 ft ahead (not one of the standard's
  tasks as such: a pop-up over an obstacle, its track and heading limits taken like the others').
* **Slalom**, by inverse simulation: at 60 kn, turns 50 ft either side of the
  centreline at 500 ft intervals; the path is prescribed (a sine of 50 ft amplitude and 1,000 ft
  wavelength, faded in and out over a half wavelength) and the controls that fly it are solved
  for (tracking objective); altitude within +-10 ft.

Aircraft limits: the blade-pitch travel of the aircraft data (``Controls``); the control rate
:data:`helisym.maneuver.ocp.DEFAULT_RATE_LIMIT`; the shaft power at most
:data:`POWER_LIMIT_W`, the UH-60A's main-transmission dual-engine rating of 2,828 shp, and at
least zero (this model's rotor speed is governed: it cannot absorb power). Sources of the power
figures: the UH-60A's two T700-GE-700 engines of 1,160 kW (1,560 shp) each and the UH-60L's uprated
2,530 kW (3,393 shp) gearbox are stated by Flight International ("General Electric T700-701D
trials get under way", flightglobal.com article 42985); the 2,828 shp of the UH-60A's 28000-series
transmission was found only in a secondary source (an open JSBSim model of the UH-60A,
github.com/MrChillStorm/UH-60, ``fdm/engines.py``: "1414 shp per engine at 100 % rpm (2828 shp
transmission)", citing the GenHel report NASA CR-166309), the primary documents (the operator's
manual TM 1-1520-237-10, NASA CR-166309) not seen. It is below the engines' 3,120 shp, so the
transmission is the limit either way. Attitudes: pitch within +-30 deg and roll within +-15 deg
(the aircrew's limits in these tasks, a choice of this case, not the standard's).
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from helisym.maneuver.ocp import ManeuverProblem, ManeuverResult, Obstacle, limit_violations, solve
from helisym.trim.condition import FOOT, KNOT

__all__ = ["CASES", "POWER_LIMIT_W", "accel_decel", "hurdle_hop", "slalom", "slalom_path", "run_case", "CaseResult",
           "describe", "failed_checks", "report", "tracking_error", "plot_case"]

#: Shaft power limit [W]: 2,828 shp (the UH-60A main transmission's dual-engine rating).
POWER_LIMIT_W = 2828.0 * 745.69987
DEG = math.pi / 180.0
_ATTITUDE = {"theta": (-30 * DEG, 30 * DEG), "phi": (-15 * DEG, 15 * DEG)}


def accel_decel(rm, *, n_intervals: int = 40) -> ManeuverProblem:
    """The ADS-33E-PRF acceleration-deceleration in minimum time (module docstring)."""
    path = {"height": (-15 * FOOT, 25 * FOOT), "y_e": (-10 * FOOT, 10 * FOOT), "psi": (-10 * DEG, 10 * DEG),
            "power": (0.0, POWER_LIMIT_W), **_ATTITUDE}
    return ManeuverProblem(rm, start=0.0, end=0.0, duration=(5.0, 90.0), objective="time", n_intervals=n_intervals,
                           via=[{"ground_speed": (50 * KNOT, None)}], path=path)


def hurdle_hop(rm, *, n_intervals: int = 40) -> ManeuverProblem:
    """A pop-up over a 50 ft obstacle at 60 kn in minimum time (module docstring)."""
    path = {"height": (-10 * FOOT, 120 * FOOT), "y_e": (-10 * FOOT, 10 * FOOT), "psi": (-10 * DEG, 10 * DEG),
            "power": (0.0, POWER_LIMIT_W), **_ATTITUDE}
    return ManeuverProblem(rm, start=60 * KNOT, end=60 * KNOT, duration=(5.0, 60.0), objective="time",
                           n_intervals=n_intervals, final={"x_n": 1300 * FOOT, "z_d": 0.0, "y_e": 0.0},
                           obstacles=[Obstacle(480 * FOOT, 520 * FOOT, 50 * FOOT, edge=10 * FOOT)], path=path)


def slalom_path(t, *, speed=60 * KNOT, amplitude=50 * FOOT, spacing=500 * FOOT, turns: int = 4):
    """The prescribed slalom: north ``speed t``, east ``A w(t) sin(pi x / spacing)`` with ``w`` fading
    in and out over the first and last half wavelength (a quintic step) [m]."""
    t = np.asarray(t, float)
    x = speed * t
    total = (turns + 1) * spacing                      # the turns and the fades
    fade = lambda s: np.where(s <= 0, 0.0, np.where(s >= 1, 1.0, 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5))  # noqa: E731
    w = fade(x / spacing) * fade((total - x) / spacing)
    return x, amplitude * w * np.sin(math.pi * x / spacing)


def slalom(rm, *, n_intervals: int = 60, turns: int = 4) -> ManeuverProblem:
    """The ADS-33E-PRF slalom by inverse simulation (module docstring)."""
    speed = 60 * KNOT
    T = (turns + 1) * 500 * FOOT / speed
    ref = {"x_n": (lambda t: float(slalom_path(t, turns=turns)[0]), 0.5),
           "y_e": (lambda t: float(slalom_path(t, turns=turns)[1]), 0.5),
           "z_d": (lambda t: 0.0, 0.5)}
    path = {"height": (-10 * FOOT, 10 * FOOT), "power": (0.0, POWER_LIMIT_W), "theta": _ATTITUDE["theta"],
            "phi": (-45 * DEG, 45 * DEG)}
    return ManeuverProblem(rm, start=speed, duration=T, objective="tracking", n_intervals=n_intervals,
                           reference=ref, path=path)


CASES: dict[str, Callable] = {"accel-decel": accel_decel, "hurdle-hop": hurdle_hop, "slalom": slalom}


@dataclass(frozen=True)
class CaseResult:
    """A solved case: the reduced-model optimum, the refined one (the coarse one without a
    refinement), the refinement's passes (or None), the full model's replay and the ``summary``."""

    name: str
    coarse: ManeuverResult
    refined: ManeuverResult
    refinement: object
    full_replay: object
    summary: dict


def run_case(name: str, rm, *, problem: ManeuverProblem | None = None, full_model=None, refine_iterations: int = 0,
             n_intervals: int | None = None, out: Path | None = None, overwrite: bool = False,
             progress: bool = False, replay_options: Mapping[str, float] | None = None) -> CaseResult:
    """Solve case ``name`` (:data:`CASES`) on the reduced model ``rm``, optionally refine it on the
    averaged model (``refine_iterations`` passes of :func:`helisym.maneuver.replay.refine`; 0: none),
    replay it on ``full_model`` (default the reduced model's source) and, with ``out``, write
    ``out/maneuver_<name>.json`` and ``.png``. ``problem`` replaces the case's own problem (a
    variant posed by the caller; ``name`` then only names the outputs).

    ``replay_options`` are passed to :func:`~helisym.maneuver.replay.replay` (its CVODES
    tolerances ``rtol``, ``atol``; e.g. :data:`~helisym.maneuver.replay.QUICK_TOLERANCES`).

    The summary holds the duration, iterations and times of the solves, the transcription error,
    the active constraints, and the deviation of each replay from the optimum it flies.
    """
    from helisym.maneuver.replay import refine, replay

    if problem is None and name not in CASES:
        raise ValueError(f"case: got {name!r}; expected one of {sorted(CASES)} or a problem")
    kw = {} if n_intervals is None else {"n_intervals": n_intervals}
    pb = CASES[name](rm, **kw) if problem is None else problem
    od = None
    if out is not None:                                # refuse existing outputs before any work
        from helisym.io import OutputDir

        od = OutputDir(Path(out), overwrite=overwrite)
        od.check_free([f"maneuver_{name}.json", f"maneuver_{name}.png"])
    t0 = time.perf_counter()
    coarse = solve(pb, progress=progress)
    t_coarse = time.perf_counter() - t0
    t0 = time.perf_counter()
    refinement = refine(coarse, iterations=refine_iterations, progress=progress) if refine_iterations > 0 else None
    refined = coarse if refinement is None else refinement.result
    t_refine = time.perf_counter() - t0
    target = rm.source.source if full_model is None else full_model
    t0 = time.perf_counter()
    full = replay(refined, target, **(replay_options or {}))
    t_full = time.perf_counter() - t0
    summary = {
        "case": name,
        "duration_s": refined.duration,
        "coarse": {"duration_s": coarse.duration, "iterations": coarse.iterations, "solve_s": round(t_coarse, 2),
                   "points": int(len(coarse.t)),
                   "objective": coarse.objective, "transcription_error": coarse.transcription_error,
                   "active": coarse.active},
        "refinement": None if refinement is None else {
            "passes": len(refinement.passes) - 1, "converged": refinement.converged, "chosen": refinement.chosen,
            "wall_s": round(t_refine, 2),
            "per_pass": [{k: p[k] for k in ("duration", "objective", "iterations", "defect", "step", "remaining", "proximal", "wall_s")}
                         for p in refinement.passes],
            "transcription_error": refined.transcription_error, "active": refined.active},
        "full_replay": {**full.deviation, "states": int(target.states.size), "wall_s": round(t_full, 2)},
        "max_power_kW": float(np.max(refined.output("power")) / 1e3),
        "limit_violations": limit_violations(refined),
        **({"tracking_error_m": tracking_error(refined)} if refined.problem.objective == "tracking" else {}),
        "power_limit_kW": POWER_LIMIT_W / 1e3,
    }
    if refinement is not None:                         # the coarse optimum flown too: what the refinement gained
        t0 = time.perf_counter()
        cf = replay(coarse, target, **(replay_options or {}))
        summary["coarse_full_replay"] = {**cf.deviation, "wall_s": round(time.perf_counter() - t0, 2)}
    if od is not None:
        try:
            od.json(f"maneuver_{name}.json", summary)
            od.figure(f"maneuver_{name}.png", plot_case(name, coarse, refined, full))
        finally:
            od.close()
    return CaseResult(name=name, coarse=coarse, refined=refined, refinement=refinement, full_replay=full,
                      summary=summary)


def describe(summary: dict) -> str:
    """A few lines on a case's summary: the optimum, its power, the tracking error, the replay."""
    s, fr, c = summary, summary["full_replay"], summary["coarse"]
    lines = [f"optimum: {s['duration_s']:.2f} s in {c['iterations']} iterations ({c['solve_s']:.1f} s); "
             f"largest power {s['max_power_kW']:.0f} kW of {s['power_limit_kW']:.0f}",
             f"active limits: {', '.join(sorted(c['active'])) or 'none'}"]
    if "tracking_error_m" in s:
        lines.append(f"tracking error {s['tracking_error_m']:.3f} m")
    lines.append(f"replay on the {fr['states']}-state model: velocity {fr['velocity']:.2f} m/s, attitude "
                 f"{fr['attitude']:.1f} deg, position {fr['position']:.1f} m, feedback {fr['feedback']:.1f} deg")
    return "\n".join(lines)


def failed_checks(summary: dict, *, transcription_tol: float = 1e-2) -> list[str]:
    """What is wrong with a case's result, if anything: a limit broken, a replay that did not
    complete, a transcription error above ``transcription_tol`` [m/s]."""
    bad = []
    if summary["limit_violations"]:
        bad.append(f"limits broken: {summary['limit_violations']}")
    if not summary["full_replay"]["completed"]:
        bad.append("the replay on the full model did not complete")
    if summary["coarse"]["transcription_error"]["velocity"] > transcription_tol:
        bad.append(f"transcription error {summary['coarse']['transcription_error']}")
    return bad


def report(summary: dict) -> int:
    """Print :func:`describe` of a case's summary and each of its :func:`failed_checks` (on
    standard error); the exit status of an example or script: 1 if a check failed, else 0."""
    print(describe(summary))
    bad = failed_checks(summary)
    for b in bad:
        print("CHECK FAILED:", b, file=sys.stderr)
    return 1 if bad else 0


def tracking_error(res: ManeuverResult) -> float:
    """The largest distance [m] of the optimum's position from the tracked path (the references of
    ``x_n``, ``y_e``, ``z_d`` in the problem) at its points."""
    ref = res.problem.reference
    d2 = np.zeros(len(res.t))
    for name in ("x_n", "y_e", "z_d"):
        if name in ref:
            r = ref[name][0]
            rv = np.array([float(r(t)) for t in res.t]) if callable(r) else np.asarray(r, float)
            d2 += (res.state(name) - rv) ** 2
    return float(np.sqrt(np.max(d2)))


def plot_case(name, coarse: ManeuverResult, refined: ManeuverResult, full):
    """Trajectory, attitudes, blade pitch against its travel and power against its limit: the
    reduced model's optimum, the refined one and the full model's replay."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    a = ax[0, 0]
    a.plot(coarse.state("x_n"), coarse.output("height"), "-", label="optimum (reduced model)")
    if refined is not coarse:
        a.plot(refined.state("x_n"), refined.output("height"), "-", label="refined (averaged model)")
    a.plot(full.x[:, 9], -full.x[:, 11], "--", label="full model replay")
    for ob in refined.problem.obstacles:
        xs = np.linspace(ob.x_start - 3 * ob.edge, ob.x_end + 3 * ob.edge, 100)
        a.fill_between(xs, 0 * xs, ob.profile(xs), color="0.8", label="obstacle")
    ref = refined.problem.reference
    if "y_e" in ref:
        a.plot([], [], color="C3", ls=":", label="prescribed path (east)")
    a.set_xlabel("north [m]")
    a.set_ylabel("height above the start [m]")
    a.legend(fontsize=8)
    a2 = a.twinx()
    a2.plot(refined.state("x_n"), refined.state("y_e"), color="C3", lw=0.8)
    if "y_e" in ref and callable(ref["y_e"][0]):
        a2.plot(refined.state("x_n"), [ref["y_e"][0](t) for t in refined.t], color="C3", ls=":", lw=0.8)
    a2.set_ylabel("east [m]", color="C3")
    a = ax[0, 1]
    for k, lab in ((6, "roll"), (7, "pitch"), (8, "heading")):
        a.plot(refined.t, np.degrees(refined.x[:, k]), label=lab)
        a.plot(full.t, np.degrees(full.x[:, k]), "--", color=a.lines[-1].get_color(), lw=0.8)
    a.axhline(30, color="0.5", ls=":", lw=0.7)
    a.axhline(-30, color="0.5", ls=":", lw=0.7)
    a.set_xlabel("t [s]")
    a.set_ylabel("attitude [deg] (dashed: full model)")
    a.legend(fontsize=8)
    a = ax[1, 0]
    ctl = refined.problem.model.source.source.aircraft.controls
    for j, lab in enumerate(("theta_0", "theta_1s", "theta_1c", "theta_t")):
        a.plot(refined.t, np.degrees(refined.u[:, j]), label=lab)
        c = a.lines[-1].get_color()
        a.axhline(math.degrees(ctl.pitch_min[j]), color=c, ls=":", lw=0.7)
        a.axhline(math.degrees(ctl.pitch_max[j]), color=c, ls=":", lw=0.7)
    a.set_xlabel("t [s]")
    a.set_ylabel("blade pitch [deg] (dotted: travel)")
    a.legend(fontsize=8, ncol=2)
    a = ax[1, 1]
    a.plot(refined.t, refined.output("power") / 1e3, label="shaft power")
    a.axhline(POWER_LIMIT_W / 1e3, color="k", ls="--", lw=0.8, label="limit")
    a.plot(refined.t, np.hypot(refined.state("u"), refined.state("w")) / KNOT * 10, label="airspeed x 10 [kn]")
    a.set_xlabel("t [s]")
    a.set_ylabel("power [kW]")
    a.legend(fontsize=8)
    fig.suptitle(f"{name}: {refined.duration:.2f} s")
    fig.tight_layout()
    return fig
