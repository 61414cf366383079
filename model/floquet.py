"""Floquet analysis of linear periodic systems ``x_dot = A(t) x``, ``A(t + T) = A(t)``.

Floquet's theorem: the fundamental matrix is ``Phi(t) = P(t) exp(R t)`` with ``P`` T-periodic, so
the stability of the periodic system is that of the constant ``R``. The *monodromy matrix*
``Phi(T)`` (``Phi(0) = I``) has the *characteristic multipliers* ``mu_i`` as eigenvalues; the
*characteristic exponents* are ``lambda_i = ln(mu_i) / T``, defined only up to ``i k 2 pi / T``
(any integer k): the exponent's imaginary part (the mode's frequency) is ambiguous by multiples of
the forcing frequency ``Omega = 2 pi / T``, while its real part (the decay rate) is not.
:class:`FloquetResult` reports the *principal branch* (``Im lambda`` in ``(-pi/T, pi/T]``);
:meth:`FloquetResult.exponents_near` moves each exponent by ``i k Omega`` to the branch closest to
reference values (e.g. the poles of the azimuth-averaged model); the Hill method gives the branch
on which the Floquet mode has its energy in the lowest harmonics.

Three routes, for cross-checking each other:

- ``method="integrate"``: the matrix ODE ``Phi_dot = A(t) Phi`` integrated over one period as one
  vectorized system of n^2 equations (``scipy.integrate.solve_ivp``, DOP853 by default, tight
  tolerances);
- ``method="magnus"``: a fourth-order Magnus integrator with two Gauss points per step, a product
  of matrix exponentials (Blanes, Casas, Oteo & Ros, Phys. Rep. 470, 2009, Sec. 5.3); robust for
  stiff systems, error O(h^4);
- ``method="hill"``: harmonic balance (Hill's infinite determinant, truncated): the exponents are
  eigenvalues of the Hill matrix built from the Fourier coefficients of ``A`` (Hill 1886;
  Lazarus & Thomas, C. R. Mecanique 338, 2010), selected by the harmonic centroid of their
  eigenvectors.

Resolution limit of the monodromy route: the entries of ``Phi(T)`` carry an absolute error
``err`` (the integration tolerance ``atol + rtol ||Phi||``, at best round-off ``eps ||Phi||``), so
a multiplier below ``err`` is noise and exponents with ``Re lambda < ln(err) / T`` (about
``-28 / T`` at ``atol = 1e-12``, ``-36 / T`` at round-off) are not resolved -- fast decaying modes
such as the unsteady aerodynamic states over one rotor revolution. They are flagged in
``FloquetResult.reliable``; the Hill route does not have this limit.

Examples
--------
>>> import numpy as np
>>> from helisym.model.floquet import floquet
>>> a, q = 1.0, 0.0                        # Mathieu x'' + (a - 2 q cos 2t) x = 0 with q = 0
>>> res = floquet(lambda t: np.array([[0, 1], [-(a - 2 * q * np.cos(2 * t)), 0]]), np.pi)
>>> np.allclose(np.sort(res.exponents_near([1j, -1j]).imag), [-1, 1])
True
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import scipy.linalg as sla
from scipy.integrate import solve_ivp

__all__ = ["FloquetResult", "ExponentMatch", "floquet", "monodromy", "hill_exponents", "exponents_from_multipliers",
           "match_exponents"]

_EPS = np.finfo(float).eps


def _check_a(A_of_t: Callable, t: float) -> np.ndarray:
    a = np.atleast_2d(np.asarray(A_of_t(t), dtype=float))
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"A(t) must be a square matrix; got shape {a.shape} at t = {t}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"A(t) has non-finite entries at t = {t}")
    return a


def exponents_from_multipliers(multipliers, period: float) -> np.ndarray:
    """Principal-branch characteristic exponents ``ln(mu) / T``.

    Parameters
    ----------
    multipliers : array_like of complex
        Characteristic multipliers ``mu`` [-].
    period : float
        Period ``T`` [s].

    Returns
    -------
    ndarray of complex
        ``lambda`` [1/s] with ``Im lambda`` in ``(-pi/T, pi/T]``; ``-inf`` real part for ``mu = 0``.
    """
    mu = np.asarray(multipliers, dtype=complex)
    with np.errstate(divide="ignore"):
        return np.log(mu) / float(period)


@dataclass(frozen=True, eq=False)
class FloquetResult:
    """Characteristic multipliers and exponents of a linear periodic system.

    Attributes
    ----------
    period : float
        ``T`` [s] (or the time unit of ``A(t)``).
    multipliers : ndarray of complex, (n,)
        Eigenvalues of the monodromy matrix ``Phi(T)`` [-], sorted by decreasing modulus.
    exponents : ndarray of complex, (n,)
        ``ln(mu) / T`` on the principal branch [1/s]; same order as ``multipliers``.
    monodromy : ndarray or None
        ``Phi(T)`` from ``Phi(0) = I`` (None for the Hill method).
    method : str
        ``"integrate"``, ``"magnus"`` or ``"hill"``.
    reliable : ndarray of bool, (n,)
        Monodromy routes: the estimated exponent error ``info["exponent_error"]`` is below
        ``1e-4 max(|lambda|, 2 pi / T)`` -- False near or below the resolution floor (see the
        module notes) and for nearly defective multipliers (a double multiplier on a stability
        boundary). Hill: False where the branch selection was ambiguous.
    info : dict
        Method details: integrator statistics; the resolution floor ``floor`` [1/s] (exponents
        below it are lost) and the first-order error estimate ``exponent_error`` [1/s],
        ``err(Phi) kappa_i / (|mu_i| T)`` with ``kappa_i`` the eigenvalue condition number and
        ``err(Phi)`` the integration tolerance ``atol + rtol ||Phi||`` (round-off for Magnus, whose
        truncation error is not estimated); Hill's centroid-branch exponents ``hill_branch`` and
        ``centroid``.
    """

    period: float
    multipliers: np.ndarray
    exponents: np.ndarray
    monodromy: np.ndarray | None
    method: str
    reliable: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def frequency(self) -> float:
        """``Omega = 2 pi / T`` [rad/s]: the ambiguity of the exponents' imaginary parts."""
        return 2.0 * np.pi / self.period

    @property
    def stable(self) -> bool:
        """All multipliers strictly inside the unit circle."""
        return bool(np.all(np.abs(self.multipliers) < 1.0))

    def exponents_near(self, reference) -> np.ndarray:
        """Exponents moved by ``i k Omega`` to the branch nearest given values.

        Parameters
        ----------
        reference : complex or array_like of complex
            One value for all exponents, or one per exponent [1/s] (e.g. the poles of the
            averaged model matched to the exponents).

        Returns
        -------
        ndarray of complex
            ``lambda_i + i k_i Omega`` with ``k_i`` the integer minimizing
            ``|Im(lambda_i + i k_i Omega - reference_i)|``.
        """
        ref = np.broadcast_to(np.asarray(reference, dtype=complex), self.exponents.shape)
        k = np.round((ref.imag - self.exponents.imag) / self.frequency)
        return self.exponents + 1j * k * self.frequency


