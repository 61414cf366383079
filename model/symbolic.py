"""Smooth CasADi building blocks shared by the physics modules.

Every special case of the symbolic graph lives here: smooth replacements of ``abs``, ``sign``,
``min``/``max`` and switches, guarded ``sqrt``/``atan2``, and table interpolants with continuous
first derivatives. Newton and IPOPT need C1 residuals; a kink in a table or a hard ``if_else``
shows up as stalled line searches, so physics modules never call ``fabs``, ``sign`` or a linear
interpolant directly.

All functions accept floats, numpy arrays (elementwise) or CasADi ``SX``/``MX``/``DM``.
"""
from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

__all__ = [
    "smooth_abs", "smooth_sign", "smooth_max", "smooth_min", "smooth_step", "blend",
    "safe_sqrt", "safe_norm", "safe_atan2", "table_1d", "table_2d", "is_symbolic",
    "smootherstep", "soft_floor", "soft_ceiling", "pchip_coefficients", "table_pchip",
    "sum_of_products",
]


def is_symbolic(*xs) -> bool:
    """True if any argument is a CasADi SX or MX expression."""
    return any(isinstance(x, (ca.SX, ca.MX)) for x in xs)


def sum_of_products(base, products):
    """``base + sum_k a_k b_k`` (MX or SX) accumulated in place: each product added by
    ``ca.mac`` into one matrix with the pattern of the whole sum (the union of ``base``'s and the
    products' patterns, computed once).

    The same value as adding the terms one by one (round-off apart: the sums run in another
    order), without the copies of that form: there every ``+`` of two sparse matrices of different
    patterns projects both onto their union, and every product starts from a zero matrix of its own
    pattern (issue #13: the last sums of the structured Jacobians' chain rules).

    Parameters
    ----------
    base : MX or SX, or None
        The first term; its shape is the result's. None: no first term (the sum starts from zeros
        of the whole pattern; ``products`` not empty).
    products : iterable of (a, b)
        Factors with ``a b`` of the result's shape.
    """
    products = list(products)
    if base is None:
        a0, b0 = products[0]
        pattern = ca.Sparsity(a0.size1(), b0.size2())
    else:
        pattern = base.sparsity()
    for a, b in products:
        pattern = pattern.unite(ca.mtimes(a.sparsity(), b.sparsity()))
    if base is None:
        kinds = {type(x) for pair in products for x in pair}
        acc = next((k for k in (ca.MX, ca.SX) if k in kinds), ca.DM).zeros(pattern)
    else:
        acc = ca.project(base, pattern)
    for a, b in products:
        acc = ca.mac(a, b, acc)
    return acc


def smooth_abs(x, eps: float = 1e-6):
    """|x| smoothed: sqrt(x^2 + eps^2) (C-infinity; error eps at 0, eps^2 / (2|x|) away from it)."""
    return ca.sqrt(x * x + eps * eps)


def smooth_sign(x, eps: float = 1e-6):
    """sign(x) smoothed: x / sqrt(x^2 + eps^2)."""
    return x / ca.sqrt(x * x + eps * eps)


def smooth_max(a, b, eps: float = 1e-6):
    """max(a, b) smoothed with width ``eps`` (overestimates by eps/2 at a = b)."""
    return 0.5 * (a + b + ca.sqrt((a - b) ** 2 + eps * eps))


def smooth_min(a, b, eps: float = 1e-6):
    """min(a, b) smoothed with width ``eps``."""
    return 0.5 * (a + b - ca.sqrt((a - b) ** 2 + eps * eps))


def smooth_step(x, x0: float = 0.0, width: float = 1.0):
    """Logistic step from 0 (x << x0) to 1 (x >> x0) over a transition ``width``."""
    return 0.5 * (1.0 + ca.tanh((x - x0) / width))


def blend(x, x0: float, width: float, low, high):
    """Smooth switch: ``low`` for x << x0, ``high`` for x >> x0."""
    s = smooth_step(x, x0, width)
    return (1.0 - s) * low + s * high


