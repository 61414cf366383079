"""Grids of trims with control margins, on a process pool or a Dask cluster, streamed to CSV.

:func:`run_sweep` trims the helicopter over a grid of flight conditions (:func:`sweep_grid`:
airspeed x gross weight x CG station x altitude x turn rate x flight-path angle) and records, per
point, the trimmed controls and their margins (:func:`helisym.analysis.margins.margin_row`).

Execution
    ``workers=0`` runs in this process; ``workers=N`` (default: the CPU count) on a local
    :class:`concurrent.futures.ProcessPoolExecutor` (``spawn`` start method); ``scheduler=ADDRESS``
    (or a ``distributed.Client``) on a Dask ``distributed`` cluster (``pip install
    'helisym[cluster]'``). Every worker builds the model of a configuration (weight, CG) once and
    keeps it with its trim equations (:class:`helisym.trim.trim.TrimSystem`) for all the points of
    that configuration it is given. Weight and CG are not parameters of the trim equations: each
    distinct (weight, CG) is a model build (seconds); altitude, airspeed, turn rate and climb
    angle are parameters and cost one trim each.

Warm starts
    The grid is cut into contiguous runs of airspeed along each line of the other variables
    (about as many runs as workers); the points of a run are solved in order, each started from
    the previous point's trim (:func:`helisym.trim.trim_sweep` with its lateral-switch, airspeed
    continuation and cold-start retries), and the first point of a run from the nearest point
    already solved anywhere (scaled distance in the condition variables). A run's points are
    submitted one at a time, so the worker that gets the next point may be another one: the
    previous trim travels as its unknown vector; when the same worker gets it, it also reuses the
    last Newton Jacobian.

Streaming and resume
    With ``out=PATH`` every point is appended to a CSV file as soon as it arrives, flushed and
    fsynced: a crash loses only the points in flight. The file's first line is a comment
    ``# helisym-sweep 1 {...}`` holding the sweep configuration as JSON (aircraft content hash,
    model options, harmonics, solver, tolerance, lateral rule, limits); the second the column
    header. Running again with the same file skips every point already in it (keyed by its
    condition values: airspeed, weight, CG, altitude, turn rate, climb angle) and appends the
    rest; a file written with another configuration or other columns is refused with an error
    naming the difference. Failed points are recorded with their reason (``status='failed'``,
    ``error``) and count as done (``retry_failed=True`` solves them again; the newest row of a
    point wins when the file is read). A partial last line (a crash in mid-write) is dropped, but
    only after the file's first two lines show it is this sweep's: any other file is refused
    unchanged. One process writes a sweep file at a time (an advisory lock on ``.NAME.lock`` next
    to it; a second run gets :class:`helisym.io.OutputLockedError`), and pool workers exit when
    their parent dies (``docs/reliability.md``).

Reading: :func:`read_sweep` returns a :class:`SweepTable` (rows as dicts, numbers as floats,
failed points with NaN margins). CSV only: Parquet would need pyarrow, not a dependency.
"""
from __future__ import annotations

import collections
import csv
import dataclasses
import hashlib
import itertools
import json
import logging
import math
import os
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from helisym.analysis.margins import margin_columns, margin_row
from helisym.model.interrupt import interruptible
from helisym.trim.condition import MAX_AIRSPEED, MAX_STATION, MAX_TURN_RATE, MAX_WEIGHT

__all__ = ["SweepPoint", "SweepTable", "SweepFileError", "KEY_COLUMNS", "sweep_grid", "run_sweep", "read_sweep",
           "sweep_config", "COLUMNS", "FORMAT_VERSION"]

log = logging.getLogger("helisym.sweep")

KNOT = 1852.0 / 3600.0
FOOT = 0.3048
INCH = 0.0254
POUND_FORCE = 4.4482216152605
FORMAT_VERSION = 1
_MAGIC = "# helisym-sweep"
#: Condition columns that identify a point (units in the names).
KEY_COLUMNS = ("airspeed_kn", "weight_lb", "cg_fs_in", "altitude_ft", "turn_rate_deg_s", "climb_deg")
#: Solver columns of every row.
INFO_COLUMNS = ("status", "error", "lateral_mode", "iterations", "attempts", "solve_s", "worker")
#: All columns of a sweep file, in order.
COLUMNS = KEY_COLUMNS + INFO_COLUMNS + tuple(margin_columns())
_TEXT_COLUMNS = {"status", "error", "lateral_mode", "attempts", "worker"} | {c for c in COLUMNS if c.endswith("_side")
                                                                             or c.startswith("limiting")}