def _sorted(mu: np.ndarray) -> np.ndarray:
    return np.argsort(-np.abs(mu), kind="stable")


def monodromy(A_of_t: Callable[[float], np.ndarray], period: float, *, t0: float = 0.0,
              method: str = "DOP853", rtol: float = 1e-12, atol: float = 1e-12,
              n_steps: int | None = None, workers: int = 1) -> tuple[np.ndarray, dict[str, Any]]:
    """Monodromy matrix ``Phi(t0 + T)`` of ``Phi_dot = A(t) Phi``, ``Phi(t0) = I``.

    Parameters
    ----------
    A_of_t : callable
        ``t -> A(t)``, (n, n), periodic with period ``T``.
    period : float
        ``T`` [s].
    t0 : float, optional
        Start time [s]. The multipliers do not depend on it (the monodromy matrices from different
        ``t0`` are similar).
    method : str, optional
        A ``solve_ivp`` method (default ``"DOP853"``; ``"Radau"``, ``"BDF"`` or ``"LSODA"`` for
        stiff systems, given the exact block-diagonal sparse Jacobian ``I kron A(t)``), or
        ``"magnus"`` for the fourth-order Magnus integrator with ``n_steps`` fixed steps.
    rtol, atol : float, optional
        Tolerances of ``solve_ivp`` (relative; absolute, on entries of ``Phi`` that start at 0 or 1).
    n_steps : int, optional
        Steps of the Magnus integrator (default 200).
    workers : int, optional
        Magnus (ignored by the other methods): threads computing the steps' exponentials
        ``exp(Omega_k)`` (each from its own two evaluations of ``A``) at once; they are multiplied
        in step order, so ``Phi(T)`` is the same for any number of workers. ``A_of_t`` must then
        be safe to call from several threads (:meth:`helisym.model.linearize.PeriodicLinearModel.A`
        is: CasADi evaluates without the GIL). Default 1.

    Returns
    -------
    (ndarray, dict)
        ``Phi(T)`` and integrator statistics (``nfev``, ``n_steps``, ``method``).
    """
    period = float(period)
    if not period > 0:
        raise ValueError(f"period must be positive, got {period}")
    a0 = _check_a(A_of_t, t0)
    n = a0.shape[0]
    if method == "magnus":
        steps = 200 if n_steps is None else int(n_steps)
        if steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {steps}")
        if not isinstance(workers, (int, np.integer)) or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
        h = period / steps
        c1, c2 = 0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0

        def step(k):
            t = t0 + k * h
            a1 = np.asarray(A_of_t(t + c1 * h), dtype=float)
            a2 = np.asarray(A_of_t(t + c2 * h), dtype=float)
            om = 0.5 * h * (a1 + a2) + (np.sqrt(3.0) / 12.0) * h * h * (a2 @ a1 - a1 @ a2)
            return sla.expm(om)

        phi = np.eye(n)
        if workers == 1:
            for k in range(steps):
                phi = step(k) @ phi
        else:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(max_workers=int(workers)) as pool:
                for e_k in pool.map(step, range(steps)):            # in step order
                    phi = e_k @ phi
        return phi, {"method": "magnus", "n_steps": steps, "nfev": 2 * steps, "workers": int(workers)}

    # Phi stacked column by column (Fortran order): y = vec(Phi), y_dot = (I kron A) y, so the
    # Jacobian the implicit methods need is block diagonal -- given exactly, sparse
    def rhs(t, y):
        return (np.asarray(A_of_t(t), dtype=float) @ y.reshape(n, n, order="F")).ravel(order="F")

    kw = {}
    if method in ("Radau", "BDF", "LSODA"):
        import scipy.sparse as sp

        eye = sp.identity(n, format="csc")
        kw["jac"] = lambda t, y: sp.kron(eye, sp.csc_matrix(np.asarray(A_of_t(t), dtype=float)), format="csc")
    sol = solve_ivp(rhs, (t0, t0 + period), np.eye(n).ravel(order="F"), method=method, rtol=rtol, atol=atol,
                    dense_output=False, t_eval=[t0 + period], **kw)
    if not sol.success:
        raise RuntimeError(f"monodromy integration failed: {sol.message}")
    return sol.y[:, -1].reshape(n, n, order="F"), {"method": method, "nfev": int(sol.nfev),
                                                    "n_steps": int(sol.t.size), "rtol": rtol, "atol": atol}