def safe_sqrt(x, eps: float = 1e-12):
    """sqrt(x + eps): finite derivative at x = 0 (use where x >= 0 by construction)."""
    return ca.sqrt(x + eps)


def safe_norm(v, eps: float = 1e-12):
    """Euclidean norm with a finite derivative at the origin: sqrt(v . v + eps)."""
    return ca.sqrt(ca.dot(v, v) + eps)


def safe_atan2(y, x, eps: float = 1e-12):
    """atan2(y, x), with the origin (undefined angle) shifted by eps along +x."""
    return ca.atan2(y, x + eps * (1.0 - smooth_sign(x, 1e-9) ** 2))


def _as_function_output(f: ca.Function, x, *args):
    out = f(ca.vertcat(x, *args) if len(args) else x)
    if not is_symbolic(x, *args):
        arr = np.array(ca.DM(out)).squeeze()
        return float(arr) if arr.ndim == 0 else arr
    return out


def table_1d(name: str, x: Sequence[float], y: Sequence[float], *, method: str = "bspline") -> ca.Function:
    """A C1 (cubic B-spline) interpolant ``y(x)`` through the table points.

    Parameters
    ----------
    name : str
        Name of the CasADi Function.
    x, y : sequences of float
        Strictly increasing breakpoints and values.
    method : {"bspline", "linear"}
        ``bspline`` (default) interpolates with a cubic spline (C2 inside the range);
        ``linear`` is for comparisons only.

    Returns
    -------
    casadi.Function
        Scalar-in, scalar-out; map it over stations rather than looping.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 1 or x.size != y.size or np.any(np.diff(x) <= 0):
        raise ValueError(f"{name}: breakpoints must be strictly increasing and match the values")
    return ca.interpolant(name, method, [x.tolist()], y.tolist())


def table_2d(name: str, x1: Sequence[float], x2: Sequence[float], values: np.ndarray,
             *, method: str = "bspline") -> ca.Function:
    """A C1 interpolant ``v(x1, x2)`` on a rectangular grid; ``values[i, j]`` is at ``(x1[i], x2[j])``.

    The Function takes the stacked input ``[x1, x2]``.
    """
    x1 = np.asarray(x1, dtype=float)
    x2 = np.asarray(x2, dtype=float)
    values = np.asarray(values, dtype=float)
    if values.shape != (x1.size, x2.size):
        raise ValueError(f"{name}: values have shape {values.shape}; expected {(x1.size, x2.size)}")
    # CasADi expects the first grid dimension to vary fastest (Fortran order).
    return ca.interpolant(name, method, [x1.tolist(), x2.tolist()], values.ravel(order="F").tolist())


# --- Compact smooth steps and shape-preserving C1 tables (added with the airfoil models) ---------

def smootherstep(x, x0: float, x1: float):
    """Quintic step: exactly 0 for x <= x0, exactly 1 for x >= x1, C2 in between.

    ``t = (x - x0)/(x1 - x0)`` clipped to [0, 1], then ``t^3 (10 - 15 t + 6 t^2)``. The clip is
    harmless: the polynomial's first and second derivatives vanish at t = 0 and t = 1, so the
    composition is C2. Unlike :func:`smooth_step` (a logistic), the values outside the band are
    exact, which keeps table values and attached-flow constants untouched away from a switch.
    Numeric input gives numpy output.
    """
    if x1 <= x0:
        raise ValueError(f"smootherstep: x1 = {x1} must exceed x0 = {x0}")
    if is_symbolic(x):
        t = ca.fmin(ca.fmax((x - x0) / (x1 - x0), 0.0), 1.0)
    else:
        t = np.clip((np.asarray(x, dtype=float) - x0) / (x1 - x0), 0.0, 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


def soft_floor(x, floor: float, width: float):
    """C2, monotone lower bound: ``floor`` for x <= floor, exactly ``x`` for x >= floor + width.

    ``floor + width * t * S(t)`` with ``t = (x - floor)/width`` and ``S`` the quintic
    :func:`smootherstep` on [0, 1], written ``x - (x - floor)(1 - S)`` so that it returns ``x``
    bit for bit above the band; the slope rises from 0 to 1 (peaking at ~1.6 inside the band).
    """
    if width <= 0.0:
        raise ValueError(f"soft_floor: width = {width} must be positive")
    return x - (x - floor) * (1.0 - smootherstep((x - floor) / width, 0.0, 1.0))


def soft_ceiling(x, ceiling: float, width: float):
    """C2, monotone upper bound: exactly ``x`` for x <= ceiling - width, ``ceiling`` above ``ceiling``."""
    return -soft_floor(-x, -ceiling, width)


def pchip_coefficients(x: Sequence[float], y: Sequence[float], *, periodic: bool = False):
    """Knots and coefficients of the shape-preserving C1 cubic (PCHIP) through ``(x, y)`` as a B-spline.

    The interpolant is the piecewise cubic Hermite polynomial whose node slopes follow
    Fritsch & Carlson (SIAM J. Numer. Anal. 17(2), 1980) with the Fritsch-Butland weighted harmonic
    mean: zero at a local extremum or a flat secant, never overshooting monotone data. Written as a
    cubic B-spline with every interior knot doubled (C1), its coefficients are
    ``y_i -/+ h d_i / 3`` around node i, so it passes through every point exactly and, being a convex
    combination of coefficients that lie between neighbouring data, stays inside the data range.

    Parameters
    ----------
    x : sequence of float
        Strictly increasing nodes.
    y : sequence of float
        Values; with ``periodic=True`` the first and last must be equal (one period).
    periodic : bool
        Use the secants across the ends for the end slopes, so value and slope match at both ends.

    Returns
    -------
    knots : numpy.ndarray
        ``2 n + 4`` knots (end knots of multiplicity 4, interior knots doubled).
    coeffs : numpy.ndarray
        ``2 n`` B-spline coefficients.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    if x.ndim != 1 or y.shape != x.shape or n < 3 or np.any(np.diff(x) <= 0):
        raise ValueError("pchip_coefficients: need >= 3 strictly increasing nodes and matching values")
    h = np.diff(x)
    delta = np.diff(y) / h

    def harmonic(d_left, d_right, h_left, h_right):
        w1, w2 = 2.0 * h_right + h_left, h_right + 2.0 * h_left
        same = d_left * d_right > 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            d = (w1 + w2) / (w1 / d_left + w2 / d_right)
        return np.where(same, d, 0.0)

    d = np.zeros(n)
    d[1:-1] = harmonic(delta[:-1], delta[1:], h[:-1], h[1:])
    if periodic:
        if abs(y[0] - y[-1]) > 1e-12 * max(1.0, np.abs(y).max()):
            raise ValueError(f"pchip_coefficients: periodic data need y[0] == y[-1] (got {y[0]} and {y[-1]})")
        d[0] = d[-1] = harmonic(delta[-1], delta[0], h[-1], h[0])
    else:
        def end(h0, h1, d0, d1):  # three-point end slope, kept shape-preserving
            s = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1)
            if np.sign(s) != np.sign(d0):
                return 0.0
            if np.sign(d0) != np.sign(d1) and abs(s) > 3.0 * abs(d0):
                return 3.0 * d0
            return s
        d[0] = end(h[0], h[1], delta[0], delta[1])
        d[-1] = end(h[-1], h[-2], delta[-1], delta[-2])
    coeffs = np.empty(2 * n)
    coeffs[0], coeffs[-1] = y[0], y[-1]
    coeffs[1:-1:2] = y[:-1] + h * d[:-1] / 3.0
    coeffs[2:-1:2] = y[1:] - h * d[1:] / 3.0
    knots = np.concatenate([[x[0]] * 4, np.repeat(x[1:-1], 2), [x[-1]] * 4])
    return knots, coeffs