#: Scales of the warm-start distance between points [kn, lb, in, ft, deg/s, deg].
_DISTANCE_SCALE = np.array([10.0, 1000.0, 5.0, 3000.0, 5.0, 5.0])


class SweepFileError(ValueError):
    """A sweep file that cannot be resumed (other configuration, other columns, unreadable)."""


@dataclass(frozen=True)
class SweepPoint:
    """One flight condition of a sweep, in the units of its CSV columns.

    Attributes
    ----------
    airspeed_kn : float
        True airspeed [kn].
    weight_lb : float
        Gross weight [lb].
    cg_fs_in : float
        CG fuselage station [in] (butt and water line: the aircraft's).
    altitude_ft : float
        ISA altitude [ft].
    turn_rate_deg_s : float
        Turn rate [deg/s], positive right.
    climb_deg : float
        Flight-path angle [deg], positive climbing.
    """

    airspeed_kn: float
    weight_lb: float
    cg_fs_in: float
    altitude_ft: float
    turn_rate_deg_s: float = 0.0
    climb_deg: float = 0.0

    @property
    def values(self) -> tuple[float, ...]:
        """The point's key values, in the order of ``KEY_COLUMNS``."""
        return tuple(float(getattr(self, k)) for k in KEY_COLUMNS)

    @property
    def key(self) -> tuple[float, ...]:
        """Identity of the point in a sweep file (values rounded to 1e-9)."""
        return _key(self.values)

    @property
    def configuration(self) -> tuple[float, float]:
        """``(weight_lb, cg_fs_in)``: the part of the condition that needs its own model."""
        return (float(self.weight_lb), float(self.cg_fs_in))

    def condition(self, aircraft, lateral: str = "auto"):
        """The :class:`~helisym.trim.condition.FlightCondition` (CG butt and water line from ``aircraft``)."""
        from helisym.trim.condition import FlightCondition

        _, bl, wl = aircraft.mass.cg_station
        return FlightCondition.from_knots(self.airspeed_kn, altitude_ft=self.altitude_ft, weight_lb=self.weight_lb,
                                          climb_deg=self.climb_deg, turn_rate_deg_s=self.turn_rate_deg_s,
                                          cg_station=(self.cg_fs_in * INCH, bl, wl), lateral=lateral)


def _key(values) -> tuple[float, ...]:
    return tuple(round(float(v), 9) for v in values)


def _as_list(name: str, values, unit: str, default) -> list[float]:
    if values is None:
        values = [default]
    elif np.ndim(values) == 0:
        values = [values]
    out = []
    for v in values:
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: expected numbers [{unit}], got {v!r}") from None
        if not math.isfinite(x):
            raise ValueError(f"{name}: expected finite values [{unit}], got {x}")
        out.append(x)
    if not out:
        raise ValueError(f"{name}: expected at least one value [{unit}]")
    if len(set(out)) != len(out):
        raise ValueError(f"{name}: repeated values {sorted(out)} [{unit}]")
    return out


