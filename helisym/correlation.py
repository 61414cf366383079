"""Correlation with UH-60A flight test: ``helisym correlate`` and :func:`correlate` (issue #12).

The shipped cases (``helisym/data/flight_test/``, verbatim copies of public digitized NASA figures;
see its README and ``docs/correlation.md``) and any file of the same formats:

- ``trim`` (Ballin, NASA TM-88360, Fig. B1): level-flight trims at the figure's printed conditions
  (16,000 lb, CG FS 351.0 in, 5,250 ft density altitude) at each flight-test run's true airspeed;
  per panel the RMS over the runs of model minus test, in the panel's units, with the largest
  error and where, for helisym quasi-steady and unsteady and for each GenHel curve interpolated at
  the run's airspeed.
- ``sideslip`` (Kaplita, NASA CR-177360, Figs. 10-13): steady-heading sideslips, compared as trends
  from zero sideslip (change of each quantity from its zero-sideslip value).
- ``transient`` (Ballin App. D): the file's header names its test file (``File 201``), whose
  Table C1 row gives the weight, CG, density altitude, equivalent airspeed (converted to true
  airspeed at the density altitude) and rotor speed. The model is trimmed there with the
  stabilator fixed at its trim value (App. C), then flies the flight-test control traces as
  increments from their first sample added to its own trim stick positions, through the stick
  mixing of :mod:`helisym.model.controls`. Every response quantity of the file is compared as its
  change from its value at the start of the record; points flagged ``merged`` (test line drawn on
  the GenHel line) are left out of every metric, for every model.

The file kind is recognised by its header row, never by its name, so a new file of the same format
runs without code changes; a file of an unknown kind or one that cannot be read becomes a case with
``status: "error"`` and a one-line ``error``, and the run goes on.

Output (:func:`write_outputs`, through :class:`helisym.io.OutputDir`): ``correlation.json`` with the
fixed schema ``{"cases": [{"case", "kind", "status", "error", "conditions", "metrics": [{"quantity",
"metric", "unit", "helisym_quasi_steady", "helisym_unsteady", "reference_model",
"reference_models"}]}]}``, ``correlation.md`` (one table per case and a summary) and one figure per
case, ``correlation_<case>.png`` (controls above, responses below).

The model is never tuned to a case: the aircraft data are the embedded UH-60A's, changed only to
the case's weight, CG station and rotor speed (and, with ``waterline="data"``, its CG waterline).
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

__all__ = ["DATA_DIR", "AEROS", "KINDS", "CaseFileError", "TestConditions", "CaseResult", "CorrelationResult",
           "correlate", "file_kind", "read_table_c1", "read_transient", "read_trim_sweep", "read_sideslip",
           "transient_file_number", "eas_to_tas", "error_metrics", "rms", "change_from_start", "shipped_cases",
           "write_outputs", "add_parser", "HP", "PEDAL_STROKE_ALT_IN", "B1_CONDITIONS", "INPUT_TOLERANCE_IN",
           "LOW_SPEED_KT", "RUN_MATCH_KT", "ACCELEROMETER_STATION_IN", "Series", "TransientData", "output_names",
           "planned_names", "markdown", "summary_counts", "plot_case", "b1_blade_pitch"]

#: Folder of the shipped flight-test files (verbatim copies, see its README.md).
DATA_DIR = Path(__file__).resolve().parent / "data" / "flight_test"
#: helisym aerodynamic models compared.
AEROS = ("quasi_steady", "unsteady")
#: Case kinds of ``correlation.json``.
KINDS = ("transient", "trim", "sideslip")
HP = 745.69987158227  #: one mechanical horsepower [W]
INCH = 0.0254
LBF = 4.4482216152605
FT = 0.3048
KNOT = 1852.0 / 3600.0
#: The other candidate for Ballin's 100 % pedal (data README, pitfall 7): the 4.92 in stroke
#: without overtravel, against the aircraft file's 5.38 in.
PEDAL_STROKE_ALT_IN = 4.92
#: Required header columns of each file kind (the header row identifies the kind).
_HEADERS = {
    "transient": ("quantity", "unit", "series", "t_s", "value", "flag"),
    "trim": ("panel", "quantity", "unit", "x_quantity", "x_unit", "series", "x", "y", "flag"),
    "sideslip": ("figure", "panel", "quantity", "unit", "airspeed_kt", "point", "sideslip_deg", "value", "flag"),
    "sideslip_reference": ("figure", "panel", "quantity", "unit", "airspeed_kt", "series", "sideslip_deg", "value"),
    "conditions": ("file", "gross_weight_lbm", "cg_station_in", "cg_waterline_in", "density_altitude_ft",
                   "equivalent_airspeed_kt", "rotor_speed_rad_s"),
}
#: Stick channels of the transient files -> model stick channel (signs agree: up, aft, right, right).
_STICK_OF = {"collective": "delta_col", "longitudinal_cyclic": "delta_lon", "lateral_cyclic": "delta_lat",
             "pedals": "delta_ped"}
_STICK_ORDER = ("delta_col", "delta_lon", "delta_lat", "delta_ped")
#: Response quantities of the transient files -> (model state, factor to the file's unit).
_RESPONSE_OF = {"pitch_attitude": ("theta", 180.0 / math.pi), "roll_attitude": ("phi", 180.0 / math.pi),
                "heading": ("psi", 180.0 / math.pi), "pitch_rate": ("q", 180.0 / math.pi),
                "roll_rate": ("p", 180.0 / math.pi), "yaw_rate": ("r", 180.0 / math.pi),
                "vertical_acceleration_cg_sensor": ("a_z_sensor", 1.0 / FT)}
#: The flight-test control traces are flown within this distance [in] of the digitized points
#: (:meth:`InputHistory.simplified`: fewer integrator restarts; about the reading resolution of the
#: 300 dpi scans, 1 % of a 2 in axis).
INPUT_TOLERANCE_IN = 0.02
#: App. C: the CG accelerometer station (FS, BL, WL) [in].
ACCELEROMETER_STATION_IN = (389.0, -31.0, 207.7)
#: Trim quantities (B1 panel quantity / Kaplita quantity) the model has.
_TRIM_OF = {"longitudinal_cyclic": "lon", "longitudinal_stick": "lon", "lateral_cyclic": "lat",
            "lateral_stick": "lat", "collective": "col", "collective_stick": "col", "pedal": "ped",
            "pitch_attitude": "theta", "roll_angle": "phi", "roll_attitude": "phi", "sideslip": "beta",
            "stabilator_incidence": "stab", "main_rotor_power": "power"}
#: B1 runs below this true airspeed [kt] are the low-speed runs of pitfall 2 (collective and power
#: read high); metric ``rms_40_150kt`` (the issue's target range) leaves them out.
LOW_SPEED_KT = 40.0
#: A B1 test point belongs to the run of nearest airspeed if within this distance [kt] (hand
#: plotting scatters a run by up to ~2 kt between panels).
RUN_MATCH_KT = 4.0


class CaseFileError(ValueError):
    """A case file that cannot be read or is of no known kind (one line: file and reason)."""


# =============================================================================================
# Readers
# =============================================================================================
def _read(path: str | Path) -> tuple[list[str], list[str], list[dict[str, str]]]:
    """``(comment lines, header, rows)`` of a ``#``-commented CSV (LF or CRLF line endings)."""
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except IsADirectoryError:
        raise CaseFileError(f"{p}: is a folder") from None
    except OSError as exc:
        raise CaseFileError(f"{p}: cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise CaseFileError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    comments, body = [], []
    for line in text.splitlines():
        s = line.strip()
        if not s:
            continue
        (comments if s.startswith("#") else body).append(line)
    if not body:
        raise CaseFileError(f"{p}: no header row (empty or comments only)")
    reader = csv.reader(io.StringIO("\n".join(body)))
    header = [h.strip() for h in next(reader)]
    rows = []
    for i, r in enumerate(reader, start=2):
        if len(r) != len(header):
            raise CaseFileError(f"{p}: data row {i} has {len(r)} fields; the header has {len(header)}")
        rows.append({h: v.strip() for h, v in zip(header, r)})
    return [c.lstrip("#").strip() for c in comments], header, rows


def file_kind(path: str | Path) -> str:
    """The kind of a data file from its header row.

    Returns one of ``'transient'``, ``'trim'``, ``'sideslip'`` (cases) or ``'sideslip_reference'``,
    ``'conditions'`` (companion tables: Kaplita's GenHel curves, Ballin's Table C1).

    Raises
    ------
    CaseFileError
        If the file cannot be read or its header matches no kind.
    """
    _, header, _ = _read(path)
    return _kind_of(path, header)


def _kind_of(path, header) -> str:
    cols = set(header)
    for kind, need in _HEADERS.items():
        if set(need) <= cols:
            return kind
    raise CaseFileError(f"{path}: unknown kind of file (header {','.join(header)[:80]}); expected a Ballin "
                        "App. D transient, a Fig. B1 trim sweep or a Kaplita sideslip file")


def _float(p, row, col) -> float:
    try:
        v = float(row[col])
    except (KeyError, ValueError):
        raise CaseFileError(f"{p}: column {col!r}: expected a number, got {row.get(col)!r}") from None
    if not math.isfinite(v):
        raise CaseFileError(f"{p}: column {col!r}: expected a finite number, got {row[col]!r}")
    return v


def eas_to_tas(eas_kt: float, density_altitude_ft: float) -> float:
    """True airspeed [kt] of an equivalent airspeed [kt] at an ISA density altitude [ft].

    ``V_T = V_E sqrt(rho_0 / rho)``, ``rho`` the ISA density at the density altitude (that is what a
    density altitude means) and ``rho_0 = 1.225 kg/m^3``.
    """
    from helisym.model.atmosphere import RHO0, isa

    return float(eas_kt) * math.sqrt(RHO0 / float(isa(float(density_altitude_ft) * FT).density))


@dataclass(frozen=True)
class TestConditions:
    """One row of Ballin's Table C1: the configuration and condition of a test file."""

    file: str
    figure: str
    gross_weight_lb: float
    cg_station_in: float
    cg_waterline_in: float
    density_altitude_ft: float
    pressure_altitude_ft: float | None
    equivalent_airspeed_kt: float
    rotor_speed_rad_s: float

    @property
    def true_airspeed_kt(self) -> float:
        """True airspeed [kt] at the density altitude (:func:`eas_to_tas`)."""
        return eas_to_tas(self.equivalent_airspeed_kt, self.density_altitude_ft)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping, with the true airspeed."""
        return {**dataclasses.asdict(self), "true_airspeed_kt": self.true_airspeed_kt}


def read_table_c1(path: str | Path) -> dict[str, TestConditions]:
    """Ballin's Table C1 (or any file of its columns): test-file number -> :class:`TestConditions`."""
    _, header, rows = _read(path)
    if _kind_of(path, header) != "conditions":
        raise CaseFileError(f"{path}: not a table of test conditions (Table C1 columns)")
    out = {}
    for r in rows:
        pa = r.get("pressure_altitude_ft", "")
        out[r["file"]] = TestConditions(
            file=r["file"], figure=r.get("figure", ""), gross_weight_lb=_float(path, r, "gross_weight_lbm"),
            cg_station_in=_float(path, r, "cg_station_in"), cg_waterline_in=_float(path, r, "cg_waterline_in"),
            density_altitude_ft=_float(path, r, "density_altitude_ft"),
            pressure_altitude_ft=float(pa) if pa else None,
            equivalent_airspeed_kt=_float(path, r, "equivalent_airspeed_kt"),
            rotor_speed_rad_s=_float(path, r, "rotor_speed_rad_s"))
    return out


def transient_file_number(comments: Sequence[str]) -> str | None:
    """The test file named in a transient's header (``'... File 201: ...'`` -> ``'201'``)."""
    for c in comments:
        m = re.search(r"\bFile\s+(\d+)\b", c)
        if m:
            return m.group(1)
    return None


@dataclass
class Series:
    """One digitized curve: abscissa (time [s], airspeed [kt] or sideslip [deg]), value, flags."""

    x: np.ndarray
    y: np.ndarray
    flag: np.ndarray

    def keep(self) -> np.ndarray:
        """Mask of the points used in metrics: not ``merged`` (line drawn on another) and finite."""
        return np.array(["merged" not in f.split() for f in self.flag], dtype=bool) & np.isfinite(self.y)


@dataclass
class TransientData:
    """A transient file: header, test-file number and every (quantity, series) curve."""

    path: Path
    comments: list[str]
    file_number: str | None
    units: dict[str, str]
    series: dict[tuple[str, str], Series]

    @property
    def quantities(self) -> list[str]:
        """Quantities in file order."""
        seen = []
        for q, _ in self.series:
            if q not in seen:
                seen.append(q)
        return seen

    def series_of(self, quantity: str) -> list[str]:
        """Series names of a quantity."""
        return [s for q, s in self.series if q == quantity]


def _series(rows, xcol, ycol, path) -> Series:
    x = np.array([_float(path, r, xcol) for r in rows])
    y = np.array([_float(path, r, ycol) for r in rows])
    f = np.array([r.get("flag", r.get("source", "")) for r in rows], dtype=object)
    order = np.argsort(x, kind="stable")
    return Series(x[order], y[order], f[order])


def _group(rows, keys):
    out: dict[tuple, list] = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def read_transient(path: str | Path) -> TransientData:
    """A Ballin App. D file (columns ``quantity, unit, series, t_s, value, flag``)."""
    comments, header, rows = _read(path)
    if _kind_of(path, header) != "transient":
        raise CaseFileError(f"{path}: not a transient file")
    if not rows:
        raise CaseFileError(f"{path}: no data rows")
    units = {r["quantity"]: r["unit"] for r in rows}
    series = {k: _series(v, "t_s", "value", path) for k, v in _group(rows, ("quantity", "series")).items()}
    return TransientData(Path(path), comments, transient_file_number(comments), units, series)


def read_trim_sweep(path: str | Path) -> dict[str, dict[str, Any]]:
    """A Fig. B1 file: panel -> ``{"quantity", "unit", "x_quantity", "series": {name: Series}}``."""
    _, header, rows = _read(path)
    if _kind_of(path, header) != "trim":
        raise CaseFileError(f"{path}: not a trim-sweep file")
    out: dict[str, dict[str, Any]] = {}
    for (panel,), prow in _group(rows, ("panel",)).items():
        out[panel] = {"quantity": prow[0]["quantity"], "unit": prow[0]["unit"], "x_quantity": prow[0]["x_quantity"],
                      "series": {s: _series(v, "x", "y", path) for (s,), v in _group(prow, ("series",)).items()}}
    return out


def read_sideslip(path: str | Path) -> tuple[list[str], dict[tuple[float, str], dict[str, Any]]]:
    """A Kaplita sideslip file (test points or GenHel curves).

    Returns ``(comments, {(airspeed_kt, quantity): {"unit", "series": {name: Series}}})``; the test
    points are series ``aefa_test`` (``beta_open`` placeholders dropped, data README), the curves
    keep their ``series`` name.
    """
    comments, header, rows = _read(path)
    kind = _kind_of(path, header)
    if kind not in ("sideslip", "sideslip_reference"):
        raise CaseFileError(f"{path}: not a sideslip file")
    out: dict[tuple[float, str], dict[str, Any]] = {}
    for (v, q), qrows in _group(rows, ("airspeed_kt", "quantity")).items():
        entry = out.setdefault((float(v), q), {"unit": qrows[0]["unit"], "series": {}})
        if kind == "sideslip":
            keep = [r for r in qrows if "beta_open" not in r.get("flag", "").split()]
            if keep:
                entry["series"]["aefa_test"] = _series(keep, "sideslip_deg", "value", path)
        else:
            for (s,), srows in _group(qrows, ("series",)).items():
                entry["series"][s] = _series(srows, "sideslip_deg", "value", path)
    return comments, out


def _flight_conditions(comments: Sequence[str]) -> dict[float, dict[str, Any]]:
    """Kaplita header lines ``60 kt; flight 13, ...; GW 15500 lb, CG FS 352.0 in, WL 231.9 in, Hd 5500 or 5900 ft``."""
    out = {}
    for c in comments:
        m = re.match(r"\s*(\d+(?:\.\d+)?)\s*kt\s*;", c)
        if not m:
            continue
        d: dict[str, Any] = {"header": c}
        gw = re.search(r"GW\s+([\d.]+)\s*lb", c)
        fs = re.search(r"FS\s+([\d.]+)", c)
        wl = re.search(r"WL\s+([\d.]+)", c)
        hd = re.search(r"Hd\s+([\d.]+)(?:\s*or\s*([\d.]+))?\s*ft", c)
        if gw:
            d["gross_weight_lb"] = float(gw.group(1))
        if fs:
            d["cg_station_in"] = float(fs.group(1))
        if wl:
            d["cg_waterline_in"] = float(wl.group(1))
        if hd:
            vals = [float(g) for g in hd.groups() if g]
            d["density_altitude_ft"] = float(np.mean(vals))
            if len(vals) > 1:
                d["density_altitude_note"] = f"header gives {vals[0]:.0f} or {vals[1]:.0f} ft; the mean is used"
        out[float(m.group(1))] = d
    return out


# =============================================================================================
# Metrics
# =============================================================================================
def rms(err) -> float:
    """Root mean square of the finite entries of ``err`` (NaN if none)."""
    e = np.asarray(err, dtype=float)
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e ** 2))) if e.size else float("nan")