def table_pchip(name: str, grids: Sequence[Sequence[float]], values, *,
                periodic: Sequence[bool] | None = None) -> ca.Function:
    """A shape-preserving C1 interpolant on a rectangular grid (tensor-product PCHIP B-spline).

    Use it instead of :func:`table_1d`/:func:`table_2d` for tables with sharp breaks (stall, drag
    rise), where an interpolating cubic spline rings (overshoot, a drag coefficient dipping below
    the table minimum). The 1-D construction of :func:`pchip_coefficients` is applied along the first
    axis of ``values`` and then along the next on the resulting coefficients, so the result passes
    through every grid value and is C1 (not C2) across the nodes.

    Parameters
    ----------
    name : str
        Name of the CasADi Function.
    grids : sequence of 1-D sequences
        One strictly increasing grid per dimension (1 or 2 dimensions).
    values : array_like
        ``values[i, j]`` at ``(grids[0][i], grids[1][j])``.
    periodic : sequence of bool, optional
        Per dimension, treat the grid as one period (first and last values equal).

    Returns
    -------
    casadi.Function
        Input: the stacked point ``[x1, x2]``; output: the value. Callable from SX and MX graphs
        (wrapped with ``never_inline``). Outside the grid a CasADi B-spline returns 0: wrap or clamp
        the arguments (:func:`soft_floor`, :func:`soft_ceiling`) before the call.
    """
    values = np.asarray(values, dtype=float)
    grids = [np.asarray(g, dtype=float) for g in grids]
    periodic = [False] * len(grids) if periodic is None else list(periodic)
    if values.ndim != len(grids) or len(periodic) != len(grids) or len(grids) not in (1, 2):
        raise ValueError(f"{name}: need 1 or 2 grids matching values.ndim and periodic")
    if values.shape != tuple(g.size for g in grids):
        raise ValueError(f"{name}: values have shape {values.shape}; expected {tuple(g.size for g in grids)}")
    coeffs = values
    knots: list = [None] * len(grids)
    # Periodic axes last: the result is then, at every point of the other axes, a combination of
    # periodic C1 splines, so value and slope match at the ends everywhere (not only on the grid).
    for axis in sorted(range(len(grids)), key=lambda a: periodic[a]):
        g = grids[axis]
        moved = np.moveaxis(coeffs, axis, 0)
        cols = [pchip_coefficients(g, moved[(slice(None),) + idx], periodic=periodic[axis])
                for idx in np.ndindex(moved.shape[1:])]
        knots[axis] = cols[0][0].tolist()
        stacked = np.stack([c for _, c in cols], axis=-1).reshape((2 * g.size,) + moved.shape[1:])
        coeffs = np.moveaxis(stacked, 0, axis)
    raw = ca.Function.bspline(name + "_bspline", knots, coeffs.ravel(order="F").tolist(),
                              [3] * len(grids), 1, {})
    point = ca.MX.sym("x", len(grids))
    return ca.Function(name, [point], [raw(point)], ["x"], ["y"], {"never_inline": True})