def sweep_grid(airspeed_kn, *, weight_lb=None, cg_fs_in=None, altitude_ft=None, turn_rate_deg_s=0.0, climb_deg=0.0,
               aircraft=None, model_altitude: float = 1600.2) -> list[SweepPoint]:
    """The full grid of :class:`SweepPoint`, configurations outermost, airspeed innermost.

    Parameters
    ----------
    airspeed_kn : sequence of float
        Airspeeds [kn], >= 0.
    weight_lb, cg_fs_in, altitude_ft : sequence of float, optional
        Gross weights [lb], CG fuselage stations [in], ISA altitudes [ft]; default the
        aircraft's weight and CG and the model's altitude (``model_altitude`` [m]).
    turn_rate_deg_s, climb_deg : float or sequence of float
        Turn rates [deg/s] and flight-path angles [deg].
    aircraft : Aircraft, optional
        Source of the defaults (the embedded UH-60A if omitted).

    Returns
    -------
    list of SweepPoint
        Ordered by weight, CG, altitude, turn rate, climb angle, then increasing airspeed.
    """
    if aircraft is None:
        from helisym.model.aircraft import load_aircraft

        aircraft = load_aircraft()
    speeds = _as_list("airspeed_kn", airspeed_kn, "kn", None)
    if any(v < 0 for v in speeds):
        raise ValueError(f"airspeed_kn: got {min(speeds)} kn; expected airspeeds >= 0")
    weights = _as_list("weight_lb", weight_lb, "lb", aircraft.mass.gross_weight / POUND_FORCE)
    if any(w <= 0 for w in weights):
        raise ValueError(f"weight_lb: got {min(weights)} lb; expected weights > 0")
    cgs = _as_list("cg_fs_in", cg_fs_in, "in", aircraft.mass.cg_station[0] / INCH)
    alts = _as_list("altitude_ft", altitude_ft, "ft", model_altitude / FOOT)
    bad = [h for h in alts if not -2000.0 <= h * FOOT <= 20000.0]
    if bad:
        raise ValueError(f"altitude_ft: got {bad[0]} ft; expected within the ISA range -6,562..65,617 ft")
    turns = _as_list("turn_rate_deg_s", turn_rate_deg_s, "deg/s", 0.0)
    climbs = _as_list("climb_deg", climb_deg, "deg", 0.0)
    if any(abs(g) >= 90.0 for g in climbs):
        raise ValueError(f"climb_deg: got {max(climbs, key=abs)} deg; expected |climb| < 90 deg")
    if max(speeds) > MAX_AIRSPEED / KNOT:
        raise ValueError(f"airspeed_kn: got {max(speeds)} kn; expected airspeeds <= {MAX_AIRSPEED / KNOT:.0f} kn")
    if max(weights) > MAX_WEIGHT / POUND_FORCE:
        raise ValueError(f"weight_lb: got {max(weights)} lb; expected weights <= {MAX_WEIGHT / POUND_FORCE:,.0f} lb")
    if max(abs(x) for x in cgs) > MAX_STATION / INCH:
        raise ValueError(f"cg_fs_in: got {max(cgs, key=abs)} in; expected |station| <= {MAX_STATION / INCH:,.0f} in")
    if max(abs(t) for t in turns) > math.degrees(MAX_TURN_RATE):
        raise ValueError(f"turn_rate_deg_s: got {max(turns, key=abs)} deg/s; expected |turn rate| <= "
                         f"{math.degrees(MAX_TURN_RATE):.0f} deg/s")
    if 0.0 in speeds and any(g != 0.0 for g in climbs):
        raise ValueError(f"climb_deg: got {[g for g in climbs if g != 0.0][0]} deg with 0 kn in airspeed_kn; a climb "
                         "angle needs airspeed: drop 0 kn from the airspeeds or sweep climbs at airspeeds > 0")
    return [SweepPoint(v, w, x, h, t, g) for w, x, h, t, g, v in
            itertools.product(weights, cgs, alts, turns, climbs, sorted(speeds))]


# ---------------------------------------------------------------------------------------------
# Configuration of a sweep (what must match for a resume)
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Spec:
    """Everything a worker needs to solve points (pickled once per worker)."""

    aircraft: Any
    model_options: dict
    harmonics: int
    solver: str
    method: str
    tol: float
    lateral: str
    limits: bool
    continuation: int

    @property
    def token(self) -> str:
        return hashlib.sha256(json.dumps(sweep_config(self), sort_keys=True).encode()).hexdigest()[:16]


def sweep_config(spec) -> dict[str, Any]:
    """The configuration written to (and checked against) a sweep file's first line."""
    from helisym._version import __version__
    from helisym.model.cache import canonical

    ac = hashlib.sha256(json.dumps(canonical(spec.aircraft), sort_keys=True).encode()).hexdigest()
    opts = {k: v for k, v in sorted(spec.model_options.items()) if k != "cache"}
    cfg = {"helisym": __version__, "aircraft": spec.aircraft.name, "aircraft_sha256": ac,
           "model_options": opts, "harmonics": spec.harmonics, "solver": spec.solver, "method": spec.method,
           "tol": spec.tol, "lateral": spec.lateral, "limits": spec.limits, "columns": len(COLUMNS)}
    return json.loads(json.dumps(cfg, sort_keys=True))      # the form read back from a file (tuples as lists)


# ---------------------------------------------------------------------------------------------
# The worker side
# ---------------------------------------------------------------------------------------------
_WORKER: dict[str, Any] = {"spec": None, "models": collections.OrderedDict(), "last": {}}
_MAX_MODELS = 4          # models kept per worker (one per weight/CG configuration)


def _init_worker(spec: _Spec, parent: int | None = None) -> None:
    """Process-pool initializer: the spec, once per worker; the worker dies with its parent.

    A worker of a sweep whose driver is killed (SIGKILL, a crash) would otherwise go on with its
    trim, and an idle one could wait for tasks forever. On Linux the kernel kills it when the
    driver thread dies (``PR_SET_PDEATHSIG``); everywhere a daemon thread checks the parent
    process id every 0.2 s and exits when the worker has been re-parented.
    """
    _WORKER["spec"] = spec
    if parent is None:
        return
    die_with_parent(parent)