def error_metrics(err, where) -> dict[str, float]:
    """Metrics of an error sample ``err`` (model minus test) located at ``where`` (time, airspeed...).

    Returns ``rms``, ``mean_error`` (the bias), ``rms_about_mean`` (the RMS after removing the bias:
    the trend error), ``max_abs_error`` and ``max_abs_error_at`` (its location), ``n_points``; NaN
    where no point is finite.
    """
    e = np.asarray(err, dtype=float)
    w = np.asarray(where, dtype=float)
    ok = np.isfinite(e)
    if not ok.any():
        nan = float("nan")
        return {"rms": nan, "mean_error": nan, "rms_about_mean": nan, "max_abs_error": nan,
                "max_abs_error_at": nan, "n_points": 0}
    e, w = e[ok], w[ok]
    i = int(np.argmax(np.abs(e)))
    mean = float(np.mean(e))
    return {"rms": rms(e), "mean_error": mean, "rms_about_mean": rms(e - mean), "max_abs_error": float(abs(e[i])),
            "max_abs_error_at": float(w[i]), "n_points": int(e.size)}


def change_from_start(t, y, t_ref: float) -> np.ndarray:
    """``y - y(t_ref)``, ``y(t_ref)`` linearly interpolated (held before the first sample)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    return y - float(np.interp(t_ref, t, y))


def _interp(x_new, x, y) -> np.ndarray:
    """Linear interpolation, NaN outside ``[x[0], x[-1]]`` (never extrapolated)."""
    x_new = np.asarray(x_new, float)
    out = np.interp(x_new, x, y)
    out[(x_new < x[0] - 1e-9) | (x_new > x[-1] + 1e-9)] = np.nan
    return out


# =============================================================================================
# Results
# =============================================================================================
@dataclass
class CaseResult:
    """One case of a correlation run (:meth:`as_dict` is its entry of ``correlation.json``)."""

    case: str
    kind: str
    status: str = "ok"
    error: str | None = None
    conditions: dict[str, Any] = field(default_factory=dict)
    metrics: list[dict[str, Any]] = field(default_factory=list)
    path: Path | None = None
    plot: dict[str, Any] = field(default_factory=dict, repr=False)
    time_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """The case in the fixed schema of ``correlation.json`` (NaN written as null)."""
        return _clean({"case": self.case, "kind": self.kind, "status": self.status, "error": self.error,
                       "conditions": self.conditions, "metrics": self.metrics})

    def metric(self, quantity: str, metric: str = "rms") -> dict[str, Any] | None:
        """The metric entry of ``quantity`` (None if absent)."""
        for m in self.metrics:
            if m["quantity"] == quantity and m["metric"] == metric:
                return m
        return None


@dataclass
class CorrelationResult:
    """All cases of a run, with the wall time."""

    cases: list[CaseResult]
    time_s: float
    aeros: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """True if no case failed."""
        return all(c.status == "ok" for c in self.cases)

    def as_dict(self) -> dict[str, Any]:
        """``{"cases": [...]}``, the content of ``correlation.json``."""
        return {"cases": [c.as_dict() for c in self.cases]}


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _metric_rows(quantity, unit, per_model: Mapping[str, dict], refs: Mapping[str, dict], ref_main: str | None,
                 metrics: Sequence[str]) -> list[dict[str, Any]]:
    """Schema rows: one per metric name, the models' values side by side."""
    rows = []
    for name in metrics:
        u = unit if name not in ("n_points", "max_abs_error_at") else None
        rows.append({"quantity": quantity, "metric": name, "unit": u,
                     "helisym_quasi_steady": per_model.get("quasi_steady", {}).get(name),
                     "helisym_unsteady": per_model.get("unsteady", {}).get(name),
                     "reference_model": refs.get(ref_main, {}).get(name) if ref_main else None,
                     "reference_models": {k: v.get(name) for k, v in refs.items()}})
    return rows


