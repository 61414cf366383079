"""Quasi-steady section aerodynamics of the main-rotor airfoils (SC1095, SC1094R8).

Lift and drag come from the GenHel tables (Howlett, NASA CR-166309, 1981; files
``model/data/genhel_{CL,CD}{R0,R8}{BT,UT}.csv``, R0 = SC1095, R8 = SC1094R8):

- ``*BT``: angle of attack -32..32 deg (2 deg steps) by Mach 0..1 (0.1 steps);
- ``*UT``: -180..180 deg (2 deg steps), Mach independent (stall and reverse flow).

Both are merged on one grid (BT values for |alpha| <= 32 deg, UT values copied along the Mach axis
for |alpha| >= 34 deg) and interpolated with a tensor-product shape-preserving C1 cubic
(:func:`helisym.model.symbolic.table_pchip`), periodic in alpha. The interpolant passes through
every value on that grid, never leaves the range of the neighbouring data (no drag below the table
minimum, no lift overshoot at stall) and has a continuous gradient everywhere, including at
+/-180 deg. The 2-deg interval 32..34 deg is the C1 join between the Mach-dependent BT edge and the
Mach-independent UT data; the UT values at +/-32 deg agree with BT only at M <= 0.3 and are
superseded above (mismatch reported by :func:`seam_mismatch`, documented in ``docs/airfoil.md``).

No pitching-moment table is published. The quarter-chord moment is an estimate [E]:
``C_m = C_m0 (s_f - s_r) - (x_cp - 1/4) C_N`` with ``C_N = C_l cos(alpha) + C_d sin(alpha)`` from the
tables, ``s_f``/``s_r`` compact C2 indicators of attached forward/reverse flow, and a centre of
pressure at 1/4 chord (attached), 3/4 chord (attached reverse flow) and ``1/2 - 0.175 cos(alpha)``
when separated (see ``docs/airfoil.md``).

Angles are in radians, coefficients nondimensional, moments nose up positive about the quarter
chord (``docs/conventions.md``). Every public function takes floats, numpy arrays or CasADi
``SX``/``MX`` symbols.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable, Mapping

import casadi as ca
import numpy as np

from .symbolic import is_symbolic, smootherstep, soft_ceiling, soft_floor, table_pchip, table_pchip_rows

__all__ = [
    "SECTIONS", "SectionProperties", "SECTION_PROPERTIES", "AirfoilTables", "load_tables",
    "seam_mismatch", "coefficients", "build_section_function", "minimum_drag", "zero_lift_angle",
    "lift_curve_slope", "mach_characteristics", "section_weights", "build_spanwise_function", "spanwise_coefficients",
    "canonical_section", "BT_LIMIT", "X_SEPARATED", "MACH_TABLE_RANGE", "mach_independent_limit",
    "build_high_angle_function",
]

SECTIONS = ("SC1095", "SC1094R8")
_TABLE_ID = {"SC1095": "R0", "SC1094R8": "R8"}
_ALIASES = {"SC1095": "SC1095", "R0": "SC1095", "SC1094R8": "SC1094R8", "R8": "SC1094R8"}

#: |alpha| limit of the Mach-dependent (BT) tables [rad].
BT_LIMIT = math.radians(32.0)
#: Centre of pressure of separated flow, x/c = X_SEPARATED[0] - X_SEPARATED[1] cos(alpha) [E].
X_SEPARATED = (0.5, 0.175)
#: Mach range of the tables; arguments are bounded smoothly into it (see :func:`_table_mach`).
MACH_TABLE_RANGE = (0.0, 1.0)
_MACH_CEILING_WIDTH = 0.05  # exact Mach up to 0.95, capped at 1.0 [-]
_MACH_FLOOR_WIDTH = 0.1  # the tables are Mach independent below 0.3, so this changes nothing
_MIN_GAP = 0.01  # smallest spanwise transition band [r/R]


@dataclass(frozen=True)
class SectionProperties:
    """Per-section constants of the pitching-moment estimate (all [E] unless noted).

    Attributes
    ----------
    name : str
        Section name, ``"SC1095"`` or ``"SC1094R8"``.
    table_id : str
        GenHel table suffix (``"R0"``, ``"R8"``) [A+].
    cm0 : float
        Attached-flow quarter-chord moment coefficient [-] (reference README: ~ -0.02, ~ -0.03).
    stall_angle : float
        Centre of the band where the moment breaks at stall [rad] (the low-Mach C_l maximum of
        the table: 12 deg R0 -> 13 deg band centre, 16 deg R8).
    reverse_stall_angle : float
        |alpha -/+ pi| where attached reverse flow ends [rad] (the UT C_l peak at +/-172 deg).
    half_width : float
        Half width of both bands [rad].
    """

    name: str
    table_id: str
    cm0: float
    stall_angle: float
    reverse_stall_angle: float
    half_width: float


SECTION_PROPERTIES: Mapping[str, SectionProperties] = {
    "SC1095": SectionProperties("SC1095", "R0", -0.02, math.radians(13.0), math.radians(8.0),
                                math.radians(1.5)),
    "SC1094R8": SectionProperties("SC1094R8", "R8", -0.03, math.radians(16.0), math.radians(8.0),
                                  math.radians(1.5)),
}


def canonical_section(section: str) -> str:
    """The canonical section name for ``section`` (accepts ``"R0"``/``"R8"``, any case).

    Parameters
    ----------
    section : str
        ``"SC1095"``, ``"SC1094R8"``, ``"R0"`` or ``"R8"``.

    Returns
    -------
    str
        ``"SC1095"`` or ``"SC1094R8"``.

    Raises
    ------
    ValueError
        For an unknown section, naming the known ones.
    """
    key = str(section).strip().upper()
    if key not in _ALIASES:
        raise ValueError(f"unknown airfoil section {section!r}; expected one of {SECTIONS} (or R0, R8)")
    return _ALIASES[key]


# ----------------------------------------------------------------------------------------------
# Tables
# ----------------------------------------------------------------------------------------------

def _data_path(name: str):
    from helisym.model.tables import data_file  # the package's one table locator
    return data_file(name)


def _rows(name: str) -> list[list[str]]:
    with open(_data_path(name), newline="") as fh:
        return [r for r in csv.reader(fh) if r and not r[0].lstrip('"').startswith("#")]


def _read_bt(name: str):
    rows = _rows(name)
    alpha_deg = np.array([float(v) for v in rows[0][1:]])
    mach = np.array([float(r[0]) for r in rows[1:]])
    values = np.array([[float(v) for v in r[1:]] for r in rows[1:]]).T  # (alpha, mach)
    return alpha_deg, mach, values


def _read_ut(name: str):
    rows = _rows(name)[1:]
    return np.array([float(r[0]) for r in rows]), np.array([float(r[1]) for r in rows])


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class AirfoilTables:
    """The GenHel tables of one section, raw and merged (read-only arrays).

    Attributes
    ----------
    section : str
        Canonical section name.
    alpha : numpy.ndarray
        Merged angle grid, -pi..pi in 2-deg steps [rad] (181 points).
    mach : numpy.ndarray
        Mach grid 0..1 [-] (11 points).
    cl, cd : numpy.ndarray
        Merged lift and drag coefficients, shape (alpha, mach) [-].
    bt_alpha, ut_alpha : numpy.ndarray
        Raw grids [rad].
    bt_cl, bt_cd : numpy.ndarray
        Raw BT values, shape (bt_alpha, mach) [-].
    ut_cl, ut_cd : numpy.ndarray
        Raw UT values [-].
    """

    section: str
    alpha: np.ndarray
    mach: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    bt_alpha: np.ndarray
    bt_cl: np.ndarray
    bt_cd: np.ndarray
    ut_alpha: np.ndarray
    ut_cl: np.ndarray
    ut_cd: np.ndarray


@lru_cache(maxsize=None)
def load_tables(section: str) -> AirfoilTables:
    """Read the GenHel lift and drag tables of ``section`` and merge BT and UT on one grid.

    Parameters
    ----------
    section : str
        ``"SC1095"`` or ``"SC1094R8"`` (or ``"R0"``, ``"R8"``).

    Returns
    -------
    AirfoilTables
        Cached, immutable.

    Raises
    ------
    ValueError
        If the BT and UT grids do not line up (2-deg steps, UT covering -180..180 deg).
    """
    name = canonical_section(section)
    tid = _TABLE_ID[name]
    raw = {}
    for coef in ("CL", "CD"):
        a_bt, mach, v_bt = _read_bt(f"genhel_{coef}{tid}BT.csv")
        a_ut, v_ut = _read_ut(f"genhel_{coef}{tid}UT.csv")
        raw[coef] = (a_bt, mach, v_bt, a_ut, v_ut)
    a_bt, mach, _, a_ut, _ = raw["CL"]
    for coef in ("CD",):
        if not (np.array_equal(raw[coef][0], a_bt) and np.array_equal(raw[coef][1], mach)
                and np.array_equal(raw[coef][3], a_ut)):
            raise ValueError(f"{name}: the CL and CD tables use different grids")
    if a_ut[0] != -180.0 or a_ut[-1] != 180.0 or np.any(np.diff(a_ut) != 2.0):
        raise ValueError(f"{name}: UT grid must be -180..180 deg in 2-deg steps")
    start = int(np.searchsorted(a_ut, a_bt[0]))
    if not np.array_equal(a_ut[start:start + a_bt.size], a_bt):
        raise ValueError(f"{name}: BT grid {a_bt[0]}..{a_bt[-1]} deg does not lie on the UT grid")
    merged = {}
    for coef in ("CL", "CD"):
        _, _, v_bt, _, v_ut = raw[coef]
        grid = np.repeat(v_ut[:, None], mach.size, axis=1)
        grid[start:start + a_bt.size, :] = v_bt
        merged[coef] = grid
    return AirfoilTables(
        section=name, alpha=_frozen(np.radians(a_ut)), mach=_frozen(mach),
        cl=_frozen(merged["CL"]), cd=_frozen(merged["CD"]),
        bt_alpha=_frozen(np.radians(a_bt)), bt_cl=_frozen(raw["CL"][2]), bt_cd=_frozen(raw["CD"][2]),
        ut_alpha=_frozen(np.radians(a_ut)), ut_cl=_frozen(raw["CL"][4]), ut_cd=_frozen(raw["CD"][4]),
    )


def seam_mismatch(section: str) -> dict[str, np.ndarray]:
    """UT minus BT values at the BT edges, per Mach of the BT grid (``docs/airfoil.md`` Table A1).

    Parameters
    ----------
    section : str
        Section name.

    Returns
    -------
    dict
        ``{"cl_plus", "cl_minus", "cd_plus", "cd_minus"}``: ``UT(+/-32 deg) - BT(+/-32 deg, M)`` [-].
    """
    t = load_tables(section)
    ip = int(np.argmin(np.abs(t.ut_alpha - t.bt_alpha[-1])))
    im = int(np.argmin(np.abs(t.ut_alpha - t.bt_alpha[0])))
    return {"cl_plus": t.ut_cl[ip] - t.bt_cl[-1], "cl_minus": t.ut_cl[im] - t.bt_cl[0],
            "cd_plus": t.ut_cd[ip] - t.bt_cd[-1], "cd_minus": t.ut_cd[im] - t.bt_cd[0]}


def _row_characteristics(t: AirfoilTables):
    """Per Mach row: minimum drag, central lift slope and zero-lift angle (from -2, 0, 2 deg)."""
    ia = {d: int(np.argmin(np.abs(t.bt_alpha - math.radians(d)))) for d in (-2.0, 0.0, 2.0)}
    cd_min = t.bt_cd.min(axis=0)
    slope = (t.bt_cl[ia[2.0]] - t.bt_cl[ia[-2.0]]) / (t.bt_alpha[ia[2.0]] - t.bt_alpha[ia[-2.0]])
    alpha0 = -t.bt_cl[ia[0.0]] / slope
    return cd_min, slope, alpha0


@lru_cache(maxsize=None)
def _interpolants(section: str):
    t = load_tables(section)
    cl = table_pchip(f"cl_{section}", [t.alpha, t.mach], t.cl, periodic=[True, False])
    cd = table_pchip(f"cd_{section}", [t.alpha, t.mach], t.cd, periodic=[True, False])
    cd_min, slope, alpha0 = _row_characteristics(t)
    rows = {
        "cd_min": table_pchip(f"cd_min_{section}", [t.mach], cd_min),
        "slope": table_pchip(f"cl_alpha_{section}", [t.mach], slope),
        "alpha0": table_pchip(f"alpha0_{section}", [t.mach], alpha0),
        # the three in one call (the same values): :func:`mach_characteristics`
        "all": table_pchip_rows(f"mach_rows_{section}", t.mach, np.vstack([cd_min, slope, alpha0])),
    }
    return cl, cd, rows


def _table_mach(mach):
    """Mach bounded smoothly into the table range: exact on [0.1, 0.95], 0 below 0, 1 above 1.

    Below 0.1 the lower bound changes the argument but not the result (the tables are identical
    for M <= 0.3); above 0.95 the argument is pulled toward 1.0 (C2), since a CasADi B-spline
    returns 0 outside its grid.
    """
    lo, hi = MACH_TABLE_RANGE
    return soft_ceiling(soft_floor(mach, lo, _MACH_FLOOR_WIDTH), hi, _MACH_CEILING_WIDTH)


def _wrap(alpha):
    """alpha mapped to [-pi, pi] (slope 1 everywhere; the interpolant is periodic)."""
    return ca.atan2(ca.sin(alpha), ca.cos(alpha))


def _expressions(section: str, alpha, mach):
    """(C_l, C_d, C_m) of ``section`` as CasADi expressions of scalar ``alpha`` [rad] and ``mach``."""
    cl_fn, cd_fn, _ = _interpolants(section)
    point = ca.vertcat(_wrap(alpha), _table_mach(mach))
    cl = cl_fn(point)
    cd = cd_fn(point)
    return cl, cd, _moment(section, alpha, cl, cd)


def _moment(section: str, alpha, cl, cd):
    """The quarter-chord moment estimate [E] (``docs/airfoil.md`` Eq. (A3)) from the table's
    ``cl``, ``cd`` at ``alpha`` [rad] (CasADi expressions)."""
    props = SECTION_PROPERTIES[section]
    c, s = ca.cos(alpha), ca.sin(alpha)
    cn = cl * c + cd * s
    hw = props.half_width
    s_f = smootherstep(c, math.cos(props.stall_angle + hw), math.cos(props.stall_angle - hw))
    s_r = smootherstep(-c, math.cos(props.reverse_stall_angle + hw), math.cos(props.reverse_stall_angle - hw))
    x_sep = X_SEPARATED[0] - X_SEPARATED[1] * c
    x_cp = 0.25 * s_f + 0.75 * s_r + (1.0 - s_f - s_r) * x_sep
    return props.cm0 * (s_f - s_r) - (x_cp - 0.25) * cn


@lru_cache(maxsize=None)
def build_section_function(section: str) -> ca.Function:
    """The named CasADi Function of one airfoil section: ``(alpha, mach) -> (cl, cd, cm)``.

    Parameters
    ----------
    section : str
        ``"SC1095"`` or ``"SC1094R8"`` (or ``"R0"``, ``"R8"``).

    Returns
    -------
    casadi.Function
        ``airfoil_<section>`` with scalar inputs ``alpha`` [rad, any value: periodic] and ``mach``
        [-], outputs ``cl``, ``cd`` (GenHel tables, C1 shape-preserving interpolation) and ``cm``
        (quarter chord, nose up +, estimate [E], ``docs/airfoil.md`` Eq. (A3)). Cached per section;
        ``map`` it over stations and blades.
    """
    name = canonical_section(section)
    if name != section:
        return build_section_function(name)
    alpha = ca.SX.sym("alpha")
    mach = ca.SX.sym("mach")
    cl, cd, cm = _expressions(name, alpha, mach)
    return ca.Function(f"airfoil_{name}", [alpha, mach], [cl, cd, cm],
                       ["alpha", "mach"], ["cl", "cd", "cm"])


@lru_cache(maxsize=None)
def mach_independent_limit(section: str) -> float:
    """The smallest ``|alpha|`` [rad] from which the interpolated tables do not depend on Mach.

    The merged grid copies the Mach-independent UT values along Mach for ``|alpha| >= 34 deg``
    (:func:`load_tables`). A PCHIP cell ``[alpha_k, alpha_k+1]`` depends on the nodes ``k - 1 .. k + 2``
    (the node slopes use the neighbouring secants), so the tensor-product interpolant is independent
    of Mach on the cells whose four nodes all lie on Mach-independent rows: ``|alpha| >= 36 deg``
    on the GenHel tables. Found from the data (each side, both coefficients), not assumed.

    Parameters
    ----------
    section : str
        Section name.

    Returns
    -------
    float
        The limit [rad], at most pi.
    """
    t = load_tables(section)
    flat = np.all(t.cl == t.cl[:, :1], axis=1) & np.all(t.cd == t.cd[:, :1], axis=1)
    n = t.alpha.size
    # positive side: the first node alpha_k >= 0 with every node from k - 1 on flat
    pos = next((k for k in range(n) if t.alpha[k] >= 0.0 and k >= 1 and flat[k - 1:].all()), n - 1)
    # negative side, mirrored: the last node alpha_k <= 0 with every node up to k + 1 flat
    neg = next((k for k in range(n - 1, -1, -1) if t.alpha[k] <= 0.0 and k + 2 <= n and flat[:k + 2].all()), 0)
    return float(max(t.alpha[pos], -t.alpha[neg]))


@lru_cache(maxsize=None)
def build_high_angle_function(section: str) -> ca.Function:
    """``(alpha) -> (cl, cd, cm)`` of one section for ``|alpha| >= mach_independent_limit(section)``.

    At those angles (separated and reverse flow) the tables do not depend on Mach
    (:func:`mach_independent_limit`), so one 1-D interpolant in ``alpha`` -- the same periodic
    PCHIP along ``alpha`` as :func:`build_section_function` on the Mach-0 column, ``cl`` and ``cd``
    in one call -- gives the same values at every Mach (to round-off: the Mach basis sums to 1)
    with 362 coefficients instead of two tables of 7,964. Below the limit it returns the Mach-0
    values, not the section's: callers use it only where a weight that vanishes below the limit
    multiplies it (the unsteady model's reverse-flow blend, :func:`helisym.model.rotor.attached_weight`).

    Parameters
    ----------
    section : str
        Section name.

    Returns
    -------
    casadi.Function
        ``airfoil_<section>_high_angle``, scalar input ``alpha`` [rad, any value: periodic],
        outputs ``cl``, ``cd``, ``cm`` as :func:`build_section_function`.
    """
    name = canonical_section(section)
    if name != section:
        return build_high_angle_function(name)
    t = load_tables(name)
    table = table_pchip_rows(f"high_angle_{name}", t.alpha, np.vstack([t.cl[:, 0], t.cd[:, 0]]), periodic=True)
    alpha = ca.SX.sym("alpha")
    c = table(_wrap(alpha))
    return ca.Function(f"airfoil_{name}_high_angle", [alpha], [c[0], c[1], _moment(name, alpha, c[0], c[1])],
                       ["alpha"], ["cl", "cd", "cm"])


def _evaluate(fn: ca.Function, *args):
    """Evaluate a scalar-input Function on floats, arrays (broadcast) or CasADi symbols."""
    if is_symbolic(*args):
        shapes = {a.shape for a in args if isinstance(a, (ca.SX, ca.MX, ca.DM))}
        n = max(a.numel() if isinstance(a, (ca.SX, ca.MX, ca.DM)) else 1 for a in args)
        if n == 1:
            return fn(*args)
        shape = next(iter(shapes))
        flat = [ca.reshape(a, 1, n) if isinstance(a, (ca.SX, ca.MX, ca.DM)) and a.numel() == n
                else ca.repmat(a, 1, n) for a in args]
        out = fn.map(n)(*flat)
        out = out if isinstance(out, tuple) else (out,)
        res = tuple(ca.reshape(o, *shape) for o in out)
        return res if len(res) > 1 else res[0]
    arrays = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in args])
    shape = arrays[0].shape
    n = max(1, arrays[0].size)
    out = fn.map(n)(*[a.reshape(1, -1) for a in arrays])
    out = out if isinstance(out, tuple) else (out,)
    res = []
    for o in out:
        v = np.array(o).reshape(shape)
        res.append(float(v) if v.ndim == 0 else v)
    return tuple(res) if len(res) > 1 else res[0]


def coefficients(section: str, alpha, mach):
    """Quasi-steady lift, drag and quarter-chord moment coefficients of an airfoil section.

    Parameters
    ----------
    section : str
        ``"SC1095"`` or ``"SC1094R8"`` (or ``"R0"``, ``"R8"``).
    alpha : float, array or casadi.SX/MX
        Angle of attack [rad]; any value (periodic, reverse flow near +/-pi).
    mach : float, array or casadi.SX/MX
        Section Mach number [-]; the tables cover 0..1 (bounded smoothly above 0.95).

    Returns
    -------
    (cl, cd, cm)
        Floats for scalar input, arrays of the broadcast shape, or CasADi expressions. ``cl``,
        ``cd``: GenHel tables (``docs/airfoil.md`` Eq. (A1)); ``cm``: estimate [E], Eq. (A3).
    """
    return _evaluate(build_section_function(section), alpha, mach)


def _row_function(section: str, key: str, mach):
    name = canonical_section(section)
    fn = _interpolants(name)[2][key]
    if is_symbolic(mach):
        return fn(_table_mach(mach))
    m = np.asarray(mach, dtype=float)
    mc = np.asarray(_table_mach(m), dtype=float)
    out = np.array(fn.map(max(1, m.size))(mc.reshape(1, -1))).reshape(m.shape)
    return float(out) if out.ndim == 0 else out


def minimum_drag(section: str, mach):
    """Minimum tabulated drag coefficient of the section at a Mach number, C_d0(M) [-].

    The minimum of each Mach row of the BT table, interpolated in Mach (C1, shape preserving).
    Used as the friction drag ``C_d0`` of the unsteady model (seed paper Eq. (9)).

    Parameters
    ----------
    section : str
        Section name.
    mach : float, array or casadi.SX/MX
        Mach number [-].
    """
    return _row_function(section, "cd_min", mach)


def lift_curve_slope(section: str, mach):
    """Central lift-curve slope of the table, (C_l(2 deg) - C_l(-2 deg)) / 4 deg, per rad [1/rad].

    Parameters
    ----------
    section : str
        Section name.
    mach : float, array or casadi.SX/MX
        Mach number [-] (rows interpolated C1 in Mach).
    """
    return _row_function(section, "slope", mach)


def zero_lift_angle(section: str, mach):
    """Zero-lift angle of the table, -C_l(0) / (central slope), per Mach row [rad].

    Parameters
    ----------
    section : str
        Section name.
    mach : float, array or casadi.SX/MX
        Mach number [-].
    """
    return _row_function(section, "alpha0", mach)


def mach_characteristics(section: str, mach):
    """``(C_d0, C_l_alpha, alpha_0)`` at a Mach number in one interpolant call: the values of
    :func:`minimum_drag`, :func:`lift_curve_slope` and :func:`zero_lift_angle` (the same knots and
    coefficients, one evaluation of the spline basis instead of three).

    Parameters
    ----------
    section : str
        Section name.
    mach : float, array or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    tuple of three floats, arrays or casadi expressions
    """
    if is_symbolic(mach):
        y = _interpolants(canonical_section(section))[2]["all"](_table_mach(mach))
        return y[0], y[1], y[2]
    return tuple(_row_function(section, k, mach) for k in ("cd_min", "slope", "alpha0"))


# ----------------------------------------------------------------------------------------------
# Spanwise blend of the airfoil segments
# ----------------------------------------------------------------------------------------------

def _normalize_segments(segments: Iterable) -> tuple[tuple[float, float, str], ...]:
    out = []
    for seg in segments:
        if isinstance(seg, (tuple, list)):
            r0, r1, sec = seg
        else:
            r0, r1, sec = seg.r_start_over_R, seg.r_end_over_R, seg.section
        if not float(r1) > float(r0):
            raise ValueError(f"airfoil segment {seg!r}: r_end_over_R must exceed r_start_over_R")
        out.append((float(r0), float(r1), canonical_section(sec)))
    if not out:
        raise ValueError("need at least one airfoil segment")
    out.sort()
    for (a0, a1, _), (b0, b1, _) in zip(out, out[1:]):
        if b0 < a1 - 1e-12:
            raise ValueError(f"airfoil segments overlap: {a0}-{a1} and {b0}-{b1} (r/R)")
    return tuple(out)


def _bands(segs):
    bands = []
    for (_, a1, _), (b0, b1, _) in zip(segs, segs[1:]):
        lo, hi = a1, b0
        if hi - lo < _MIN_GAP:
            mid = 0.5 * (lo + hi)
            lo, hi = mid - 0.5 * _MIN_GAP, mid + 0.5 * _MIN_GAP
        bands.append((lo, hi))
    return bands


def section_weights(segments: Iterable, r_over_R) -> dict[str, object]:
    """Smooth spanwise weights of each airfoil section (a partition of unity).

    Inside a segment its section has weight exactly 1. Across the gap between two segments
    (e.g. 0.47-0.50 R and 0.82-0.85 R of the UH-60A) the weight passes from one section to the next
    with the quintic :func:`helisym.model.symbolic.smootherstep` spanning the gap (C2; gaps narrower
    than 0.01 R are widened to 0.01 R about their centre). Inboard of the first and outboard of the
    last segment the nearest segment's section continues.

    Parameters
    ----------
    segments : iterable
        ``MainRotor.airfoil_sections`` (objects with ``r_start_over_R``, ``r_end_over_R``,
        ``section``) or ``(r_start, r_end, section)`` tuples [r/R].
    r_over_R : float, array or casadi.SX/MX
        Radial station(s) [-].

    Returns
    -------
    dict
        Section name -> weight (same type as ``r_over_R``); the weights sum to 1.
    """
    segs = _normalize_segments(segments)
    steps = [smootherstep(r_over_R, lo, hi) for lo, hi in _bands(segs)]
    upper = [1.0] + steps
    lower = steps + [0.0]
    weights: dict[str, object] = {}
    for (_, _, sec), up, low in zip(segs, upper, lower):
        w = up - low
        weights[sec] = weights[sec] + w if sec in weights else w
    return weights


@lru_cache(maxsize=None)
def _spanwise_function(segs: tuple, name: str) -> ca.Function:
    alpha, mach, r = ca.SX.sym("alpha"), ca.SX.sym("mach"), ca.SX.sym("r_over_R")
    weights = section_weights(segs, r)
    cl = cd = cm = 0
    for sec, w in weights.items():
        c = build_section_function(sec)(alpha, mach)
        cl, cd, cm = cl + w * c[0], cd + w * c[1], cm + w * c[2]
    return ca.Function(name, [alpha, mach, r], [cl, cd, cm], ["alpha", "mach", "r_over_R"],
                       ["cl", "cd", "cm"])


def build_spanwise_function(segments: Iterable, name: str = "airfoil_spanwise") -> ca.Function:
    """A named Function ``(alpha, mach, r_over_R) -> (cl, cd, cm)`` blending the blade's sections.

    Parameters
    ----------
    segments : iterable
        ``MainRotor.airfoil_sections`` or ``(r_start, r_end, section)`` tuples.
    name : str
        Function name.

    Returns
    -------
    casadi.Function
        Coefficients ``sum_s w_s(r) C_s(alpha, M)`` with the weights of :func:`section_weights`.
        Cached on the (immutable) segment list; ``map`` it over stations (``r_over_R`` an input).
    """
    return _spanwise_function(_normalize_segments(segments), name)


def spanwise_coefficients(segments: Iterable, r_over_R, alpha, mach):
    """Blended ``(cl, cd, cm)`` at stations ``r_over_R`` [-] (see :func:`build_spanwise_function`).

    Parameters
    ----------
    segments : iterable
        Airfoil segments.
    r_over_R, alpha, mach : float, array or casadi.SX/MX
        Station [-], angle of attack [rad], Mach number [-]; broadcast together.
    """
    return _evaluate(build_spanwise_function(segments), alpha, mach, r_over_R)