def die_with_parent(parent: int) -> None:
    """Make this (worker) process exit when process ``parent`` dies: ``PR_SET_PDEATHSIG`` on Linux,
    and everywhere a daemon thread that checks the parent process id every 0.2 s."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)          # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):   # no libc prctl (an unusual libc): the thread below still works
            pass
    if os.getppid() != parent:
        os._exit(1)                          # the parent died before we got here

    def watch():
        while True:
            time.sleep(0.2)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="helisym-parent-watch", daemon=True).start()


def _model_and_system(spec: _Spec, point: SweepPoint, prebuilt=None):
    from helisym.model.assembly import build_model
    from helisym.trim.trim import TrimSystem

    # a model with the weight as a parameter (model_options design=("weight",)) serves every
    # weight: the trim sets the offset from the point's condition, no build per weight
    weight_parameter = "weight" in tuple(spec.model_options.get("design") or ())
    key = (spec.token, (float(point.cg_fs_in),) if weight_parameter else point.configuration)
    cache = _WORKER["models"]
    if key not in cache:
        ac = spec.aircraft
        weight = ac.mass.gross_weight if weight_parameter else point.weight_lb * POUND_FORCE
        mass = dataclasses.replace(ac.mass, gross_weight=weight,
                                   cg_station=(point.cg_fs_in * INCH, ac.mass.cg_station[1], ac.mass.cg_station[2]))
        if prebuilt is not None and prebuilt.aircraft.mass == mass:
            model = prebuilt
        else:
            model = build_model(ac.replace(mass=mass), **spec.model_options)
        cache[key] = (model, TrimSystem(model, spec.harmonics))
        while len(cache) > _MAX_MODELS:
            cache.popitem(last=False)
    cache.move_to_end(key)
    return cache[key]


@interruptible()
def _solve(task: Mapping[str, Any], spec: _Spec, prebuilt=None) -> dict[str, Any]:
    """Solve one point: returns its CSV row and its trim unknowns (for warm starts)."""
    from helisym.trim.trim import trim_sweep

    point: SweepPoint = task["point"]
    row: dict[str, Any] = {c: "" if c in _TEXT_COLUMNS else math.nan for c in COLUMNS}
    row.update(zip(KEY_COLUMNS, point.values))
    row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    t0 = time.perf_counter()
    x_out = None
    try:
        model, system = _model_and_system(spec, point, prebuilt)
        cond = point.condition(model.aircraft, spec.lateral)
        last = _WORKER["last"].get((spec.token, task["run"]))
        x0 = last[1] if last is not None and last[0] == task.get("previous") else task.get("x0")
        if x0 is not None and not hasattr(x0, "x") and np.size(x0) != system.unknowns.size:
            x0 = None                                 # unknowns of another layout: start from the guess
        sw = trim_sweep(model, [cond], harmonics=spec.harmonics, x0=x0, system=system, solver=spec.solver,
                        method=spec.method, tol=spec.tol, limits=spec.limits, continuation=spec.continuation)
        res = sw.results[0]
        row["attempts"] = "+".join(sw.attempts[0])
        if res is None:
            err = sw.errors[0]
            row.update(status="failed", error=f"{err.status}: {' '.join(str(err).split())}",
                       lateral_mode=cond.lateral_mode,
                       iterations=err.iterations if err.iterations is not None else math.nan)
        else:
            row.update(status="ok", error="", lateral_mode=res.lateral_mode, iterations=res.stats.iterations)
            row.update(margin_row(res))
            x_out = np.asarray(res.x, float)
            memo = _WORKER["last"]
            for k in [k for k in memo if k[0] != spec.token]:
                del memo[k]                             # another sweep's trims: release their models
            memo[(spec.token, task["run"])] = (point.key, res)
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        # Recorded, the sweep goes on: ValueError covers an invalid condition or model option
        # (AircraftDataError, InputError) and numpy's LinAlgError; RuntimeError a CasADi error and
        # TrimError; ArithmeticError an overflow. Anything else (TypeError, KeyError, ...) is a
        # bug and ends the sweep; the points already written stay in the file.
        row.update(status="failed", error=f"{type(exc).__name__}: {' '.join(str(exc).split())}",
                   attempts=row.get("attempts", ""))
    row["solve_s"] = time.perf_counter() - t0
    return {"row": row, "x": x_out}


def _solve_pool(task):
    return _solve(task, _WORKER["spec"])


def _solve_dask(task, spec):
    return _solve(task, spec)


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------
def _parse_value(col: str, text: str):
    if col in _TEXT_COLUMNS:
        return text
    if text == "":
        return math.nan
    try:
        return float(text)
    except ValueError:
        return text


@dataclass
class SweepTable:
    """Rows of a sweep (one per point; the newest row of a point when read from a file).

    Attributes
    ----------
    rows : list of dict
        Column -> value (floats for numbers, NaN where a failed point has none).
    config : dict
        The sweep configuration (:func:`sweep_config`).
    path : Path or None
        The CSV file.
    n_computed, n_skipped : int
        Points solved by this run, and points found done in the file.
    time_s : float
        Wall time of the run [s].
    """

    rows: list
    config: dict
    path: Path | None = None
    n_computed: int = 0
    n_skipped: int = 0
    time_s: float = 0.0

    @property
    def columns(self) -> tuple[str, ...]:
        """Column names of the sweep file."""
        return COLUMNS

    @property
    def failed(self) -> list[dict]:
        """Rows of the points that could not be trimmed (with ``error``)."""
        return [r for r in self.rows if r.get("status") != "ok"]

    @property
    def n_failed(self) -> int:
        """Number of failed points."""
        return len(self.failed)

    def select(self, **values) -> list[dict]:
        """Rows whose key columns equal ``values`` (e.g. ``weight_lb=16000``), sorted by airspeed."""
        bad = [k for k in values if k not in KEY_COLUMNS]
        if bad:
            raise ValueError(f"select: unknown columns {bad}; expected some of {KEY_COLUMNS}")
        out = [r for r in self.rows if all(abs(float(r[k]) - float(v)) <= 1e-9 * max(1.0, abs(float(v)))
                                           for k, v in values.items())]
        return sorted(out, key=lambda r: float(r["airspeed_kn"]))

    def values(self, column: str) -> list[float]:
        """Distinct values of a key column, sorted."""
        return sorted({float(r[column]) for r in self.rows})


def read_sweep(path) -> SweepTable:
    """Read a sweep file (:func:`run_sweep`); the newest row of each point is kept.

    Raises
    ------
    SweepFileError
        Not a helisym sweep file, or unreadable content.
    """
    path = Path(path)
    config, rows = _read(path)
    return SweepTable(list(rows.values()), config, path)


def _read_head(path: Path, fh) -> tuple[dict, Any]:
    """The configuration line and the column header of an open sweep file (nothing is changed)."""
    try:
        first = fh.readline()
    except UnicodeDecodeError:
        raise SweepFileError(f"{path} is not a helisym sweep file (not UTF-8 text); choose another output file") \
            from None
    if not first.startswith(_MAGIC):
        raise SweepFileError(f"{path} is not a helisym sweep file (first line {first[:40]!r}); "
                             "choose another output file")
    try:
        version, cfg = first[len(_MAGIC):].strip().split(" ", 1)
        config = json.loads(cfg)
        version = int(version)
    except ValueError:
        raise SweepFileError(f"{path}: unreadable configuration line") from None
    if version != FORMAT_VERSION or not isinstance(config, dict):
        raise SweepFileError(f"{path}: sweep file format {version}, this helisym writes {FORMAT_VERSION}")
    reader = csv.reader(fh)
    try:
        header = next(reader, None)
    except (csv.Error, UnicodeDecodeError):
        header = None
    if header is None or tuple(header) != COLUMNS:
        raise SweepFileError(f"{path}: its columns differ from this helisym's sweep columns "
                             f"({'none' if header is None else len(header)} vs {len(COLUMNS)}); "
                             "it was written by another version: choose another output file")
    return config, reader


def _check_head(path: Path, config: Mapping) -> None:
    """Refuse a file that is not this sweep's before anything is changed in it."""
    with open(path, newline="", encoding="utf-8") as fh:
        old, _ = _read_head(path, fh)
    diff = _config_diff(old, config)
    if diff:
        raise SweepFileError(f"{path} holds a sweep with another configuration ({'; '.join(diff)}); "
                             "it is resumed only by the same sweep: choose another output file")