# =============================================================================================
# Models at a case's configuration
# =============================================================================================
class _Models:
    """Models built once per (aero, configuration) during a run."""

    def __init__(self, aircraft, model_options, aeros):
        from helisym.model.aircraft import load_aircraft

        self.aircraft = aircraft if aircraft is not None else load_aircraft()
        self.options = dict(model_options or {})
        self.aeros = tuple(aeros)
        self._built: dict = {}

    def aircraft_at(self, weight_lb=None, cg_station_in=None, cg_waterline_in=None, rotor_speed=None,
                    waterline="aircraft"):
        """The aircraft at a case's weight, CG and rotor speed (tail rotor geared with it).

        The CG buttline is 0 (App. C). The CG waterline is the aircraft file's unless
        ``waterline == "data"`` (pitfall 5: Ballin's waterlines are ~16.7 in below GenHel's
        nominal WLCG and the datums are unresolved).
        """
        ac = self.aircraft
        mass = ac.mass
        fs, _, wl = mass.cg_station
        if cg_station_in is not None:
            fs = cg_station_in * INCH
        if waterline == "data" and cg_waterline_in is not None:
            wl = cg_waterline_in * INCH
        changes = {"cg_station": (fs, 0.0, wl)}
        if weight_lb is not None:
            changes["gross_weight"] = weight_lb * LBF
        ac = ac.replace(mass=dataclasses.replace(mass, **changes))
        if rotor_speed is not None and rotor_speed != ac.main_rotor.rotor_speed:
            ac = ac.at_rotor_speed(rotor_speed)
        return ac

    def model(self, ac, aero, *, fixed_stabilator=False):
        """The model of aircraft ``ac`` (built once); a fixed-stabilator model takes the incidence as
        the design parameter ``stabilator_incidence`` (offset from a zero fixed incidence)."""
        from helisym.model.assembly import build_model

        key = (aero, fixed_stabilator, ac.mass.gross_weight, tuple(ac.mass.cg_station), ac.main_rotor.rotor_speed)
        if key not in self._built:
            opts = dict(self.options, aero=aero)
            if fixed_stabilator:
                emp = ac.empennage
                ac = ac.replace(empennage=dataclasses.replace(
                    emp, stabilator=dataclasses.replace(emp.stabilator, fixed_incidence=0.0)))
                opts.update(stabilator="fixed", design=("stabilator_incidence",))
            self._built[key] = build_model(ac, **opts)
        return self._built[key]

    def system(self, model):
        """The trim equations of ``model`` (H = 2), built once."""
        from helisym.trim.trim import TrimSystem

        key = ("system", id(model))
        if key not in self._built:
            self._built[key] = TrimSystem(model, 2)
        return self._built[key]


def _stabilator_deg(model, tr) -> float:
    """Stabilator incidence at a trim [deg, TE down +]: the model's law (GenHel schedule of equivalent
    airspeed and collective %, as built into the empennage, or the fixed incidence) plus its offset."""
    from helisym.model.empennage import collective_percent, genhel_stabilator_schedule

    ac = model.aircraft
    stab = ac.empennage.stabilator
    offset = 0.0
    design = model.config.design or ()
    if "stabilator_incidence" in design:
        offset = math.degrees(float(tr.p[model.parameter_layout.index("stabilator_incidence")]))
    if (model.config.stabilator or stab.schedule) == "fixed":
        return math.degrees(stab.fixed_incidence) + offset
    rho = float(tr.p[model.parameter_layout.index("rho")])
    v_eq_kn = math.sqrt(tr.condition.airspeed ** 2 + 1e-6) * math.sqrt(rho / 1.225) / KNOT
    coll = collective_percent(ac.controls, tr.controls["theta_0"])
    return float(genhel_stabilator_schedule(v_eq_kn, coll, math.degrees(stab.incidence_min),
                                            math.degrees(stab.incidence_max))) + offset


def _power_hp(tr) -> float:
    sys_ = tr.system
    return float(sys_.main_rotor_power()(tr.x[:sys_.unknowns.size], tr.c)) / HP


def _trim_values(model, tr) -> dict[str, float]:
    """The trim quantities compared with B1 and Kaplita (percent of travel, deg, hp)."""
    pct = tr.stick_percent
    ped_in = tr.stick["delta_ped"]
    return {"lon": pct["delta_lon"], "lat": pct["delta_lat"], "col": pct["delta_col"], "ped": pct["delta_ped"],
            "ped_alt": 50.0 + 100.0 * ped_in / PEDAL_STROKE_ALT_IN,
            "theta": math.degrees(tr.attitude["theta"]), "phi": math.degrees(tr.attitude["phi"]),
            "beta": math.degrees(tr.flow_angles["beta_F"]), "stab": _stabilator_deg(model, tr),
            "power": _power_hp(tr)}


def _trim_chain(model, conditions, x0=None, system=None, **kw):
    """Trims of ``model`` along ``conditions`` (each from the previous one); None where one fails."""
    from helisym.trim.trim import TrimError, TrimSystem, trim

    system = system if system is not None else TrimSystem(model, 2)
    out, errors, prev = [], [], x0
    for c in conditions:
        start = prev if prev is not None else None
        try:
            tr = trim(model, c, harmonics=2, solver="newton", system=system, x0=start, **kw)
        except TrimError as exc:
            out.append(None)
            errors.append(f"{c.airspeed_kn:.1f} kn: {exc.status}")
            continue
        out.append(tr)
        prev = tr
    return out, errors


# =============================================================================================
# Trim case (Fig. B1)
# =============================================================================================
#: Fig. B1's printed conditions.
B1_CONDITIONS = {"gross_weight_lb": 16000.0, "cg_station_in": 351.0, "cg_waterline_in": 231.5,
                 "density_altitude_ft": 5250.0}


def _b1_runs(panels) -> np.ndarray:
    """Airspeeds [kt] of the flight-test runs: the median over the full panels of each run's x.

    Runs are the ranks of the test points in the panels that show every run (hand plotting scatters
    a run by up to ~2 kt between panels; data README)."""
    counts = {p: d["series"]["aefa_test"].x.size for p, d in panels.items() if "aefa_test" in d["series"]}
    if not counts:
        raise CaseFileError("no aefa_test points in the trim file")
    n = max(counts.values())
    full = np.array([panels[p]["series"]["aefa_test"].x for p, c in counts.items() if c == n])
    return np.median(full, axis=0)