def table_pchip_rows(name: str, grid: Sequence[float], rows, *, periodic: bool = False) -> ca.Function:
    """Several 1-D tables on one grid as one interpolant with a vector output: row ``k`` of
    ``rows`` (``(m, len(grid))``) is :func:`table_pchip` ``(name, [grid], rows[k], periodic=[periodic])``,
    with the same values (the same knots and coefficients, one basis evaluation for all ``m``).

    Returns
    -------
    casadi.Function
        Input ``x`` (scalar); output ``y`` (m,). ``never_inline``, as :func:`table_pchip`.
    """
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    g = np.asarray(grid, dtype=float)
    if rows.shape[1] != g.size:
        raise ValueError(f"{name}: rows have {rows.shape[1]} columns; expected {g.size} (the grid)")
    cols = [pchip_coefficients(g, r, periodic=periodic) for r in rows]
    coeffs = np.stack([c for _, c in cols], axis=0)                   # (m, 2 n): the output index fastest
    raw = ca.Function.bspline(name + "_bspline", [cols[0][0].tolist()], coeffs.ravel(order="F").tolist(), [3],
                              rows.shape[0], {})
    x = ca.MX.sym("x")
    return ca.Function(name, [x], [raw(x)], ["x"], ["y"], {"never_inline": True})