def _read(path: Path) -> tuple[dict, dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        config, reader = _read_head(path, fh)
        rows: dict[tuple, dict] = {}
        for n, rec in enumerate(reader, start=3):
            if len(rec) != len(COLUMNS):
                raise SweepFileError(f"{path}, line {n}: {len(rec)} fields, expected {len(COLUMNS)}")
            row = {c: _parse_value(c, t) for c, t in zip(COLUMNS, rec)}
            rows[_key(row[k] for k in KEY_COLUMNS)] = row
    return config, rows


def _drop_partial_line(path: Path) -> None:
    """Truncate a file after its last newline (a crash in mid-write leaves a partial row)."""
    with open(path, "rb+") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        if size == 0:
            return
        fh.seek(size - 1)
        if fh.read(1) == b"\n":
            return
        block = min(size, 1 << 16)
        while True:
            fh.seek(size - block)
            data = fh.read(block)
            i = data.rfind(b"\n")
            if i >= 0 or block == size:
                keep = size - block + i + 1 if i >= 0 else 0
                break
            block = min(size, 2 * block)
        log.warning("%s: dropping a partial last line (%d bytes) left by an interrupted run", path, size - keep)
        fh.truncate(keep)


class _Writer:
    """Appends rows to the sweep file, flushed and fsynced one by one."""

    def __init__(self, path: Path, config: dict, new: bool):
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self.fh = open(path, "a", newline="", encoding="utf-8")
        self.csv = csv.writer(self.fh, lineterminator="\n")
        if new:
            self.fh.write(f"{_MAGIC} {FORMAT_VERSION} {json.dumps(config, sort_keys=True)}\n")
            self.csv.writerow(COLUMNS)
            self._sync()

    def _sync(self):
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def write(self, row: Mapping[str, Any]) -> None:
        self.csv.writerow(["" if (isinstance(v := row.get(c, ""), float) and math.isnan(v)) else v for c in COLUMNS])
        self._sync()

    def close(self):
        self.fh.close()


def _config_diff(a: Mapping, b: Mapping) -> list[str]:
    keys = sorted(set(a) | set(b))
    return [f"{k}: file {a.get(k)!r}, now {b.get(k)!r}" for k in keys if a.get(k) != b.get(k)]


# ---------------------------------------------------------------------------------------------
# Executors
# ---------------------------------------------------------------------------------------------
class _Serial:
    """Runs tasks in this process, one at a time (``workers=0``)."""

    def __init__(self, spec, model=None):
        self.spec, self.model, self.pending = spec, model, collections.deque()
        self.slots = 1

    def submit(self, task):
        self.pending.append(task)
        return task

    def next_done(self):
        task = self.pending.popleft()
        return task, _solve(task, self.spec, self.model)

    def close(self, cancel=False):
        self.pending.clear()


class _Pool:
    def __init__(self, spec, workers):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        self.ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                      initializer=_init_worker, initargs=(spec, os.getpid()))
        self.slots = workers
        self.futures: dict = {}

    def submit(self, task):
        f = self.ex.submit(_solve_pool, task)
        self.futures[f] = task
        return f

    def next_done(self):
        from concurrent.futures import FIRST_COMPLETED, wait

        done, _ = wait(list(self.futures), return_when=FIRST_COMPLETED)
        f = next(iter(done))
        task = self.futures.pop(f)
        return task, f.result()

    def close(self, cancel=False):
        procs = list((getattr(self.ex, "_processes", None) or {}).values())
        self.ex.shutdown(wait=not cancel, cancel_futures=cancel)
        if cancel:                    # interrupted or failed: stop the trims in flight now
            for p in procs:
                if p.is_alive():
                    p.terminate()
            for p in procs:
                p.join(5.0)