def _match_runs(runs: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each test point's run (nearest airspeed) and whether it lies within ``RUN_MATCH_KT`` of it."""
    run_of = np.argmin(np.abs(np.asarray(runs)[None, :] - np.asarray(x)[:, None]), axis=1)
    return run_of, np.abs(np.asarray(runs)[run_of] - np.asarray(x)) <= RUN_MATCH_KT


def b1_blade_pitch(controls, path: str | Path | None = None) -> dict[str, dict[str, np.ndarray]]:
    """Fig. B1 in the seed paper's Fig. 1 quantities: blade pitch [deg] from the four stick panels.

    The stick positions (% of travel, B1 panels a-c and g) go through the aircraft's mixing
    (:func:`helisym.model.controls.stick_to_pitch`, couplings included), so each point needs all
    four sticks of one run (flight test: the run's points, matched as in the trim case) or of one
    airspeed (GenHel: the curves interpolated on a common grid, never extrapolated). Pitch and roll
    attitude (panels d, e) are copied in deg.

    Returns
    -------
    dict
        Series (``aefa_test``, ``sikorsky_genhel``, ...) -> ``{"airspeed_kn", "theta_0", "theta_1s",
        "theta_1c", "theta_t", "theta", "phi"}`` arrays (NaN where a panel lacks the point).
    """
    from helisym.model.controls import stick_to_pitch

    panels = read_trim_sweep(path if path is not None else DATA_DIR / "ballin_b1.csv")
    by_q = {d["quantity"]: d for d in panels.values()}
    sticks = ("collective", "longitudinal_cyclic", "lateral_cyclic", "pedal")
    if any(q not in by_q for q in sticks):
        raise CaseFileError("the trim file lacks one of the four stick panels")
    travel = np.asarray(controls.stick_travel, dtype=float)
    runs = _b1_runs(panels)
    out = {}
    for series in sorted({s for q in sticks for s in by_q[q]["series"]}):
        if series.startswith("ames_genhel_"):
            continue
        if series == "aefa_test":
            v = runs

            def at(q, vv=v):
                ser = by_q[q]["series"].get("aefa_test")
                y = np.full(vv.size, np.nan)
                if ser is not None:
                    run_of, near = _match_runs(vv, ser.x)
                    y[run_of[near]] = ser.y[near]
                return y
        else:
            if any(series not in by_q[q]["series"] for q in sticks):
                continue
            lo = max(by_q[q]["series"][series].x.min() for q in sticks)
            hi = min(by_q[q]["series"][series].x.max() for q in sticks)
            v = np.linspace(lo, hi, 60)

            def at(q, vv=v, s=series):
                ser = by_q[q]["series"].get(s)
                return np.full(vv.size, np.nan) if ser is None else _interp(vv, ser.x, ser.y)
        pct = np.vstack([at(q) for q in sticks])                      # (4, n) col, lon, lat, ped
        delta = (pct - 50.0) / 100.0 * travel[:, None]
        theta = np.degrees(np.column_stack([stick_to_pitch(controls, delta[:, i]) for i in range(v.size)]))
        out[series] = {"airspeed_kn": np.asarray(v, dtype=float), "theta_0": theta[0], "theta_1s": theta[1],
                       "theta_1c": theta[2], "theta_t": theta[3],
                       "theta": at("pitch_attitude"), "phi": at("roll_angle")}
    return out


def _run_trim_case(path, models: _Models, aeros, waterline, speeds=None) -> CaseResult:
    panels = read_trim_sweep(path)
    runs = _b1_runs(panels)
    cond = dict(B1_CONDITIONS)
    if speeds is not None:                      # a subset of the runs (tests)
        runs = np.array([runs[int(np.argmin(np.abs(runs - s)))] for s in speeds])
    res = CaseResult(Path(path).stem, "trim", path=Path(path))
    from helisym.trim.condition import FlightCondition

    ac = models.aircraft_at(cond["gross_weight_lb"], cond["cg_station_in"], cond["cg_waterline_in"],
                            waterline=waterline)
    conds = [FlightCondition.from_knots(float(v), altitude_ft=cond["density_altitude_ft"]) for v in runs]
    values: dict[str, list] = {}
    notes = []
    qs = None
    for aero in aeros:
        m = models.model(ac, aero)
        if aero == "unsteady" and qs is not None:     # each unsteady trim from the quasi-steady one
            trs, errs = [], []
            for c, x0 in zip(conds, qs):
                t, e = _trim_chain(m, [c], x0=x0, system=models.system(m))
                trs += t
                errs += e
        else:
            trs, errs = _trim_chain(m, conds, system=models.system(m))
        if aero == "quasi_steady":
            qs = trs
        notes += [f"{aero} trim failed at {e}" for e in errs]
        values[aero] = [None if t is None else _trim_values(m, t) for t in trs]
    res.conditions = {**cond, "waterline_used_in": ac.mass.cg_station[2] / INCH, "waterline": waterline,
                      "run_true_airspeeds_kt": [float(v) for v in runs], "lateral_trim": "paper rule: zero "
                      "sideslip below 50 kn, zero roll at and above", "stabilator": "model's GenHel schedule "
                      "(equivalent airspeed from the density)", "pedal_travel_in": models.aircraft.controls.stick_travel[3] / INCH,
                      "notes": notes}
    plot = {"runs": runs, "panels": {}, "model": values}
    for pid, d in sorted(panels.items()):
        q = d["quantity"]
        key = _TRIM_OF.get(q)
        test = d["series"].get("aefa_test")
        if test is None:
            continue
        plot["panels"][pid] = d
        if key is None:
            notes.append(f"panel {pid} ({q}): not modelled, not compared")
            continue
        run_of, near = _match_runs(runs, test.x)
        run_of, ty = run_of[near], test.y[near]
        v_run = runs[run_of]
        variants = [(q, key, d["unit"])]
        if key == "ped":
            variants.append((f"{q} (% of {PEDAL_STROKE_ALT_IN} in stroke)", "ped_alt", d["unit"]))
        for qname, k, unit in variants:
            per_model = {}
            for aero in aeros:
                mv = np.array([np.nan if values[aero][i] is None else values[aero][i][k] for i in run_of])
                per_model[aero] = _trim_errors(mv - ty, v_run)
            refs = {}
            for s, ser in d["series"].items():
                if s == "aefa_test":
                    continue
                refs[s] = _trim_errors(_interp(v_run, ser.x, ser.y) - ty, v_run)
            ref_main = "ames_genhel" if "ames_genhel" in refs else ("sikorsky_genhel" if "sikorsky_genhel" in refs
                                                                     else next(iter(refs), None))
            res.metrics += _metric_rows(qname, _unit(unit), per_model, refs, ref_main,
                                        ("rms", "rms_40_150kt", "mean_error", "rms_about_mean", "max_abs_error",
                                         "max_abs_error_at", "n_points"))
    res.plot = plot
    return res


def _trim_errors(err, v) -> dict[str, float]:
    m = error_metrics(err, v)
    sel = (np.asarray(v) >= LOW_SPEED_KT) & (np.asarray(v) <= 150.0)
    m["rms_40_150kt"] = rms(np.asarray(err)[sel])
    return m


def _unit(u: str) -> str:
    return u.split("(")[0].strip() or u


# =============================================================================================
# Sideslip case (Kaplita)
# =============================================================================================
def _find_companion(path: Path, kind: str, shipped: Path) -> Path | None:
    for folder in (path.parent, path.parent.parent):
        for f in sorted(folder.glob("*.csv")):
            try:
                if f != path and file_kind(f) == kind:
                    return f
            except CaseFileError:
                continue
    return shipped if shipped.exists() else None


def _run_sideslip_case(path, models: _Models, aeros, waterline, speeds=None) -> CaseResult:
    """Kaplita's steady-heading sideslips: per airspeed, trims at fixed sideslip for each model,
    compared as changes from zero sideslip with the test and GenHel."""
    comments, test = read_sideslip(path)
    ref_path = _find_companion(Path(path), "sideslip_reference", DATA_DIR / "kaplita_sideslip_genhel.csv")
    ref = read_sideslip(ref_path)[1] if ref_path else {}
    flights = _flight_conditions(comments)
    res = CaseResult(Path(path).stem, "sideslip", path=Path(path))
    airspeeds = sorted({v for v, _ in test})
    if speeds is not None:
        airspeeds = [v for v in airspeeds if v in speeds]
    notes = ["trends: every series as its change from its zero-sideslip value (test points: linear "
             "interpolation at 0 deg; beta_open placeholders left out)",
             "airspeeds taken as equivalent (indicated) and converted to true airspeed at each flight's "
             "density altitude", "stabilator: the model's GenHel schedule (Kaplita's GenHel: fixed at its "
             "zero-sideslip value)"]
    res.conditions = {"flights": {}, "reference_file": str(ref_path) if ref_path else None, "notes": notes,
                      "waterline": waterline}
    plot = {"speeds": {}}
    for v in airspeeds:
        fc = flights.get(v, {})
        hd = fc.get("density_altitude_ft", B1_CONDITIONS["density_altitude_ft"])
        tas = eas_to_tas(v, hd)
        ac = models.aircraft_at(fc.get("gross_weight_lb"), fc.get("cg_station_in"), fc.get("cg_waterline_in"),
                                waterline=waterline)
        betas_all = np.concatenate([test[(vv, q)]["series"]["aefa_test"].x for (vv, q) in test if vv == v
                                    and "aefa_test" in test[(vv, q)]["series"]])
        lo, hi = math.floor(min(betas_all.min(), 0.0)), math.ceil(max(betas_all.max(), 0.0))
        grid = np.unique(np.concatenate([np.arange(0.0, hi + 4.0, 4.0), -np.arange(0.0, -lo + 4.0, 4.0)]))
        grid = grid[(grid >= lo - 4.0) & (grid <= hi + 4.0)]
        order = np.concatenate([grid[grid >= 0], grid[grid < 0][::-1]])     # from 0 outwards, both ways
        res.conditions["flights"][f"{v:g}"] = {**fc, "true_airspeed_kt": tas, "sideslip_grid_deg": grid.tolist()}
        vals = _sideslip_trims(models, ac, aeros, tas, hd, order, v, notes)
        plot["speeds"][v] = {"model": vals, "test": {}, "ref": {}}
        res.metrics += _sideslip_metrics(v, test, ref, vals, aeros, plot["speeds"][v])
    res.plot = plot
    return res


def _sideslip_trims(models: _Models, ac, aeros, tas: float, hd: float, order, v: float, notes: list) -> dict:
    """``{aero: {beta [deg]: trim values}}``: trims at fixed sideslip, the lateral freedom released,
    marched from zero sideslip outwards both ways (the unsteady model started from the quasi-steady
    trim at the same sideslip); failures noted."""
    from helisym.trim.condition import FlightCondition

    vals, qs_trims = {}, {}
    for aero in aeros:
        m = models.model(ac, aero)
        got = {}
        base = prev = None
        prev_b = 0.0
        for b in order:
            c = FlightCondition.from_knots(tas, altitude_ft=hd)
            x0 = base if (b < 0 and prev is not None and prev_b >= 0) else prev
            if aero == "unsteady" and b in qs_trims:
                x0 = qs_trims[b]
            trs, errs = _trim_chain(m, [c], x0=x0, system=models.system(m), free=("lateral",),
                                    fixed={"beta_F": math.radians(b)})
            prev_b = b
            if trs[0] is not None:
                got[b] = _trim_values(m, trs[0])
                prev = trs[0]
                if b == 0.0:
                    base = trs[0]
                if aero == "quasi_steady":
                    qs_trims[b] = trs[0]
            else:
                notes.append(f"{aero} {v:g} kt: trim failed at beta {b:+.0f} deg ({errs[0]})")
        vals[aero] = got
    return vals


def _sideslip_metrics(v: float, test: dict, ref: dict, vals: dict, aeros, plot: dict) -> list:
    """Error metrics at airspeed ``v`` of every trim quantity's change from zero sideslip, for each
    model and the GenHel reference; the compared curves put in ``plot``."""
    rows = []
    for (vv, q), d in sorted(test.items()):
        if vv != v or "aefa_test" not in d["series"]:
            continue
        key = _TRIM_OF.get(q)
        ts = d["series"]["aefa_test"]
        t0 = float(np.interp(0.0, ts.x, ts.y))
        dtest = ts.y - t0
        plot["test"][q] = (ts.x, dtest)
        if key is None:
            continue
        per_model = {}
        for aero in aeros:
            got = vals[aero]
            if 0.0 not in got:
                per_model[aero] = error_metrics(np.full(ts.x.size, np.nan), ts.x)
                continue
            bs = np.array(sorted(got))
            ys = np.array([got[b][key] for b in bs]) - got[0.0][key]
            per_model[aero] = error_metrics(_interp(ts.x, bs, ys) - dtest, ts.x)
        refs = {}
        for s, rs in ref.get((v, q), {}).get("series", {}).items():
            if rs.x[0] <= 0.0 <= rs.x[-1]:
                dref = _interp(ts.x, rs.x, rs.y - float(np.interp(0.0, rs.x, rs.y)))
                refs[s] = error_metrics(dref - dtest, ts.x)
                plot["ref"][q] = (rs.x, rs.y - float(np.interp(0.0, rs.x, rs.y)))
        rows += _metric_rows(f"{q} at {v:g} kt", _unit(d["unit"]), per_model, refs, next(iter(refs), None),
                             ("rms", "max_abs_error", "max_abs_error_at", "n_points"))
    return rows


# =============================================================================================
# Transient case (App. D)
# =============================================================================================
def _find_conditions(path: Path, number: str) -> TestConditions:
    for folder in (path.parent, path.parent.parent, DATA_DIR):
        for f in sorted(folder.glob("*.csv")):
            try:
                if file_kind(f) != "conditions":
                    continue
                table = read_table_c1(f)
            except CaseFileError:
                continue
            if number in table:
                return table[number]
    raise CaseFileError(f"{path}: test file {number} is in no table of test conditions (Table C1) beside it "
                        "or shipped")


def _stick_history(data: TransientData):
    """The flight-test control traces as stick increments from their first sample [m]."""
    from helisym.analysis.inputs import InputHistory

    traces = {}
    for q, ch in _STICK_OF.items():
        s = data.series.get((q, "aefa_test"))
        if s is not None:
            traces[ch] = s
    if not traces:
        raise CaseFileError(f"{data.path}: no aefa_test control trace")
    t = np.unique(np.concatenate([s.x for s in traces.values()]))
    vals = np.zeros((t.size, 4))
    for ch, s in traces.items():
        unit = data.units.get(next(q for q, c in _STICK_OF.items() if c == ch), "in")
        if unit.strip() != "in":
            raise CaseFileError(f"{data.path}: control unit {unit!r}; expected in")
        vals[:, _STICK_ORDER.index(ch)] = (np.interp(t, s.x, s.y) - s.y[0]) * INCH
    hist = InputHistory("stick", t, vals, f"flight test {data.path.name}")
    return hist.simplified(INPUT_TOLERANCE_IN * INCH), sorted(traces)


def _sensor_accel(model, resp, p) -> np.ndarray:
    """Body-z specific force at the CG accelerometer [m/s^2] (reads -g in level 1-g flight)."""
    import casadi as ca

    from helisym.model.atmosphere import G0

    names = resp.state_names
    idx = {n: names.index(n) for n in ("u", "v", "w", "p", "q", "r", "phi", "theta")}
    n = resp.t.size
    yd = np.asarray(model.f_p.map(n, "serial")(resp.y.T, resp.u.T, ca.DM(resp.t.reshape(1, -1)),
                                               ca.repmat(ca.DM(p), 1, n)))
    y = resp.y
    u, v, w = (y[:, idx[k]] for k in "uvw")
    pp, q, r = (y[:, idx[k]] for k in "pqr")
    phi, th = y[:, idx["phi"]], y[:, idx["theta"]]
    ud, vd, wd = (yd[idx[k], :] for k in "uvw")
    pd, qd, rd = (yd[idx[k], :] for k in "pqr")
    # CG acceleration in body axes minus gravity, z component (z down)
    fz = wd + pp * v - q * u - G0 * np.cos(phi) * np.cos(th)
    rx, ry, rz = model.aircraft.body_position(np.array(ACCELEROMETER_STATION_IN) * INCH)
    # + (omega_dot x r + omega x (omega x r))_z
    fz += pd * ry - qd * rx + pp * (r * rx - pp * rz) - q * (q * rz - r * ry)
    return fz


#: Output spacing [s] of a transient with the sensor filter on: 8 points per 0.025 s test sample
#: (the 30 Hz filter's tau is 5.3 ms; the 0.025 s comparison points are on this grid).
_FILTER_DT = 0.025 / 8


def _run_transient_case(path, models: _Models, aeros, waterline, t_final=None, control_path="none") -> CaseResult:
    """One App. D transient: each model trimmed at the case's conditions (stabilator at its trim
    schedule value), flown with the flight-test control increments, compared as changes from
    t = 0 with the test and with each GenHel series."""
    from helisym.analysis.control_path import control_path_parts
    from helisym.trim.condition import FlightCondition

    data = read_transient(path)
    res = CaseResult(Path(path).stem, "transient", path=Path(path))
    if data.file_number is None:
        raise CaseFileError(f"{path}: the header names no test file ('File NNN')")
    tc = _find_conditions(Path(path), data.file_number)
    hist, channels = _stick_history(data)
    t_end = max(float(s.x[-1]) for s in data.series.values())
    if t_final is not None:
        t_end = min(t_end, t_final)
    use_servo, use_filter = control_path_parts(control_path)
    t_out = np.round(np.arange(0.0, t_end + 1e-9, _FILTER_DT if use_filter else 0.025), 6)
    ac = models.aircraft_at(tc.gross_weight_lb, tc.cg_station_in, tc.cg_waterline_in, tc.rotor_speed_rad_s,
                            waterline=waterline)
    cond = FlightCondition.from_knots(tc.true_airspeed_kt, altitude_ft=tc.density_altitude_ft)
    notes = _transient_notes(control_path, use_servo, use_filter)
    res.conditions = {**tc.as_dict(), "header": data.comments[0] if data.comments else "",
                      "waterline_used_in": ac.mass.cg_station[2] / INCH, "waterline": waterline,
                      "controls_flown": channels, "t_final_s": t_end, "notes": notes,
                      "control_path": control_path,
                      "control_path_detail": _control_path_detail(use_servo, use_filter)}
    responses, trims = {}, {}
    x0 = None
    for aero in aeros:
        m = models.model(ac, aero, fixed_stabilator=True)
        tr, i_s = _trim_with_stabilator(models, m, ac, cond, tc, x0, aero, notes)
        if tr is None:
            continue
        x0 = tr if aero == "quasi_steady" else x0
        trims[aero] = {"stick_in": tr.stick, "stick_percent": tr.stick_percent,
                       "pitch_deg": math.degrees(tr.attitude["theta"]), "roll_deg": math.degrees(tr.attitude["phi"]),
                       "stabilator_deg": i_s}
        t0 = time.perf_counter()
        run = _fly(m, tr, hist, t_out, data.quantities, use_servo, use_filter, aero, notes)
        trims[aero]["simulation_s"] = time.perf_counter() - t0
        if run is not None:
            responses[aero] = run
    res.conditions["trims"] = trims
    res.metrics += _transient_metrics(data, responses, t_end, notes)
    res.plot = {"data": data, "models": responses, "hist": hist}
    return res


def _transient_notes(control_path: str, use_servo: bool, use_filter: bool) -> list[str]:
    """The report's notes on how a transient is run and compared."""
    from helisym.analysis.control_path import PRIMARY_SERVO, SENSOR_FILTER_HZ

    notes = ["points flagged 'merged' (test line drawn on the GenHel line) are left out of every metric",
             "stabilator fixed at the model's trim value of its GenHel schedule (App. C)",
             "control inputs: flight-test traces as increments from their first sample, on the model's own "
             "trim stick positions (pedal bias and low-speed collective offsets do not enter)"]
    if control_path != "none":
        notes.append(f"control path '{control_path}': "
                     + "; ".join(x for x in ((f"primary servos {PRIMARY_SERVO.describe()} between the mixer and the "
                                              "rotor's blade pitch") if use_servo else "",
                                             (f"model responses through a first-order {SENSOR_FILTER_HZ:g} Hz filter "
                                              "(the test data's) before comparison") if use_filter else "") if x))
    return notes


def _control_path_detail(use_servo: bool, use_filter: bool) -> dict:
    from helisym.analysis.control_path import PRIMARY_SERVO, SENSOR_FILTER_HZ

    return {"servo": PRIMARY_SERVO.describe() if use_servo else None,
            "sensor_filter": (f"first order, break {SENSOR_FILTER_HZ:g} Hz, on every compared model "
                              "response" if use_filter else None)}


def _trim_with_stabilator(models: _Models, m, ac, cond, tc, x0, aero: str, notes: list):
    """The trim with the stabilator fixed at the fixed point of its GenHel schedule at the trim
    collective, and that incidence [deg]; ``(None, None)`` (and a note) if there is no trim."""
    from helisym.trim.trim import TrimError, trim

    tas = tc.true_airspeed_kt
    i_s = _schedule_deg(ac, tas, tc.density_altitude_ft, 50.0)
    tr = None
    try:
        for _ in range(6):
            tr = trim(m, cond, harmonics=2, solver="newton", x0=tr if tr is not None else x0,
                      system=models.system(m), design={"stabilator_incidence": math.radians(i_s)})
            coll = _coll_pct(ac, tr)
            i_new = _schedule_deg(ac, tas, tc.density_altitude_ft, coll)
            if abs(i_new - i_s) < 0.01:
                break
            i_s = i_new
    except TrimError as exc:
        notes.append(f"{aero}: no trim ({exc.status}); not simulated")
        return None, None
    return tr, i_s


def _fly(m, tr, hist, t_out, quantities, use_servo: bool, use_filter: bool, aero: str, notes: list):
    """The model's response to the control history from its trim: ``(t, {quantity: values},
    failure or None)``, or None when the integration failed at once (a note either way)."""
    from helisym.analysis.control_path import sensor_filter, simulate_with_servos
    from helisym.analysis.response import SimulationError, simulate

    try:
        if use_servo:
            r = simulate_with_servos(m, tr, hist, float(t_out[-1]), t_out=t_out, outputs=False, progress=False,
                                     core=True)
        else:
            r = simulate(m, tr, hist, float(t_out[-1]), t_out=t_out, outputs=False, progress=False)
        failed = None
    except SimulationError as exc:
        r, failed = exc.partial, str(exc).split("\n")[0]
        notes.append(f"{aero}: the integration failed ({failed}); compared up to t = "
                     f"{r.t[-1] if r is not None else 0:.2f} s, the metrics are null")
    if r is None:
        return None
    out = {}
    for q in quantities:
        if q not in _RESPONSE_OF:
            continue
        st, k = _RESPONSE_OF[q]
        out[q] = (_sensor_accel(m, r, tr.p) if st == "a_z_sensor" else r.state(st)) * k
        if use_filter:
            out[q] = sensor_filter(r.t, out[q])
    return np.asarray(r.t), out, failed


def _transient_metrics(data, responses: dict, t_end: float, notes: list) -> list:
    """Error metrics of every compared quantity (changes from t = 0; merged points left out), for
    each model and each GenHel series of the file."""
    rows = []
    for q in data.quantities:
        if q in _STICK_OF:
            continue
        test = data.series.get((q, "aefa_test"))
        if test is None:
            continue
        if q not in _RESPONSE_OF:
            notes.append(f"{q}: not a model output, not compared")
            continue
        keep = test.keep() & (test.x <= t_end + 1e-9)
        t_ref = float(test.x[0])
        dtest = change_from_start(test.x, test.y, t_ref)
        tk = test.x[keep]
        per_model = {}
        for aero, (t, out, failed) in responses.items():
            dm = change_from_start(t, out[q], t_ref)
            e = _interp(tk, t, dm) - dtest[keep]
            if failed is not None:
                e = np.full(tk.size, np.nan)
            per_model[aero] = error_metrics(e, tk)
        refs = {}
        for s in data.series_of(q):
            if s == "aefa_test" or s.endswith("_upper") or s.endswith("_lower"):
                continue
            ser = data.series[(q, s)]
            refs[s] = error_metrics(_interp(tk, ser.x, change_from_start(ser.x, ser.y, t_ref)) - dtest[keep], tk)
        n_merged = int((~test.keep()).sum())
        if n_merged:
            notes.append(f"{q}: {n_merged} of {test.x.size} test points flagged merged, left out")
        ref_main = "ames_genhel" if "ames_genhel" in refs else next(iter(refs), None)
        rows += _metric_rows(q, data.units.get(q, ""), per_model, refs, ref_main,
                             ("rms", "max_abs_error", "max_abs_error_at", "n_points"))
    return rows


def _schedule_deg(ac, tas_kt, hd_ft, coll_pct) -> float:
    from helisym.model.atmosphere import RHO0, isa
    from helisym.model.empennage import genhel_stabilator_schedule

    stab = ac.empennage.stabilator
    if stab.schedule == "fixed":
        return math.degrees(stab.fixed_incidence)
    v_eq = tas_kt * math.sqrt(float(isa(hd_ft * FT).density) / RHO0)
    return float(genhel_stabilator_schedule(v_eq, coll_pct, math.degrees(stab.incidence_min),
                                            math.degrees(stab.incidence_max)))


def _coll_pct(ac, tr) -> float:
    from helisym.model.empennage import collective_percent

    return float(collective_percent(ac.controls, tr.controls["theta_0"]))


# =============================================================================================
# The run
# =============================================================================================
def shipped_cases() -> list[Path]:
    """The shipped case files (trim, sideslip, transients), in report order."""
    return _expand([DATA_DIR])


def _expand(paths: Iterable[str | Path]) -> list[Path]:
    """Files of ``paths`` (folders searched recursively for ``*.csv``; companion tables dropped)."""
    out: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            files = sorted(p.rglob("*.csv"), key=lambda f: (len(f.relative_to(p).parts), _natural(f.name)))
            for f in files:
                try:
                    if file_kind(f) in ("conditions", "sideslip_reference"):
                        continue
                except CaseFileError:
                    pass
                out.append(f)
        else:
            out.append(p)
    return out


def _natural(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


#: Relative cost of a case by kind: the order in which a pool starts them (longest first).
_KIND_COST = {"transient": 3, "sideslip": 2, "trim": 1}
_WORKER_MODELS: dict = {}


def _run_case(f: Path, name: str, models: "_Models", aeros, *, waterline, trim_speeds_kt, sideslip_speeds_kt,
              t_final, control_path) -> CaseResult:
    """One case file: its result, or a case with status ``'error'`` naming why."""
    t0 = time.perf_counter()
    try:
        kind = file_kind(f)
        if kind == "trim":
            r = _run_trim_case(f, models, aeros, waterline, trim_speeds_kt)
        elif kind == "sideslip":
            r = _run_sideslip_case(f, models, aeros, waterline, sideslip_speeds_kt)
        elif kind == "transient":
            r = _run_transient_case(f, models, aeros, waterline, t_final, control_path)
        else:
            raise CaseFileError(f"{f}: a companion table ({kind}), not a case; pass the folder holding it "
                                "with its cases")
    except (CaseFileError, ValueError) as exc:
        r = CaseResult(name, _guess_kind(f), status="error", error=" ".join(str(exc).split()), path=f)
    r.case = name
    r.time_s = time.perf_counter() - t0
    r.conditions["run_time_s"] = r.time_s
    r.conditions.setdefault("control_path", control_path)
    return r


def _report(r: CaseResult, progress: bool) -> CaseResult:
    if progress:
        print(f"correlate: {r.case} ({r.kind}) {r.status} in {r.time_s:.1f} s", flush=True)
    return r


def _init_case_worker(aircraft, model_options, aeros, parent: int) -> None:
    """Pool initializer: the worker's models, and death with the parent process."""
    import os

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from helisym.analysis.sweep import die_with_parent

    die_with_parent(parent)
    _WORKER_MODELS["models"] = _Models(aircraft, model_options, aeros)
    _WORKER_MODELS["aeros"] = tuple(aeros)


def _run_case_in_worker(f: Path, name: str, job: dict) -> CaseResult:
    return _run_case(f, name, _WORKER_MODELS["models"], _WORKER_MODELS["aeros"], **job)


def correlate(cases: Sequence[str | Path] | None = None, *, aero: Sequence[str] = AEROS, aircraft=None,
              model_options: Mapping[str, Any] | None = None, waterline: str = "aircraft",
              trim_speeds_kt: Sequence[float] | None = None, sideslip_speeds_kt: Sequence[float] | None = None,
              t_final: float | None = None, progress: bool = False, control_path: str = "none",
              workers: int = 1) -> CorrelationResult:
    """Correlate helisym with flight test: run every case and compute its metrics.

    Parameters
    ----------
    cases : sequence of path, optional
        Case files or folders (searched recursively; Table C1 and Kaplita's GenHel curves found in
        them are used as companion tables, not cases). Default: every shipped case
        (:func:`shipped_cases`).
    aero : sequence of {'quasi_steady', 'unsteady'}
        helisym models compared.
    aircraft : Aircraft, optional
        Default: the embedded UH-60A; changed only to each case's weight, CG and rotor speed.
    model_options : dict, optional
        :func:`helisym.build_model` options (e.g. a small ``n_modes`` for a quick look); default the
        paper's configuration.
    waterline : {'aircraft', 'data'}
        CG waterline: the aircraft file's (default; pitfall 5, the datums are unresolved) or the
        case's in the aircraft's datum.
    trim_speeds_kt, sideslip_speeds_kt : sequence of float, optional
        Only the B1 runs nearest these airspeeds / the Kaplita airspeeds listed (quick runs).
    t_final : float, optional
        Cut transients at this time [s] (quick runs only; the default compares the whole record).
    progress : bool
        Print one line per case.
    control_path : {'none', 'servo', 'filter', 'servo+filter'}
        Front end of the transients (:mod:`helisym.analysis.control_path`): ``'none'`` (default,
        the paper's model: the mixer's blade pitch straight to the rotor; the outputs are those of
        earlier runs), ``'servo'`` (GenHel's primary servos between the mixer and the rotor),
        ``'filter'`` (the test data's first-order 30 Hz filter on the model's compared responses)
        or both. Trims and sideslips are static and unaffected (unit static gains). Recorded in
        every case's ``conditions["control_path"]``.
    workers : int
        Cases run in parallel in this many processes (``spawn``; each builds its models once, from
        the on-disk cache when it can, and dies with this process). 1 (default): one after the
        other in this process. The results are the same either way.

    Returns
    -------
    CorrelationResult
        Cases in order; a file of no known kind or one that cannot be read is a case with status
        ``'error'`` and a one-line ``error``.
    """
    aeros = tuple(aero)
    bad = [a for a in aeros if a not in AEROS]
    if bad or not aeros:
        raise ValueError(f"aero: got {list(aero)}; expected a non-empty subset of {list(AEROS)}")
    if waterline not in ("aircraft", "data"):
        raise ValueError(f"waterline: got {waterline!r}; expected 'aircraft' or 'data'")
    from helisym.analysis.control_path import control_path_parts

    control_path_parts(control_path)                     # ValueError for an unknown setting
    files = _expand(cases) if cases else shipped_cases()
    if not (isinstance(workers, int) and 1 <= workers <= 64):
        raise ValueError(f"workers: got {workers!r}; expected an integer from 1 to 64")
    t_start = time.perf_counter()
    names: list[str] = []
    for f in files:                                    # unique case names, in file order
        name, k = f.stem, 2
        while name in names:
            name, k = f"{f.stem}_{k}", k + 1
        names.append(name)
    job = dict(waterline=waterline, trim_speeds_kt=trim_speeds_kt, sideslip_speeds_kt=sideslip_speeds_kt,
               t_final=t_final, control_path=control_path)
    out: list[CaseResult] = []
    if workers == 1 or len(files) < 2:
        models = _Models(aircraft, model_options, aeros)
        for f, name in zip(files, names):
            out.append(_report(_run_case(f, name, models, aeros, **job), progress))
    else:
        import multiprocessing as mp
        import os
        from concurrent.futures import ProcessPoolExecutor

        # one case per task, the slowest kinds first; each worker builds its models once (on-disk
        # cache) and dies with this process (helisym.analysis.sweep.die_with_parent)
        order = sorted(range(len(files)), key=lambda i: _KIND_COST.get(_guess_kind(files[i]), 0), reverse=True)
        results: dict[int, CaseResult] = {}
        with ProcessPoolExecutor(max_workers=min(workers, len(files)), mp_context=mp.get_context("spawn"),
                                 initializer=_init_case_worker,
                                 initargs=(aircraft, model_options, aeros, os.getpid())) as ex:
            futures = {ex.submit(_run_case_in_worker, files[i], names[i], job): i for i in order}
            from concurrent.futures import as_completed

            for fut in as_completed(futures):
                results[futures[fut]] = _report(fut.result(), progress)
        out = [results[i] for i in range(len(files))]
    return CorrelationResult(out, time.perf_counter() - t_start, aeros)


def _guess_kind(f) -> str:
    try:
        k = file_kind(f)
    except CaseFileError:
        return None
    return k if k in KINDS else None


# =============================================================================================
# Output
# =============================================================================================
_LABELS = {"quasi_steady": "helisym QS", "unsteady": "helisym US"}
_COLORS = {"aefa_test": "k", "sikorsky_genhel": "tab:green", "ames_genhel": "tab:green",
           "genhel_existing": "tab:green", "quasi_steady": "tab:blue", "unsteady": "tab:red"}


def output_names(result: CorrelationResult) -> list[str]:
    """Files :func:`write_outputs` writes for ``result``."""
    return ["correlation.json", "correlation.md"] + [f"correlation_{c.case}.png" for c in result.cases
                                                     if c.status == "ok"]


def planned_names(cases: Sequence[str | Path] | None = None) -> list[str]:
    """Files a run of ``cases`` may write (checked free before any work)."""
    files = _expand(cases) if cases else shipped_cases()
    return ["correlation.json", "correlation.md"] + [f"correlation_{f.stem}.png" for f in files]


def write_outputs(result: CorrelationResult, od, *, title: str = "Correlation with UH-60A flight test",
                  level: int = 1) -> list[str]:
    """Write ``correlation.json``, ``correlation.md`` and the figures through ``od`` (an
    :class:`helisym.io.OutputDir`); returns the markdown lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    od.json("correlation.json", result.as_dict())
    figs = {}
    for c in result.cases:
        if c.status != "ok":
            continue
        fig = plot_case(c, result.aeros)
        if fig is not None:
            name = f"correlation_{c.case}.png"
            od.figure(name, fig, dpi=110)
            plt.close(fig)
            figs[c.case] = name
    lines = markdown(result, figs, title=title, level=level)
    od.text("correlation.md", "\n".join(lines) + "\n")
    return lines


def _fmt(v, nd=2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "--"
    if isinstance(v, int):
        return str(v)
    return f"{v:.{nd}f}"


def summary_counts(result: CorrelationResult, metric_names=("rms", "rms_40_150kt")) -> dict[str, dict[str, int]]:
    """In how many quantities each helisym model's error is smaller than the reference GenHel's.

    Per case kind: trims and transients on ``rms`` (trims on ``rms_40_150kt``, the issue's target
    range, when present), sideslip trends on ``rms``. Returns ``{aero: {"closer": n, "compared": m}}``.
    """
    out = {a: {"closer": 0, "compared": 0} for a in result.aeros}
    for c in result.cases:
        if c.status != "ok":
            continue
        want = "rms_40_150kt" if c.kind == "trim" else "rms"
        for m in c.metrics:
            if m["metric"] != want:
                continue
            ref = m["reference_model"]
            for a in result.aeros:
                v = m[f"helisym_{a}"]
                if v is None or ref is None or not (math.isfinite(v) and math.isfinite(ref)):
                    continue
                out[a]["compared"] += 1
                out[a]["closer"] += int(v < ref)
    return out


def markdown(result: CorrelationResult, figs: Mapping[str, str] | None = None, *, title: str, level: int = 1):
    """The report: a summary, then one table per case."""
    h = "#" * level
    figs = figs or {}
    lines = [f"{h} {title}", ""]
    counts = summary_counts(result)
    lines += [f"{len(result.cases)} cases, {sum(c.status == 'ok' for c in result.cases)} ok, "
              f"{result.time_s:.1f} s. Errors are model minus flight test; transients compare every "
              "quantity as its change from the start of the record, sideslips as the change from zero "
              "sideslip; points flagged `merged` (test line drawn on the GenHel line) are left out of "
              "every metric, for every model. `reference` is the file's GenHel (Ames where the file "
              "has it, else Sikorsky).", "",
              "**Summary**: quantities in which a helisym model's RMS error is smaller than GenHel's "
              "(trims: runs from 40 to 150 kt; transients and sideslips: whole records):", ""]
    for a, d in counts.items():
        lines.append(f"- {_LABELS[a]}: closer to the flight test than GenHel in {d['closer']} of "
                     f"{d['compared']} quantities")
    lines.append("")
    for c in result.cases:
        lines += [f"{h}# {c.case} ({c.kind})", ""]
        if c.status != "ok":
            lines += [f"**error**: {c.error}", ""]
            continue
        cond = c.conditions
        if c.kind == "transient":
            lines.append(f"File {cond['file']} (Fig. {cond['figure']}): {cond['gross_weight_lb']:.0f} lb, CG FS "
                         f"{cond['cg_station_in']:.1f} in, density altitude {cond['density_altitude_ft']:.0f} ft, "
                         f"{cond['equivalent_airspeed_kt']:.1f} kt EAS = {cond['true_airspeed_kt']:.1f} kt TAS, "
                         f"rotor {cond['rotor_speed_rad_s']:.2f} rad/s. {cond.get('header', '')}")
        elif c.kind == "trim":
            lines.append(f"Fig. B1 conditions: {cond['gross_weight_lb']:.0f} lb, CG FS {cond['cg_station_in']:.1f} "
                         f"in, {cond['density_altitude_ft']:.0f} ft density altitude; runs at "
                         + ", ".join(f"{v:.1f}" for v in cond["run_true_airspeeds_kt"]) + " kt TAS.")
        lines.append("")
        if c.case in figs:
            lines += [f"![{c.case}]({figs[c.case]})", ""]
        main = ("rms", "rms_40_150kt", "mean_error", "max_abs_error", "max_abs_error_at")
        refs = sorted({k for m in c.metrics for k in m["reference_models"]})
        lines.append("| quantity | metric | unit | helisym QS | helisym US | reference | "
                     + " | ".join(refs) + " |")
        lines.append("|---|---|---|---|---|---|" + "---|" * len(refs))
        for m in c.metrics:
            if m["metric"] not in main:
                continue
            lines.append(f"| {m['quantity']} | {m['metric']} | {m['unit'] or ''} | {_fmt(m['helisym_quasi_steady'])} "
                         f"| {_fmt(m['helisym_unsteady'])} | {_fmt(m['reference_model'])} | "
                         + " | ".join(_fmt(m["reference_models"].get(r)) for r in refs) + " |")
        lines.append("")
        for n in cond.get("notes", []):
            lines.append(f"- {n}")
        lines += [f"- run time {c.time_s:.1f} s", ""]
    return lines


def plot_case(c: CaseResult, aeros):
    """The case's figure in Ballin's layout (controls above, responses below)."""
    if c.kind == "transient":
        return _plot_transient(c, aeros)
    if c.kind == "trim":
        return _plot_trim(c, aeros)
    if c.kind == "sideslip":
        return _plot_sideslip(c, aeros)
    return None


def _plot_transient(c, aeros):
    import matplotlib.pyplot as plt

    data, models = c.plot["data"], c.plot["models"]
    controls = [q for q in _STICK_OF if any(k == (q, s) for k in data.series for s in ("aefa_test",))]
    resp = [q for q in data.quantities if q not in _STICK_OF]
    ncol = 4
    nrow = 1 + math.ceil(len(resp) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(15, 3.0 * nrow), sharex=True, squeeze=False)
    for ax in axes.ravel():
        ax.set_visible(False)
    hist = c.plot["hist"]
    for j, q in enumerate(controls):
        ax = axes[0, j]
        ax.set_visible(True)
        for s in data.series_of(q):
            ser = data.series[(q, s)]
            ax.plot(ser.x, ser.y - ser.y[0], color=_COLORS.get(s, "tab:green"), ls="--" if s == "aefa_test" else "-",
                    lw=1.2, label="flight test" if s == "aefa_test" else s.replace("_", " "))
        ch = _STICK_ORDER.index(_STICK_OF[q])
        tt = np.linspace(0, data.series[(q, "aefa_test")].x[-1], 400)
        ax.plot(tt, hist.values_at(tt)[:, ch] / INCH, color="tab:purple", lw=0.8, label="helisym input")
        ax.set_title(f"{q.replace('_', ' ')} [{data.units[q]}]", fontsize=9)
    for j, q in enumerate(resp):
        ax = axes[1 + j // ncol, j % ncol]
        ax.set_visible(True)
        test = data.series.get((q, "aefa_test"))
        t_ref = float(test.x[0]) if test is not None else 0.0
        for s in data.series_of(q):
            ser = data.series[(q, s)]
            d = change_from_start(ser.x, ser.y, t_ref)
            if s.endswith("_upper") or s.endswith("_lower"):
                ax.plot(ser.x, d, color="tab:green", lw=0.5, alpha=0.5)
                continue
            ax.plot(ser.x, d, color=_COLORS.get(s, "tab:green"), ls="--" if s == "aefa_test" else "-", lw=1.4,
                    label="flight test" if s == "aefa_test" else s.replace("_", " "))
            if s == "aefa_test":
                mk = ~ser.keep()
                if mk.any():
                    ax.plot(ser.x[mk], d[mk], ".", color="0.6", ms=2, label="merged (excluded)")
        for a, (t, out, failed) in models.items():
            if q in out:
                ax.plot(t, change_from_start(t, out[q], t_ref), color=_COLORS[a], lw=1.2, label=_LABELS[a])
        ax.set_title(f"change of {q.replace('_', ' ')} [{data.units.get(q, '')}]", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[1, 0].legend(fontsize=7, loc="best")
    axes[0, 0].legend(fontsize=7, loc="best")
    cd = c.conditions
    fig.suptitle(f"{c.case}: File {cd['file']} (Fig. {cd['figure']}), {cd['true_airspeed_kt']:.0f} kt TAS; "
                 "controls as increments from the first sample (above), responses as change from t = 0 (below)",
                 fontsize=10)
    fig.tight_layout()
    return fig


def _plot_trim(c, aeros):
    import matplotlib.pyplot as plt

    panels, runs, model = c.plot["panels"], c.plot["runs"], c.plot["model"]
    top = [p for p in panels if _TRIM_OF.get(panels[p]["quantity"]) in ("lon", "lat", "col", "ped")]
    bottom = [p for p in panels if p not in top]
    ncol = max(len(top), len(bottom), 1)
    fig, axes = plt.subplots(2, ncol, figsize=(3.3 * ncol, 7.0), squeeze=False)
    for ax in axes.ravel():
        ax.set_visible(False)
    for row, group in enumerate((top, bottom)):
        for j, pid in enumerate(group):
            d = panels[pid]
            ax = axes[row, j]
            ax.set_visible(True)
            for s, ser in d["series"].items():
                if s == "aefa_test":
                    ax.plot(ser.x, ser.y, "o", mfc="none", color="k", label="flight test")
                else:
                    ax.plot(ser.x, ser.y, color=_COLORS.get(s, "tab:green"),
                            ls="-" if s == "sikorsky_genhel" else "--", lw=1.2, label=s.replace("_", " "))
            key = _TRIM_OF.get(d["quantity"])
            if key is not None:
                for a in aeros:
                    y = [np.nan if v is None else v[key] for v in model[a]]
                    ax.plot(runs, y, "s-" if a == "quasi_steady" else "^-", color=_COLORS[a], ms=4, lw=1.0,
                            label=_LABELS[a])
            ax.set_title(f"({pid}) {d['quantity']} [{d['unit']}]", fontsize=8)
            ax.set_xlabel("true airspeed [kt]", fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{c.case}: level-flight trim, Fig. B1 conditions; controls above, attitudes, stabilator and "
                 "power below", fontsize=10)
    fig.tight_layout()
    return fig


def _plot_sideslip(c, aeros):
    import matplotlib.pyplot as plt

    speeds = c.plot["speeds"]
    qs = ["lateral_stick", "longitudinal_stick", "collective_stick", "pedal", "roll_attitude", "pitch_attitude",
          "stabilator_incidence"]
    fig, axes = plt.subplots(len(qs), max(len(speeds), 1), figsize=(4.2 * max(len(speeds), 1), 2.0 * len(qs)),
                             squeeze=False, sharex="col")
    for j, (v, d) in enumerate(sorted(speeds.items())):
        for i, q in enumerate(qs):
            ax = axes[i, j]
            if q in d["test"]:
                x, y = d["test"][q]
                ax.plot(x, y, "o", mfc="none", color="k", label="flight test")
            if q in d["ref"]:
                x, y = d["ref"][q]
                ax.plot(x, y, color="tab:green", label="GenHel")
            key = _TRIM_OF.get(q)
            for a in aeros:
                got = d["model"].get(a, {})
                if key and 0.0 in got:
                    bs = sorted(got)
                    ax.plot(bs, [got[b][key] - got[0.0][key] for b in bs], color=_COLORS[a], lw=1.0, label=_LABELS[a])
            ax.set_title(f"{v:g} kt: change of {q.replace('_', ' ')}", fontsize=8)
        axes[-1, j].set_xlabel("sideslip [deg]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{c.case}: steady-heading sideslips, change from zero sideslip", fontsize=10)
    fig.tight_layout()
    return fig


# =============================================================================================
# Command line
# =============================================================================================
def add_parser(sub) -> argparse.ArgumentParser:
    """Add ``helisym correlate`` to the CLI's subparsers."""
    c = sub.add_parser("correlate", help="correlate helisym with UH-60A flight test (trims, sideslips, transients)")
    c.add_argument("--cases", action="append", metavar="PATH",
                   help="case file or folder (repeatable; default: every shipped case)")
    c.add_argument("--out", default="correlation", help="output folder (default ./correlation)")
    c.add_argument("--aero", default="quasi_steady,unsteady",
                   help="comma-separated helisym models (default quasi_steady,unsteady)")
    c.add_argument("--waterline", choices=("aircraft", "data"), default="aircraft",
                   help="CG waterline: the aircraft file's (default) or the case's (datum unresolved)")
    c.add_argument("--control-path", choices=("none", "servo", "filter", "servo+filter"), default="none",
                   help="transients' front end: none (default, the paper's model), servo (GenHel primary servos), "
                        "filter (the test data's 30 Hz filter on the model's responses), servo+filter")
    c.add_argument("--workers", type=int, default=1,
                   help="cases run in parallel in this many processes (default 1; 2 on a 2-core machine)")
    c.add_argument("--aircraft", help="aircraft TOML overriding the embedded UH-60A default")
    c.add_argument("--overwrite", action="store_true", help="replace existing output files")
    c.add_argument("--quiet", action="store_true", help="no progress lines")
    c.set_defaults(func=_cmd_correlate)
    return c


def _cmd_correlate(args) -> int:
    """``helisym correlate``: run the cases, write the outputs; status 2 if any case failed (its
    error on stderr, the other cases' outputs written), 0 otherwise."""
    from helisym.io import OutputDir
    from helisym.model.aircraft import load_aircraft

    aeros = tuple(a.strip() for a in args.aero.split(",") if a.strip())
    bad = [a for a in aeros if a not in AEROS]
    if bad or not aeros:
        raise ValueError(f"--aero: got {args.aero!r}; expected a comma-separated subset of {','.join(AEROS)}")
    cases = args.cases or None
    if not 1 <= args.workers <= 64:
        raise ValueError(f"--workers: got {args.workers}; expected 1 to 64")
    od = OutputDir(args.out, overwrite=args.overwrite)
    od.check_free(planned_names(cases))
    ac = load_aircraft(args.aircraft)
    res = correlate(cases, aero=aeros, aircraft=ac, waterline=args.waterline, progress=not args.quiet,
                    control_path=args.control_path, workers=args.workers)
    write_outputs(res, od)
    failed = [c for c in res.cases if c.status != "ok"]
    if not args.quiet:
        print(f"correlation of {len(res.cases)} cases written to {od.root} ({res.time_s:.1f} s); "
              f"{len(failed)} failed")
    for c in failed:
        print(f"helisym: error: case {c.case}: {c.error}", file=__import__("sys").stderr)
    return 2 if failed else 0