def hill_exponents(A_of_t: Callable[[float], np.ndarray], period: float, *, n_harmonics: int = 10,
                   n_samples: int | None = None) -> FloquetResult:
    """Characteristic exponents by harmonic balance (truncated Hill matrix).

    With ``A(t) = sum_k A_k exp(i k w t)`` (``w = 2 pi / T``) and a Floquet solution
    ``x = exp(lambda t) sum_m c_m exp(i m w t)``, balancing harmonics gives the eigenproblem
    ``lambda c_m = sum_l (A_(m-l) - i m w delta_ml I) c_l``, ``m, l = -M..M``. Every exponent
    appears 2M + 1 times, shifted by ``i k w``; the copy whose eigenvector has its harmonic
    centroid ``sum m |c_m|^2 / sum |c_m|^2`` in ``[-1/2, 1/2)`` is kept (the best-resolved copy,
    away from the truncation). The Fourier coefficients ``A_k`` (``|k| <= 2M``) come from an FFT
    of ``A`` on ``n_samples`` equally spaced times.

    Parameters
    ----------
    A_of_t : callable
        ``t -> A(t)``, (n, n), period ``T``.
    period : float
        ``T`` [s].
    n_harmonics : int, optional
        Truncation ``M`` of the solution's harmonics. Cost: a dense eigenproblem of size
        ``n (2M + 1)``.
    n_samples : int, optional
        Samples of ``A`` over one period (default ``4M + 2``, enough for the ``A_k`` used when
        ``A`` has no harmonics above ``2M + 1``).

    Returns
    -------
    FloquetResult
        ``monodromy`` None; ``info["hill_branch"]`` the exponents on the centroid branch (for a
        constant ``A``: its eigenvalues), ``info["centroid"]`` their centroids.
    """
    period = float(period)
    if not period > 0:
        raise ValueError(f"period must be positive, got {period}")
    M = int(n_harmonics)
    if M < 0:
        raise ValueError(f"n_harmonics must be >= 0, got {M}")
    ns = 4 * M + 2 if n_samples is None else int(n_samples)
    if ns < 1:
        raise ValueError(f"n_samples must be >= 1, got {ns}")
    w = 2.0 * np.pi / period
    t = period * np.arange(ns) / ns
    samples = np.array([_check_a(A_of_t, ti) for ti in t])  # (ns, n, n)
    n = samples.shape[1]
    coef = np.fft.fft(samples, axis=0) / ns  # coef[k] = A_k for k >= 0; coef[-k] = A_-k

    def a_k(k: int) -> np.ndarray:
        if 2 * abs(k) < ns:
            return coef[k % ns]
        if 2 * abs(k) == ns:  # the Nyquist term, split evenly between +-ns/2
            return 0.5 * coef[ns // 2]
        return np.zeros((n, n), dtype=complex)  # not resolved by the sampling: taken as zero

    size = n * (2 * M + 1)
    hill = np.zeros((size, size), dtype=complex)
    harm = np.arange(-M, M + 1)
    for bi, m in enumerate(harm):
        for bj, l in enumerate(harm):
            blk = a_k(m - l)
            if m == l:
                blk = blk - 1j * m * w * np.eye(n)
            hill[bi * n:(bi + 1) * n, bj * n:(bj + 1) * n] = blk
    lam, vec = sla.eig(hill, check_finite=False)
    energy = np.abs(vec.reshape(2 * M + 1, n, size)) ** 2
    energy = energy.sum(axis=1)  # (2M+1, size)
    centroid = (harm[:, None] * energy).sum(axis=0) / energy.sum(axis=0)
    shift = 1e-6  # the interval [-1/2, 1/2) moved by a hair so that exact ties at +-1/2 pick one copy
    pick = np.flatnonzero((centroid >= -0.5 - shift) & (centroid < 0.5 - shift))
    ambiguous = pick.size != n
    if ambiguous:
        pick = np.argsort(np.abs(centroid), kind="stable")[:n]
    branch = lam[pick]
    mu = np.exp(branch * period)
    order = _sorted(mu)
    mu, branch, cen = mu[order], branch[order], centroid[pick][order]
    return FloquetResult(period, mu, exponents_from_multipliers(mu, period), None, "hill",
                         np.full(n, not ambiguous),
                         {"hill_branch": branch, "centroid": cen, "n_harmonics": M, "n_samples": ns,
                          "selection_ambiguous": ambiguous})


def floquet(A_of_t: Callable[[float], np.ndarray], period: float, *, method: str = "integrate",
            t0: float = 0.0, rtol: float = 1e-12, atol: float = 1e-12, integrator: str = "DOP853",
            n_steps: int | None = None, n_harmonics: int = 10, n_samples: int | None = None,
            workers: int = 1) -> FloquetResult:
    """Floquet analysis of ``x_dot = A(t) x`` with period ``T``.

    Parameters
    ----------
    A_of_t : callable
        ``t -> A(t)`` (n, n) [1/s], periodic with period ``T``. For a rotor in multiblade
        coordinates: ``lambda t: mb.A(Omega * t)`` with ``T = 2 pi / Omega``.
    period : float
        ``T`` [s].
    method : {"integrate", "magnus", "hill"}, optional
        Monodromy by ``solve_ivp`` (``integrator``, ``rtol``, ``atol``), by the fourth-order Magnus
        integrator (``n_steps``), or harmonic balance (``n_harmonics``, ``n_samples``; see
        :func:`hill_exponents`).
    t0 : float, optional
        Start time of the monodromy integration [s].
    rtol, atol : float, optional
        ``solve_ivp`` tolerances.
    integrator : str, optional
        ``solve_ivp`` method.
    n_steps : int, optional
        Magnus steps per period (default 200).
    n_harmonics, n_samples : int, optional
        Hill truncation and samples.
    workers : int, optional
        Magnus: threads for the steps (:func:`monodromy`); default 1.

    Returns
    -------
    FloquetResult
    """
    if method == "hill":
        return hill_exponents(A_of_t, period, n_harmonics=n_harmonics, n_samples=n_samples)
    if method not in ("integrate", "magnus"):
        raise ValueError(f"method must be 'integrate', 'magnus' or 'hill', got {method!r}")
    phi, stats = monodromy(A_of_t, period, t0=t0, method="magnus" if method == "magnus" else integrator,
                           rtol=rtol, atol=atol, n_steps=n_steps, workers=workers)
    mu, vl, vr = sla.eig(phi, left=True, right=True, check_finite=False)
    order = _sorted(mu)
    mu, vl, vr = mu[order], vl[:, order], vr[:, order]
    lam = exponents_from_multipliers(mu, period)
    # first-order error estimate (the LAPACK eigenvalue bound): |d mu| ~ err(Phi) kappa_i with
    # kappa_i = |x_i| |y_i| / |y_i^H x_i| and err(Phi) the integration error (tolerances) or round-off
    norm = np.linalg.norm(phi, 2)
    tol = (atol + rtol * norm) if method == "integrate" else 0.0  # Magnus: truncation not estimated
    err_phi = max(tol, 10.0 * _EPS * norm)
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = (np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
                 / np.abs(np.einsum("ij,ij->j", vl.conj(), vr)))
        d_lam = err_phi * kappa / (np.abs(mu) * float(period))
    d_lam = np.where(np.isfinite(d_lam), d_lam, np.inf)
    reliable = d_lam < 1e-4 * np.maximum(np.abs(lam), 2.0 * np.pi / float(period))
    stats["floor"] = float(np.log(max(err_phi, np.finfo(float).tiny)) / float(period))
    stats["exponent_error"] = d_lam
    return FloquetResult(float(period), mu, lam, phi, method, reliable, stats)


@dataclass(frozen=True, eq=False)
class ExponentMatch:
    """Characteristic exponents paired one-to-one with reference poles, modulo ``i Omega``.

    Attributes
    ----------
    reference : ndarray of complex, (k,)
        The reference poles [1/s] (e.g. of the azimuth-averaged model), in the order given.
    exponents : ndarray of complex, (k,)
        The exponent paired with each reference pole, moved by ``i j Omega`` (integer ``j``) to
        the branch nearest it [1/s].
    index : ndarray of int, (k,)
        Position of the paired exponent in the input exponents.
    difference : ndarray of complex, (k,)
        ``exponents - reference`` [1/s]: the real part is unambiguous, the imaginary part is in
        ``[-Omega/2, Omega/2]``.
    frequency : float
        ``Omega`` [rad/s], the branch spacing.
    """

    reference: np.ndarray
    exponents: np.ndarray
    index: np.ndarray
    difference: np.ndarray
    frequency: float

    @property
    def max_real_difference(self) -> float:
        """``max |Re(lambda - p)|`` [1/s]."""
        return float(np.abs(self.difference.real).max(initial=0.0))

    @property
    def max_difference(self) -> float:
        """``max |lambda - p|`` (imaginary part modulo ``Omega``) [1/s]."""
        return float(np.abs(self.difference).max(initial=0.0))


def match_exponents(exponents, reference, frequency: float, *, select=None) -> ExponentMatch:
    """Pair characteristic exponents with reference poles, comparing imaginary parts modulo ``Omega``.

    An exponent is defined only up to ``i j Omega`` (``Omega = 2 pi / T``), so the distance between
    an exponent ``lambda`` and a pole ``p`` is ``|Re(lambda - p)| + |w(Im(lambda - p))|`` with ``w``
    the wrap into ``[-Omega/2, Omega/2)``; the one-to-one pairing minimizing the total distance is
    found with the Hungarian algorithm (``scipy.optimize.linear_sum_assignment``). Equivalently the
    multipliers ``exp(lambda T)`` and ``exp(p T)`` are compared, but in exponent units, which stay
    meaningful for fast decaying modes whose multipliers are all near zero.

    Parameters
    ----------
    exponents : array_like of complex, (n,)
        Characteristic exponents [1/s] (any branch).
    reference : array_like of complex, (k,), k <= n
        Reference poles [1/s].
    frequency : float
        ``Omega = 2 pi / T`` [rad/s].
    select : array_like of bool, (n,), optional
        Exponents allowed in the pairing (e.g. ``FloquetResult.reliable``); at least ``k``.

    Returns
    -------
    ExponentMatch
    """
    from scipy.optimize import linear_sum_assignment

    lam = np.asarray(exponents, dtype=complex).ravel()
    ref = np.asarray(reference, dtype=complex).ravel()
    w = float(frequency)
    if not w > 0:
        raise ValueError(f"frequency must be positive, got {frequency}")
    pool = np.arange(lam.size) if select is None else np.flatnonzero(np.asarray(select, dtype=bool))
    if ref.size > pool.size:
        raise ValueError(f"{ref.size} reference poles but only {pool.size} exponents to pair them with")
    d = lam[pool][None, :] - ref[:, None]
    wrapped = np.mod(d.imag + 0.5 * w, w) - 0.5 * w
    cost = np.abs(d.real) + np.abs(wrapped)
    cost = np.where(np.isfinite(cost), cost, 1e300)
    rows, cols = linear_sum_assignment(cost)
    idx = np.empty(ref.size, dtype=int)
    idx[rows] = pool[cols]
    diff = lam[idx] - ref
    k = np.round(diff.imag / w)
    moved = lam[idx] - 1j * k * w
    return ExponentMatch(ref, moved, idx, moved - ref, w)