class _Dask:
    def __init__(self, spec, scheduler):
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise ValueError("scheduler: a Dask cluster needs the 'distributed' package: "
                             "pip install 'helisym[cluster]'") from None
        if isinstance(scheduler, Client):
            self.client, self.own = scheduler, False
        else:
            try:
                self.client, self.own = Client(scheduler, timeout="20s"), True
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"scheduler: cannot connect to the Dask scheduler at {scheduler!r} ({exc})") from None
        self.slots = max(1, sum(self.client.nthreads().values()))
        self.spec_future = self.client.scatter(spec, broadcast=True)
        self.ac = as_completed()
        self.futures: dict = {}

    def submit(self, task):
        f = self.client.submit(_solve_dask, task, self.spec_future, pure=False)
        self.futures[f.key] = (task, f)
        self.ac.add(f)
        return f

    def next_done(self):
        f = next(self.ac)
        task, _ = self.futures.pop(f.key)
        return task, f.result()

    def close(self, cancel=False):
        if cancel:
            for _, f in self.futures.values():
                f.cancel()
        self.futures.clear()
        if self.own:
            self.client.close()


# ---------------------------------------------------------------------------------------------
# The driver
# ---------------------------------------------------------------------------------------------
def _runs(points: list[SweepPoint], n_slots: int) -> list[list[SweepPoint]]:
    """Contiguous airspeed runs along each line of the other variables, about ``n_slots`` in all."""
    lines: dict[tuple, list[SweepPoint]] = {}
    for p in points:
        lines.setdefault(p.values[1:], []).append(p)
    total = len(points)
    target = max(2, math.ceil(total / max(1, n_slots)))
    out = []
    for line in lines.values():
        line.sort(key=lambda p: p.airspeed_kn)
        n = max(1, math.ceil(len(line) / target))
        for part in np.array_split(np.arange(len(line)), n):
            out.append([line[i] for i in part])
    return out


