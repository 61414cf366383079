"""Rotor-disk analyses: maps of section quantities, C_l-alpha loops, hub-moment differences.

The seed paper explains the effect of unsteady aerodynamics by the lift distribution over the disk:
contours of ``C_l M^2`` (representative of the local lift) in trim (Figs. 2, 3) and during a
response (Fig. 11), the relative difference between two models' maps, the ``C_l``-``alpha`` loop of
a section at about 79 % span over one revolution (Figs. 12, 14), and the time history of the
difference of the hub moments as a polar plot (Fig. 11, lower right).

Computing and plotting are apart: the compute functions return data (:class:`DiskMap`,
:class:`ClAlphaLoop`, :class:`MomentDifference`); the ``plot_*`` functions draw them on a given
axes (or a new one on a bare :class:`matplotlib.figure.Figure`, so they run headless), return the
artists and never call ``show()``.

Orientation of the disk plots
-----------------------------
The disk is seen **from above, nose up on the page**, as in the seed paper's figures: azimuth
``psi = 0`` over the tail (bottom of the plot), increasing counter-clockwise (the direction of
rotation of the UH-60A's main rotor seen from above), so the advancing side ``psi = 90 deg`` is on
the right (starboard) and ``psi = 180 deg`` over the nose (top). On a page, a point at radius
``r`` and azimuth ``psi`` is at ``x = r sin psi`` (right), ``y = -r cos psi`` (up) -- see
:func:`disk_xy`. On matplotlib polar axes this is ``theta_zero_location = "S"``,
``theta_direction = +1``. Blade k (1-based) of N is at ``psi_k = Omega t + 2 pi (k - 1) / N``
(``docs/conventions.md``).

Where the samples come from
---------------------------
- a state and controls held over one revolution (:func:`disk_map_from_model`): the outputs at
  ``n_azimuth`` times of one revolution, every blade contributing its azimuth; the state may also
  be given per sample (a periodic orbit) or as a function of time;
- a time response (:func:`disk_map_from_response`): at time ``t`` the N blades sit at only N
  azimuths, so the map gathers the samples of the last blade passage ``(t - T/N, t]`` (or of a
  chosen window), in which the N blades together sweep the whole disk once.
Samples of several blades at the same azimuth (within 1e-9 rad) are averaged.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from helisym.model.assembly import rotor_speed_of

__all__ = ["DiskMap", "ClAlphaLoop", "MomentDifference", "QUANTITIES", "section_quantity", "disk_xy", "disk_map",
           "disk_map_from_model", "disk_map_from_response", "relative_difference", "radial_interp",
           "cl_alpha_loop", "loop_area", "hub_moment_difference", "plot_disk", "plot_cl_alpha",
           "plot_moment_difference"]

TWO_PI = 2.0 * np.pi

#: Named section quantities: name -> (function of the outputs mapping, label, unit).
QUANTITIES: dict[str, tuple[Callable[[Mapping[str, np.ndarray]], np.ndarray], str, str]] = {
    "cl_mach2": (lambda o: np.asarray(o["cl"]) * np.asarray(o["mach"]) ** 2, "C_l M^2", "1"),
    "cl": (lambda o: np.asarray(o["cl"]), "C_l", "1"),
    "alpha": (lambda o: np.asarray(o["alpha"]), "alpha", "rad"),
    "mach": (lambda o: np.asarray(o["mach"]), "M", "1"),
}


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def section_quantity(outputs: Mapping[str, np.ndarray], quantity: str | Callable = "cl_mach2") -> tuple[np.ndarray, str, str]:
    """A section quantity from model outputs.

    Parameters
    ----------
    outputs : mapping
        Output arrays (``cl``, ``mach``, ``alpha`` ...), any leading shape.
    quantity : str or callable
        A key of :data:`QUANTITIES` (``"cl_mach2"`` = ``C_l M^2``, ``"cl"``, ``"alpha"`` [rad],
        ``"mach"``) or a function of the outputs mapping.

    Returns
    -------
    values, label, unit
    """
    if callable(quantity):
        return np.asarray(quantity(outputs), dtype=float), getattr(quantity, "__name__", "quantity"), "1"
    if quantity not in QUANTITIES:
        raise ValueError(f"unknown quantity {quantity!r}; expected one of {', '.join(QUANTITIES)} or a callable")
    fn, label, unit = QUANTITIES[quantity]
    try:
        return np.asarray(fn(outputs), dtype=float), label, unit
    except KeyError as exc:
        raise KeyError(f"quantity {quantity!r} needs output {exc.args[0]!r}; available: {', '.join(outputs)}") from None


def disk_xy(r, psi) -> tuple[np.ndarray, np.ndarray]:
    """Page coordinates of disk points seen from above, nose up: ``x = r sin psi``, ``y = -r cos psi``.

    Parameters
    ----------
    r : array_like
        Radius (any unit; ``r/R`` for the maps).
    psi : array_like
        Azimuth [rad], 0 over the tail, positive counter-clockwise seen from above.
    """
    r, psi = np.asarray(r, dtype=float), np.asarray(psi, dtype=float)
    return r * np.sin(psi), -r * np.cos(psi)


@dataclass(frozen=True)
class DiskMap:
    """A section quantity over the rotor disk.

    Attributes
    ----------
    r_over_R : numpy.ndarray, shape (n_r,)
        Station radii, increasing [-].
    psi : numpy.ndarray, shape (n_psi,)
        Azimuths in [0, 2 pi), increasing [rad].
    values : numpy.ndarray, shape (n_r, n_psi)
    name, unit : str
        What the values are (``"C_l M^2"``, ``"1"``).
    time : float or None
        Time of the map [s] (end of the sample window), if from a response.
    label : str
    """

    r_over_R: np.ndarray
    psi: np.ndarray
    values: np.ndarray
    name: str = "C_l M^2"
    unit: str = "1"
    time: float | None = None
    label: str = ""

    def __post_init__(self):
        r, p, v = (np.asarray(a, dtype=float) for a in (self.r_over_R, self.psi, self.values))
        if r.ndim != 1 or p.ndim != 1 or v.shape != (r.size, p.size):
            raise ValueError(f"values: shape {v.shape}; expected (len(r_over_R), len(psi)) = ({r.size}, {p.size})")
        if np.any(np.diff(r) <= 0) or np.any(np.diff(p) <= 0):
            raise ValueError("r_over_R and psi must be strictly increasing")
        if p.size and (p[0] < 0 or p[-1] >= TWO_PI):
            raise ValueError("psi must lie in [0, 2 pi)")
        for name, a in (("r_over_R", r), ("psi", p), ("values", v)):
            object.__setattr__(self, name, _frozen(a))

    def value(self, r, psi) -> np.ndarray:
        """Interpolated values at ``(r, psi)`` points: linear in radius, periodic linear in azimuth.

        NaN outside the station range ``[r_over_R[0], r_over_R[-1]]``.
        """
        r = np.asarray(r, dtype=float)
        psi = np.mod(np.asarray(psi, dtype=float), TWO_PI)
        r, psi = np.broadcast_arrays(r, psi)
        pc = np.concatenate([self.psi, [self.psi[0] + TWO_PI]])
        vc = np.concatenate([self.values, self.values[:, :1]], axis=1)
        pq = np.where(psi < pc[0], psi + TWO_PI, psi)
        j = np.clip(np.searchsorted(pc, pq, side="right") - 1, 0, pc.size - 2)
        w = (pq - pc[j]) / (pc[j + 1] - pc[j])
        rv = self.r_over_R
        i = np.clip(np.searchsorted(rv, r, side="right") - 1, 0, max(rv.size - 2, 0))
        if rv.size == 1:
            out = (1 - w) * vc[0, j] + w * vc[0, j + 1]
            return np.where(r == rv[0], out, np.nan)
        s = (r - rv[i]) / (rv[i + 1] - rv[i])
        lo = (1 - w) * vc[i, j] + w * vc[i, j + 1]
        hi = (1 - w) * vc[i + 1, j] + w * vc[i + 1, j + 1]
        out = (1 - s) * lo + s * hi
        return np.where((r >= rv[0]) & (r <= rv[-1]), out, np.nan)

    def resample(self, r_over_R, psi) -> "DiskMap":
        """The map on another grid (see :meth:`value`)."""
        r, p = np.asarray(r_over_R, dtype=float), np.mod(np.asarray(psi, dtype=float), TWO_PI)
        order = np.argsort(p)
        p = p[order]
        vals = self.value(r[:, None], p[None, :])
        return DiskMap(r, p, vals, self.name, self.unit, self.time, self.label)

    def xy(self) -> tuple[np.ndarray, np.ndarray]:
        """Page coordinates of the grid (n_r, n_psi), see :func:`disk_xy`."""
        return disk_xy(self.r_over_R[:, None], self.psi[None, :])


def disk_map(values, t, r_over_R, rotor_speed: float, *, n_blades: int | None = None, name: str = "C_l M^2",
             unit: str = "1", time: float | None = None, label: str = "", psi_tol: float = 1e-9) -> DiskMap:
    """Gather section values of all blades at their azimuths into a disk map.

    Parameters
    ----------
    values : array_like, shape (n_t, n_r, n_blades)
        Section values at the sample times (blade k in column k, 0-based).
    t : array_like, shape (n_t,)
        Sample times [s].
    r_over_R : array_like, shape (n_r,)
        Station radii [-].
    rotor_speed : float
        ``Omega`` [rad/s]; blade k is at ``Omega t + 2 pi k / n_blades`` (k 0-based).
    n_blades : int, optional
        Default: the last dimension of ``values``.
    psi_tol : float
        Samples closer in azimuth than this [rad] are averaged.

    Returns
    -------
    DiskMap
    """
    v = np.asarray(values, dtype=float)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if v.ndim != 3 or v.shape[0] != t.size:
        raise ValueError(f"values: shape {v.shape}; expected (n_t = {t.size}, n_r, n_blades)")
    nb = v.shape[2] if n_blades is None else int(n_blades)
    if nb != v.shape[2]:
        raise ValueError(f"values hold {v.shape[2]} blades; n_blades = {nb}")
    psi = np.mod(rotor_speed * t[:, None] + TWO_PI * np.arange(nb)[None, :] / nb, TWO_PI).ravel()   # (n_t*nb,)
    psi = np.where(psi >= TWO_PI - psi_tol, 0.0, psi)
    samples = v.transpose(1, 0, 2).reshape(v.shape[1], -1)                                           # (n_r, n_t*nb)
    order = np.argsort(psi, kind="stable")
    psi, samples = psi[order], samples[:, order]
    # group equal azimuths
    new = np.concatenate([[True], np.diff(psi) > psi_tol])
    gid = np.cumsum(new) - 1
    ng = int(gid[-1]) + 1
    counts = np.bincount(gid, minlength=ng)
    sums = np.zeros((samples.shape[0], ng))
    np.add.at(sums.T, gid, samples.T)
    psi_g = np.bincount(gid, weights=psi, minlength=ng) / counts
    return DiskMap(np.asarray(r_over_R, dtype=float), psi_g, sums / counts, name, unit, time, label)


def _outputs_over(model, ys, us, ts, p=None) -> dict[str, np.ndarray]:
    m = ts.size
    if p is None:
        fo = model.outputs
        res = fo.map(m)(ys.T, us.T, ts[None, :])
    else:      # at the given density and speed of sound, not the model's configured altitude
        fo = model.outputs_p
        res = fo.map(m)(ys.T, us.T, ts[None, :], np.repeat(np.asarray(p, dtype=float).reshape(-1, 1), m, axis=1))
    res = res if isinstance(res, (list, tuple)) else [res]
    out = {}
    for i, k in enumerate(fo.name_out()):
        r, c = fo.size_out(i)
        out[k] = np.array(res[i]).reshape(r, m, c).transpose(1, 0, 2)
    return out


def disk_map_from_model(model, y, u, *, t0: float = 0.0, n_azimuth: int = 72, quantity: str | Callable = "cl_mach2",
                        label: str = "", p=None) -> DiskMap:
    """Disk map over one revolution from the model's outputs.

    Parameters
    ----------
    model : HelicopterModel
        Needs ``outputs(y, u, t)`` with section arrays (n_stations x n_blades), ``stations.r_over_R``
        and ``aircraft.main_rotor`` (rotor speed, blade count).
    y : array_like (n,), (n_azimuth, n) or callable
        The state: held fixed (a trim state in multiblade coordinates, whose periodic content is
        then ignored), given at each sample time (a periodic orbit), or ``y(t)``.
    u : array_like (4,)
        Blade pitch [rad].
    t0 : float
        First sample time [s]; samples at ``t0 + j T / n_azimuth``, ``T = 2 pi / Omega``.
    n_azimuth : int
        Samples over the revolution; every blade contributes, so the map has ``n_azimuth``
        azimuths when ``n_azimuth`` is a multiple of the blade count (duplicates averaged).
    quantity : str or callable
        See :func:`section_quantity`.
    p : array_like, optional
        The model parameters ``[rho, a_sound, ...]`` of the flight condition (a trim's ``p``);
        default the model's configured altitude (``model.p0``).
    """
    mr = model.aircraft.main_rotor
    omega = rotor_speed_of(model, p)
    nb = int(mr.n_blades)
    ts = t0 + (TWO_PI / omega) * np.arange(int(n_azimuth)) / int(n_azimuth)
    n = model.f.size1_in(0)
    if callable(y):
        ys = np.array([np.asarray(y(tk), dtype=float).ravel() for tk in ts])
    else:
        ys = np.asarray(y, dtype=float)
        ys = np.tile(ys.ravel(), (ts.size, 1)) if ys.ndim == 1 else ys
    if ys.shape != (ts.size, n):
        raise ValueError(f"y: shape {ys.shape}; expected ({n},) or ({ts.size}, {n})")
    us = np.tile(np.asarray(u, dtype=float).ravel(), (ts.size, 1))
    out = _outputs_over(model, ys, us, ts, p)
    vals, name, unit = section_quantity(out, quantity)
    return disk_map(vals, ts, model.stations.r_over_R, omega, n_blades=nb, name=name, unit=unit, label=label)


def disk_map_from_response(response, t: float, *, quantity: str | Callable = "cl_mach2",
                           window: str | float = "passage", align: str = "trailing", label: str | None = None) -> DiskMap:
    """Disk map of a time response around time ``t`` from the blades' azimuths.

    Parameters
    ----------
    response : TimeResponse
        With section outputs (``cl``, ``mach`` ...), ``rotor_speed``, ``n_blades``, ``r_over_R``.
    t : float
        Time of the map [s].
    quantity : str or callable
        See :func:`section_quantity`.
    window : "passage", "revolution" or float
        Samples used: one blade passage ``T / N`` (the N blades sweep the disk once), one
        revolution ``T`` (each azimuth seen by every blade, averaged), or a duration [s].
    align : {"trailing", "centered"}
        Window ``(t - W, t]`` (the latest value at each azimuth) or ``(t - W/2, t + W/2]``.
    """
    om, nb = response.rotor_speed, response.n_blades
    if om is None or nb is None or response.r_over_R is None:
        raise ValueError("the response has no rotor data (rotor_speed, n_blades, r_over_R)")
    period = TWO_PI / om
    w = {"passage": period / nb, "revolution": period}.get(window, window) if isinstance(window, str) else float(window)
    if isinstance(w, str):
        raise ValueError(f"window must be 'passage', 'revolution' or a duration [s], got {window!r}")
    if align == "trailing":
        lo, hi = t - w, t
    elif align == "centered":
        lo, hi = t - w / 2, t + w / 2
    else:
        raise ValueError(f"align must be 'trailing' or 'centered', got {align!r}")
    eps = 1e-9 * max(1.0, abs(t))
    sel = (response.t > lo + eps) & (response.t <= hi + eps)
    if response.t[0] > lo + eps + 1e-9 * period or response.t[-1] < hi - eps - 1e-9 * period:
        raise ValueError(f"the window ({lo:.6g}, {hi:.6g}] s is not inside the response's "
                         f"[{response.t[0]:.6g}, {response.t[-1]:.6g}] s")
    if sel.sum() < 2:
        raise ValueError(f"only {int(sel.sum())} output time(s) in the window ({lo:.6g}, {hi:.6g}] s; "
                         f"simulate with a finer dt_out")
    vals, name, unit = section_quantity({k: v[sel] for k, v in response.outputs.items() if v.ndim == 3}, quantity)
    return disk_map(vals, response.t[sel], response.r_over_R, om, n_blades=nb, name=name, unit=unit, time=float(t),
                    label=response.label if label is None else label)


def relative_difference(a: DiskMap, b: DiskMap, *, normalize: str = "pointwise", floor: float = 0.05,
                        label: str = "") -> DiskMap:
    """Relative difference ``(a - b) / |b|`` of two disk maps (seed paper Figs. 2, 3, 11).

    Parameters
    ----------
    a, b : DiskMap
        ``b`` is the reference (e.g. quasi-steady), ``a`` the compared map (unsteady); ``b`` is
        resampled onto ``a``'s grid if they differ.
    normalize : {"pointwise", "max"}
        Divide by ``|b|`` at each point (NaN where ``|b| < floor * max|b|``, to keep the near-zero
        lift of the root and reverse-flow region from dominating), or by ``max|b|`` over the disk.
    floor : float
        Fraction of ``max|b|`` below which the pointwise difference is masked.

    Returns
    -------
    DiskMap
        Dimensionless (multiply by 100 for percent).
    """
    if a.r_over_R.shape != b.r_over_R.shape or a.psi.shape != b.psi.shape or not (
            np.allclose(a.r_over_R, b.r_over_R, rtol=0, atol=1e-12) and np.allclose(a.psi, b.psi, rtol=0, atol=1e-9)):
        b = b.resample(a.r_over_R, a.psi)
    ref = np.abs(b.values)
    big = np.nanmax(ref)
    if not big > 0:
        raise ValueError("the reference map is zero everywhere")
    d = a.values - b.values
    if normalize == "pointwise":
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.where(ref >= floor * big, d / ref, np.nan)
    elif normalize == "max":
        out = d / big
    else:
        raise ValueError(f"normalize must be 'pointwise' or 'max', got {normalize!r}")
    return DiskMap(a.r_over_R, a.psi, out, f"relative difference of {a.name}", "1", a.time, label)


def radial_interp(values, r_stations, r: float, *, axis: int = -1) -> np.ndarray:
    """Values at radius ``r`` from the stations: shape-preserving cubic (PCHIP) in radius.

    Parameters
    ----------
    values : array_like
        Values with the stations along ``axis``.
    r_stations : array_like
        Station radii, increasing [-].
    r : float
        Radius [-] within the stations (no extrapolation).
    """
    from scipy.interpolate import PchipInterpolator

    rs = np.asarray(r_stations, dtype=float)
    if not rs[0] <= r <= rs[-1]:
        raise ValueError(f"r/R = {r} is outside the stations [{rs[0]:.4f}, {rs[-1]:.4f}]")
    return PchipInterpolator(rs, np.asarray(values, dtype=float), axis=axis)(r)


def loop_area(x, y) -> float:
    """Signed area of the closed polygon through ``(x, y)`` (shoelace), positive counter-clockwise.

    The polygon is closed from the last point back to the first (a repeated closing point adds
    nothing). For a smooth loop the polygon is inscribed, so its area converges to the loop's at
    second order in the sample spacing: for an ellipse sampled at N uniform steps of its phase the
    ratio is exactly ``sin(2 pi / N) / (2 pi / N)`` (1.3e-3 low at N = 72, 5.1e-5 at N = 360).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@dataclass(frozen=True)
class ClAlphaLoop:
    """``C_l`` against ``alpha`` of one section over (about) one revolution.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times [s].
    psi : numpy.ndarray
        Azimuth of the blade at the samples [rad], unwrapped (increasing).
    alpha : numpy.ndarray
        Section angle of attack [rad].
    cl : numpy.ndarray
        Section lift coefficient [-].
    r_over_R : float
    blade : int
        1-based.
    label : str
    """

    t: np.ndarray
    psi: np.ndarray
    alpha: np.ndarray
    cl: np.ndarray
    r_over_R: float
    blade: int = 1
    label: str = ""

    def __post_init__(self):
        for name in ("t", "psi", "alpha", "cl"):
            object.__setattr__(self, name, _frozen(np.ravel(getattr(self, name))))

    @property
    def area(self) -> float:
        """Signed area of the loop in the (alpha [rad], C_l) plane; positive counter-clockwise.

        A lift lagging the angle of attack, ``C_l = k (alpha - alpha_0)`` delayed by a phase
        ``phi``, traces a counter-clockwise ellipse of area ``pi k A^2 sin(phi)`` for an
        ``alpha`` amplitude ``A``; the sampled loop is the inscribed polygon (see
        :func:`loop_area` for its accuracy).
        """
        return loop_area(self.alpha, self.cl)


def cl_alpha_loop(response, t_start: float, *, r_over_R: float = 0.79, blade: int = 1, revolutions: float = 1.0,
                  label: str | None = None) -> ClAlphaLoop:
    """The ``C_l``-``alpha`` loop of a section during a response (seed paper Figs. 12, 14).

    Parameters
    ----------
    response : TimeResponse
        With ``alpha`` and ``cl`` outputs, ``rotor_speed`` and ``r_over_R``.
    t_start : float
        Start of the loop [s]; samples on ``[t_start, t_start + revolutions T]``.
    r_over_R : float
        Section radius [-] (default 0.79, the seed paper's "about 79 % span"); interpolated
        between the stations by :func:`radial_interp`.
    blade : int
        Blade number, 1-based.
    revolutions : float
        Length of the loop in revolutions.
    """
    if "alpha" not in response.outputs or "cl" not in response.outputs:
        raise ValueError("the response has no section outputs alpha and cl (simulate with outputs=True)")
    if response.rotor_speed is None or response.r_over_R is None:
        raise ValueError("the response has no rotor data (rotor_speed, r_over_R)")
    nb = response.outputs["alpha"].shape[2]
    if not 1 <= blade <= nb:
        raise ValueError(f"blade must be in 1..{nb}, got {blade}")
    t_end = t_start + revolutions * TWO_PI / response.rotor_speed
    eps = 1e-9 * max(1.0, abs(t_end))
    if response.t[0] > t_start + eps or response.t[-1] < t_end - eps:
        raise ValueError(f"the loop [{t_start:.6g}, {t_end:.6g}] s is not inside the response's "
                         f"[{response.t[0]:.6g}, {response.t[-1]:.6g}] s")
    sel = (response.t >= t_start - eps) & (response.t <= t_end + eps)
    a = radial_interp(response.outputs["alpha"][sel, :, blade - 1], response.r_over_R, r_over_R, axis=1)
    c = radial_interp(response.outputs["cl"][sel, :, blade - 1], response.r_over_R, r_over_R, axis=1)
    t = response.t[sel]
    psi = response.rotor_speed * t + TWO_PI * (blade - 1) / nb
    return ClAlphaLoop(t, psi, a, c, float(r_over_R), blade, response.label if label is None else label)


@dataclass(frozen=True)
class MomentDifference:
    """Difference of the rotor hub moments of two responses over time (seed paper Fig. 11).

    Attributes
    ----------
    t : numpy.ndarray
        Times [s].
    roll, pitch : numpy.ndarray
        Roll (x_b) and pitch (y_b) moment differences ``a - b`` [N m].
    about : str
        ``"hub"`` or ``"cg"``.
    """

    t: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    about: str = "hub"
    label: str = ""

    def __post_init__(self):
        for name in ("t", "roll", "pitch"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def magnitude(self) -> np.ndarray:
        """``|(dL, dM)|`` [N m]."""
        return np.hypot(self.roll, self.pitch)

    @property
    def angle(self) -> np.ndarray:
        """Direction ``atan2(dM, dL)`` [rad] from the +roll axis toward the +pitch axis.

        In the third quadrant (between 180 and 270 deg) the compared model gives both less
        rolling and less pitching moment than the reference.
        """
        return np.arctan2(self.pitch, self.roll)


def hub_moment_difference(a, b, *, about: str = "hub", label: str = "") -> MomentDifference:
    """Rotor moment of response ``a`` minus that of response ``b``, roll and pitch components.

    Parameters
    ----------
    a, b : TimeResponse
        With outputs ``rotor_moment_b`` (about the CG, body axes) and, for ``about="hub"``,
        ``rotor_force_b`` and ``hub_position_b``. ``b`` is interpolated (linearly) onto ``a``'s
        times within their common span.
    about : {"hub", "cg"}
        Moment about the hub centre ``M_hub = M_cg - r_hub x F`` or about the CG.
    """
    def moment(r):
        if "rotor_moment_b" not in r.outputs:
            raise ValueError("the responses need the output rotor_moment_b (simulate with outputs=True)")
        m = np.asarray(r.outputs["rotor_moment_b"])
        if about == "hub":
            if r.hub_position_b is None or "rotor_force_b" not in r.outputs:
                raise ValueError("about='hub' needs rotor_force_b and the hub position")
            m = m - np.cross(r.hub_position_b, np.asarray(r.outputs["rotor_force_b"]))
        elif about != "cg":
            raise ValueError(f"about must be 'hub' or 'cg', got {about!r}")
        return m

    ma, mb = moment(a), moment(b)
    lo, hi = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    sel = (a.t >= lo - 1e-12) & (a.t <= hi + 1e-12)
    if sel.sum() < 1:
        raise ValueError(f"the responses do not overlap in time ([{a.t[0]}, {a.t[-1]}] and [{b.t[0]}, {b.t[-1]}] s)")
    t = a.t[sel]
    mb_t = np.column_stack([np.interp(t, b.t, mb[:, i]) for i in range(3)])
    d = ma[sel] - mb_t
    return MomentDifference(t, d[:, 0], d[:, 1], about, label)


# ---- plots ----------------------------------------------------------------------------------------
def _new_axes(polar: bool = False, figsize=(5.5, 5.0)):
    from matplotlib.figure import Figure

    return Figure(figsize=figsize).add_subplot(projection="polar" if polar else None)


def _closed(disk: DiskMap) -> tuple[np.ndarray, np.ndarray]:
    """Grid closed in azimuth (first column repeated at psi + 2 pi)."""
    return (np.concatenate([disk.psi, [disk.psi[0] + TWO_PI]]),
            np.concatenate([disk.values, disk.values[:, :1]], axis=1))


def plot_disk(disk: DiskMap, ax=None, *, levels: int | Sequence[float] = 12, cmap: str = "viridis",
              colorbar: bool = True, lines: bool = True, outline: bool = True, title: str | None = None,
              percent: bool = False, label_azimuths: bool = True) -> dict[str, Any]:
    """Contour plot of a disk map, seen from above, nose up (azimuth 0 over the tail, bottom; CCW).

    Parameters
    ----------
    disk : DiskMap
    ax : matplotlib Axes, optional
        Polar axes (set to ``theta_zero_location "S"``, direction +1) or Cartesian axes (drawn at
        ``x = r sin psi``, ``y = -r cos psi``, equal aspect). Default: new polar axes.
    levels : int or sequence
        Contour levels.
    colorbar : bool
        Add a colour bar.
    lines : bool
        Overlay contour lines.
    outline : bool
        Draw the rotor circle ``r/R = 1``.
    percent : bool
        Show the values times 100 (relative differences in percent).

    Returns
    -------
    dict
        ``ax``, ``contour`` (QuadContourSet), ``lines`` (or None), ``colorbar`` (or None),
        ``outline`` (Line2D or None).
    """
    if ax is None:
        ax = _new_axes(polar=True)
    psi_c, vals = _closed(disk)
    vals = vals * (100.0 if percent else 1.0)
    vals = np.ma.masked_invalid(vals)
    polar = getattr(ax, "name", "") == "polar"
    art: dict[str, Any] = {"ax": ax, "lines": None, "colorbar": None, "outline": None}
    if polar:
        ax.set_theta_zero_location("S")
        ax.set_theta_direction(1)
        P, R = np.meshgrid(psi_c, disk.r_over_R)
        art["contour"] = ax.contourf(P, R, vals, levels=levels, cmap=cmap)
        if lines:
            art["lines"] = ax.contour(P, R, vals, levels=art["contour"].levels, colors="k", linewidths=0.4)
        ax.set_ylim(0.0, 1.0)
        if outline:
            th = np.linspace(0, TWO_PI, 241)
            (art["outline"],) = ax.plot(th, np.ones_like(th), "k-", lw=0.8)
        if label_azimuths:
            ax.set_xticks(np.radians([0, 90, 180, 270]))
            ax.set_xticklabels(["0°\ntail", "90°\nadv.", "180°\nnose", "270°\nret."], fontsize="small")
            ax.tick_params(axis="x", pad=1)
        ax.set_yticklabels([])
    else:
        X, Y = disk_xy(disk.r_over_R[:, None], psi_c[None, :])
        art["contour"] = ax.contourf(X, Y, vals, levels=levels, cmap=cmap)
        if lines:
            art["lines"] = ax.contour(X, Y, vals, levels=art["contour"].levels, colors="k", linewidths=0.4)
        if outline:
            th = np.linspace(0, TWO_PI, 241)
            (art["outline"],) = ax.plot(*disk_xy(1.0, th), "k-", lw=0.8)
        ax.set_aspect("equal")
        ax.set_xlabel("y/R (starboard)")
        ax.set_ylabel("-x/R (nose up)")
        if label_azimuths:
            ax.annotate("nose", (0, 1.02), ha="center", va="bottom", fontsize="small")
            ax.annotate("tail", (0, -1.02), ha="center", va="top", fontsize="small")
    if colorbar:
        # clear of the azimuth labels (pad), short enough not to crowd the next panel
        art["colorbar"] = ax.figure.colorbar(art["contour"], ax=ax, shrink=0.75, pad=0.12, fraction=0.05,
                                             label=f"{disk.name}{' [%]' if percent else ''}")
    ax.set_title(title if title is not None else (disk.label or disk.name) +
                 (f", t = {disk.time:g} s" if disk.time is not None else ""), fontsize="medium", pad=14, wrap=True)
    return art


def plot_cl_alpha(loops, ax=None, *, labels: Sequence[str] | None = None, alpha_unit: str = "deg",
                  styles: Sequence[Mapping] | None = None, legend: bool = True) -> dict[str, Any]:
    """Overlay C_l-alpha loops (e.g. quasi-steady and unsteady; seed paper Figs. 12, 14).

    Parameters
    ----------
    loops : ClAlphaLoop or sequence of them
    alpha_unit : {"deg", "rad"}

    Returns
    -------
    dict
        ``ax``, ``lines`` (label -> Line2D), ``starts`` (label -> Line2D marker at the first sample).
    """
    from helisym.analysis.inputs import convert

    if isinstance(loops, ClAlphaLoop):
        loops = [loops]
    loops = list(loops)
    labels = list(labels) if labels is not None else [lp.label or f"loop {i + 1}" for i, lp in enumerate(loops)]
    if len(labels) != len(loops):
        raise ValueError(f"{len(labels)} labels for {len(loops)} loops")
    if ax is None:
        ax = _new_axes()
    art: dict[str, Any] = {"ax": ax, "lines": {}, "starts": {}}
    for i, (lab, lp) in enumerate(zip(labels, loops)):
        kw = dict(styles[i]) if styles is not None else {}
        a = convert(lp.alpha, "rad", alpha_unit)
        (ln,) = ax.plot(np.append(a, a[0]), np.append(lp.cl, lp.cl[0]), label=lab, **kw)
        art["lines"][lab] = ln
        (art["starts"][lab],) = ax.plot(a[:1], lp.cl[:1], "o", color=ln.get_color(), ms=4)
    ax.set_xlabel(f"alpha [{alpha_unit}]")
    ax.set_ylabel("C_l")
    ax.grid(True, alpha=0.3)
    if loops:
        ax.set_title(f"r/R = {loops[0].r_over_R:.2f}")
    if legend:
        ax.legend(fontsize="small")
    return art


def plot_moment_difference(diff: MomentDifference, ax=None, *, unit: str = "N*m", color_by_time: bool = True,
                           cmap: str = "viridis") -> dict[str, Any]:
    """Polar plot of the hub-moment difference vector over time (seed paper Fig. 11, lower right).

    The angle is measured from the +roll-moment axis (right) toward the +pitch-moment axis (up):
    a point in the third quadrant means less rolling and less pitching moment than the reference.

    Returns
    -------
    dict
        ``ax``, ``line`` (the trajectory), ``points`` (PathCollection coloured by time, or None),
        ``colorbar`` (or None).
    """
    from helisym.analysis.inputs import convert

    if ax is None:
        ax = _new_axes(polar=True)
    mag = convert(diff.magnitude, "N*m", unit)
    (line,) = ax.plot(diff.angle, mag, "-", lw=0.8, color="0.4")
    art: dict[str, Any] = {"ax": ax, "line": line, "points": None, "colorbar": None}
    if color_by_time:
        art["points"] = ax.scatter(diff.angle, mag, c=diff.t, cmap=cmap, s=8, zorder=3)
        art["colorbar"] = ax.figure.colorbar(art["points"], ax=ax, shrink=0.75, pad=0.12, fraction=0.05, label="t [s]")
    if getattr(ax, "name", "") == "polar":
        ax.set_xticks(np.radians([0, 90, 180, 270]))
        ax.set_xticklabels(["+roll", "+pitch", "-roll", "-pitch"])
    ax.set_title(f"moment difference about the {diff.about} [{unit}]", fontsize="medium", pad=14)
    return art