@interruptible()
def run_sweep(points: Sequence[SweepPoint], *, aircraft=None, model_options: Mapping[str, Any] | None = None,
              out=None, workers: int | None = None, scheduler=None, harmonics: int = 2, solver: str = "newton",
              method: str | None = None, tol: float = 1e-9, lateral: str = "auto", limits: bool = False,
              continuation: int = 2, retry_failed: bool = False, progress: bool = False,
              on_point: Callable[[dict], None] | None = None, model=None) -> SweepTable:
    """Trim every point of a grid and record its control margins (see the module docstring).

    Parameters
    ----------
    points : sequence of SweepPoint
        From :func:`sweep_grid` (any order; solved along airspeed runs).
    aircraft : Aircraft, optional
        Default: the embedded UH-60A (``model.aircraft`` if ``model`` is given).
    model_options : dict, optional
        :func:`helisym.build_model` options (``aero``, ``n_modes``, ``n_aero_stations``, ...).
    out : path, optional
        The streamed CSV file (created, or resumed when it exists). ``None``: rows in memory only.
    workers : int, optional
        ``0``: in this process; ``N >= 1``: a local pool of ``N`` processes; default
        ``os.cpu_count()``. Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        Address of a Dask scheduler (e.g. ``'tcp://10.0.0.5:8786'``) or a client.
    harmonics, solver, method, tol, lateral, limits, continuation
        Trim options (:func:`helisym.trim.trim_sweep`); ``method`` defaults to ``'inner_outer'``
        for the unsteady model and ``'simultaneous'`` otherwise; ``limits=False`` lets a trim leave
        the control travel so that its margins go negative instead of the point failing.
    retry_failed : bool
        Solve again the points recorded as failed in ``out``.
    progress : bool
        A tqdm progress bar.
    on_point : callable, optional
        ``on_point(row)`` after each new row is written (in this process).
    model : HelicopterModel, optional
        ``workers=0`` only: a model already built with ``model_options``, used for the points of
        its own weight and CG.

    Returns
    -------
    SweepTable
        Every point of ``points`` (done earlier or now), in the order of ``points``.

    Raises
    ------
    SweepFileError
        ``out`` exists but was written by another configuration (or is not a sweep file); the
        file is left unchanged.
    helisym.io.OutputLockedError
        Another process is writing ``out`` (one writer per sweep file, ``.NAME.lock`` next to it).
    ValueError
        Invalid options.
    """
    from tqdm import tqdm

    t0 = time.perf_counter()
    points = list(points)
    spec, workers = _sweep_spec(points, aircraft, model_options, model, workers, scheduler, harmonics, solver,
                                method, tol, lateral, limits, continuation)
    config = sweep_config(spec)
    writer, lock, done = _open_sweep_file(out, config) if out is not None else (None, None, {})
    out = None if out is None else Path(out)
    keys = {p.key for p in points}
    skip = {k for k, r in done.items() if k in keys and (r.get("status") == "ok" or not retry_failed)}
    todo = [p for p in points if p.key not in skip]
    results = {k: done[k] for k in skip}
    n_computed = 0
    ex = None
    bar = tqdm(total=len(points), initial=len(skip), desc="margin sweep", unit="point", disable=not progress,
               leave=False)
    ok_exit = False
    try:
        if todo:
            if scheduler is not None:
                ex = _Dask(spec, scheduler)
            elif workers == 0:
                ex = _Serial(spec, model)
            else:
                ex = _Pool(spec, min(workers, len(todo)))

            def record(p, row):
                if writer is not None:
                    writer.write(row)
                results[p.key] = row
                bar.set_postfix_str(f"{p.airspeed_kn:.0f} kn {p.weight_lb:.0f} lb {row['status']}")
                bar.update(1)
                if on_point is not None:
                    on_point(row)

            n_computed = _schedule(todo, ex, record)
        ok_exit = True
    finally:
        bar.close()
        if ex is not None:
            ex.close(cancel=not ok_exit)
        if writer is not None:
            writer.close()
        if lock is not None:
            lock.release()
    rows = [results[p.key] for p in points]
    return SweepTable(rows, config, out, n_computed, len(skip), time.perf_counter() - t0)


def _sweep_spec(points, aircraft, model_options, model, workers, scheduler, harmonics, solver, method, tol, lateral,
                limits, continuation) -> tuple["_Spec", int]:
    """The checked options of :func:`run_sweep` as a :class:`_Spec`, and the number of workers."""
    from helisym.trim.condition import LATERAL_MODES

    if not points or not all(isinstance(p, SweepPoint) for p in points):
        raise ValueError("points: expected a non-empty sequence of SweepPoint (see sweep_grid)")
    if len({p.key for p in points}) != len(points):
        raise ValueError("points: the grid repeats a condition")
    if model is not None:
        aircraft = model.aircraft if aircraft is None else aircraft
    if aircraft is None:
        from helisym.model.aircraft import load_aircraft

        aircraft = load_aircraft()
    opts = dict(model_options or {})
    if model is not None:
        cfg = dataclasses.asdict(model.config)
        norm = lambda v: tuple(v) if isinstance(v, (list, tuple)) else v  # noqa: E731 (JSON gives lists)
        clash = {k: (v, cfg[k]) for k, v in opts.items() if k in cfg and norm(cfg[k]) != norm(v)}
        if clash:
            raise ValueError(f"model: its configuration differs from model_options: {clash}")
        opts = {k: v for k, v in cfg.items() if v is not None}
        if workers not in (None, 0) or scheduler is not None:
            raise ValueError("model= is for workers=0 (in this process); workers build their own models")
        workers = 0
    aero = opts.get("aero", "unsteady")
    method = method or ("inner_outer" if aero == "unsteady" else "simultaneous")
    if solver not in ("newton", "ipopt", "rootfinder"):
        raise ValueError(f"solver: got {solver!r}; expected 'newton', 'ipopt' or 'rootfinder'")
    if lateral not in LATERAL_MODES:
        raise ValueError(f"lateral: got {lateral!r}; expected one of {LATERAL_MODES}")
    if workers is None:
        workers = os.cpu_count() or 1
    if not isinstance(workers, int) or workers < 0:
        raise ValueError(f"workers: got {workers!r}; expected an integer >= 0 (0: in this process)")
    return _Spec(aircraft, opts, int(harmonics), solver, method, float(tol), lateral, bool(limits),
                 int(continuation)), workers


def _open_sweep_file(out, config):
    """``(writer, lock, rows done)`` of the sweep file ``out``: locked (one writer per file), checked
    to be of this configuration, its partial last line dropped, then opened for appending."""
    from helisym.io import OutputLock, make_folder

    out = Path(out)
    if out.is_dir():
        raise SweepFileError(f"out: {out} is a folder; expected the sweep file's name")
    make_folder(out.parent)
    # One writer per sweep file: a second run is refused before it reads or changes the file.
    lock = OutputLock(out.parent / f".{out.name}.lock", f"sweep file {str(out)!r}").acquire()
    done: dict[tuple, dict] = {}
    try:
        exists = out.exists() and out.stat().st_size > 0
        if exists:
            _check_head(out, config)           # a foreign file is refused untouched
            _drop_partial_line(out)
            _, done = _read(out)
        writer = _Writer(out, config, new=not exists)
    except BaseException:
        lock.release()
        raise
    return writer, lock, done


def _schedule(todo, ex, record) -> int:
    """Solve the points ``todo`` on the executor ``ex``, each airspeed run in order with warm starts
    (the next point of a run starts from the last trim, a new run from the nearest trim solved so
    far); ``record(point, row)`` for each result as it arrives. Returns the number solved."""
    solved_x: list[tuple[np.ndarray, np.ndarray]] = []     # (scaled point values, trim unknowns)

    def nearest(p: SweepPoint):
        if not solved_x:
            return None
        v = np.asarray(p.values) / _DISTANCE_SCALE
        return min(solved_x, key=lambda t: float(np.sum(np.abs(t[0] - v))))[1]

    runs = collections.deque(enumerate(_runs(todo, ex.slots)))
    state: dict[int, list] = {}                 # run id -> [points, next index]
    n_active = n_computed = 0

    def submit(run_id, idx, x0, previous):
        pts = state[run_id][0]
        ex.submit({"point": pts[idx], "run": run_id, "index": idx, "x0": x0, "previous": previous})

    def start_run():
        nonlocal n_active
        run_id, pts = runs.popleft()
        state[run_id] = [pts, 0]
        submit(run_id, 0, nearest(pts[0]), None)
        n_active += 1

    while runs and n_active < ex.slots:
        start_run()
    while n_active:
        task, res = ex.next_done()
        p = task["point"]
        n_computed += 1
        if res["x"] is not None:
            solved_x.append((np.asarray(p.values) / _DISTANCE_SCALE, res["x"]))
        record(p, res["row"])
        run_id = task["run"]
        pts, idx = state[run_id]
        if idx + 1 < len(pts):
            state[run_id][1] = idx + 1
            x0 = res["x"] if res["x"] is not None else nearest(pts[idx + 1])
            submit(run_id, idx + 1, x0, p.key if res["x"] is not None else None)
        else:
            n_active -= 1
            del state[run_id]
            if runs:
                start_run()
    return n_computed
