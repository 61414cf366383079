"""Benchmark cases of the submodels, run by ``benchmarks/run.py`` (``make bench``).

Each case is a class; ``run.py`` instantiates it (the set-up is not timed), times ``run()`` (the
helisym operation) and ``baseline()`` (a reference implementation of the same computation,
measured in the same process and run), prints their medians and the ratio baseline/helisym, then
the lines of ``notes()``. The notes are computed after the timings: agreement between the two
results (so that a fast wrong answer shows) and, where useful, a split of the helisym time.

Cases (figures recorded in ``docs/performance.md``):

- ``modal_4``, ``modal_16``: the UH-60A blade modal analysis (``modal_analysis``: assembly,
  Jacobi-scaled symmetric ``eigh``, labels) against the same assembly followed by the
  non-symmetric route ``scipy.linalg.eig(M^-1 K)``;
- ``ln_jacobian``: the exact symbolic Jacobian of the Leishman-Nguyen section Function at the
  seed paper's 20 unsteady sections (5 stations x 4 blades) against central finite differences
  of the same Function, all perturbed points in one mapped call;
- ``airfoil_map``: the blended SC1095/SC1094R8 coefficient Function mapped over 32 stations x
  4 blades against a Python loop calling the same Function once per station and blade;
- ``peters_he_jacobian``: the exact Jacobian of the 6-state Peters-He derivative with respect to
  all its inputs against central finite differences (one mapped call);
- ``refine_derivatives``: what the maneuver refinement evaluates at each point of an optimum --
  the averaged model's body accelerations, kept rotor rates and power with their derivatives and
  the rates' Jacobian (``helisym.maneuver.replay._QuasiStaticAveraged``, one Jacobian of the rates
  and one gradient of the power) -- on the small quasi-steady model, against each row set
  differentiated on its own (the form before issue 13's change).

BLAS threads: the dense problems here are small (at most 99 x 99), and on a 2-core machine shared
with other work OpenBLAS' default threading made the 99-DOF ``eigh`` up to 100 times slower
(116 ms against 1 ms). This module therefore sets ``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS``
and ``MKL_NUM_THREADS`` to 1 before numpy is imported, unless they are already set: run
``OPENBLAS_NUM_THREADS=2 make bench`` to time the default threaded BLAS instead.

No case asserts anything about time.
"""
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import math  # noqa: E402
import time  # noqa: E402

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402

import helisym  # noqa: E402
from helisym.model import airfoil as af  # noqa: E402
from helisym.model import blade as bl  # noqa: E402
from helisym.model import inflow as inf  # noqa: E402
from helisym.model import unsteady_airfoil as ua  # noqa: E402
from timing import median_time  # noqa: E402




def _ms(t: float) -> str:
    return f"{t * 1e3:.3g} ms"


def _steps(z0: np.ndarray, floor: float) -> np.ndarray:
    """Central-difference steps, 1e-6 relative with an absolute floor (as in the tests)."""
    return 1e-6 * np.maximum(floor, np.abs(z0))


def _stacked(fn: ca.Function) -> tuple[ca.Function, ca.Function, int, int]:
    """All inputs of ``fn`` stacked in one vector z, all outputs in one vector y: (g, J, n_z, n_y)."""
    ins = [ca.SX.sym(fn.name_in(i), fn.size1_in(i)) for i in range(fn.n_in())]
    z = ca.vertcat(*ins)
    y = ca.vertcat(*[ca.vec(o) for o in fn.call(ins)])
    g = ca.Function("g", [z], [y])
    jac = ca.Function("jac_g", [z], [ca.jacobian(y, z)])
    return g, jac, z.shape[0], y.shape[0]


def _fd_points(z0: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Columns z0 + h_j e_j, then z0 - h_j e_j, for every point (columns of z0) and every input j.

    ``z0`` and ``h`` are (n_z, n_pts); the result is (n_z, 2 n_pts n_z), columns ordered point
    first, then perturbed input.
    """
    n_z, n_pts = z0.shape
    steps = np.einsum("ip,ij->ipj", h, np.eye(n_z))          # [i, p, j] = h[i, p] if i == j
    plus = (z0[:, :, None] + steps).reshape(n_z, n_pts * n_z)
    minus = (z0[:, :, None] - steps).reshape(n_z, n_pts * n_z)
    return np.concatenate([plus, minus], axis=1)


def _fd_jacobians(values: np.ndarray, h: np.ndarray, n_pts: int) -> np.ndarray:
    """Central differences from the outputs at ``_fd_points``: (n_pts, n_y, n_z)."""
    n_y = values.shape[0]
    n_z = h.shape[0]
    plus = values[:, : n_pts * n_z].reshape(n_y, n_pts, n_z)
    minus = values[:, n_pts * n_z:].reshape(n_y, n_pts, n_z)
    return ((plus - minus) / (2.0 * h.T[None, :, :])).transpose(1, 0, 2)


# ------------------------------------------------------------------------------------------------
# (1) Blade modal analysis
# ------------------------------------------------------------------------------------------------

class _ModalAnalysis:
    n_elements = 4
    n_modes = 5

    def __init__(self) -> None:
        self.rotor = helisym.load_aircraft().main_rotor
        self.omega = self.rotor.rotor_speed
        self.what = f"UH-60A blade modal analysis, {self.n_elements} elements, {self.n_modes} modes"
        self.baseline_what = "same assembly + scipy.linalg.eig(M^-1 K) (non-symmetric)"
        self.reference = bl.modal_analysis(self.rotor, self.omega, n_elements=self.n_elements, n_modes=self.n_modes)
        self.full_index = self.reference.layout.full_index

    def run(self):
        return bl.modal_analysis(self.rotor, self.omega, n_elements=self.n_elements, n_modes=self.n_modes)

    def _matrices(self):
        # The assembly is helisym's own (private) one, so that the two sides differ only in the
        # eigen-solution: the symmetric generalized problem against the non-symmetric route.
        m_full, k_full, _, _ = bl._assemble(self.rotor, self.omega, 0.0, self.n_elements)
        ix = np.ix_(self.full_index, self.full_index)
        return m_full[ix], k_full[ix]

    def baseline(self):
        m, k = self._matrices()
        lam, x = scipy.linalg.eig(np.linalg.solve(m, k))
        order = np.argsort(lam.real)[: self.n_modes]
        lam, x = lam[order].real, x[:, order].real
        x = x / np.sqrt(np.einsum("ij,ik,kj->j", x, m, x))   # mass-normalized, X^T M X = I
        return np.sqrt(np.clip(lam, 0.0, None)), x

    def notes(self) -> list[str]:
        m, k = self._matrices()
        lam_all = scipy.linalg.eig(np.linalg.solve(m, k), right=False)
        freq, _ = self.baseline()
        ref = self.reference.frequencies
        d = 1.0 / np.sqrt(np.diag(m))
        t_asm = median_time(self._matrices, repeats=5, min_time=0.02)
        t_eigh = median_time(lambda: scipy.linalg.eigh(d[:, None] * k * d[None, :], d[:, None] * m * d[None, :]), repeats=5, min_time=0.02)
        t_eig = median_time(lambda: scipy.linalg.eig(np.linalg.solve(m, k)), repeats=5, min_time=0.02)
        return [
            f"{m.shape[0]} free DOFs; helisym split: assembly {_ms(t_asm)}, scaled eigh {_ms(t_eigh)} "
            f"(the eig route alone {_ms(t_eig)})",
            f"frequencies of the two routes agree to {np.max(np.abs(freq / ref - 1)):.1e} (relative, "
            f"{self.n_modes} modes); largest imaginary part of the eig route's eigenvalues "
            f"{np.max(np.abs(lam_all.imag)) / np.max(np.abs(lam_all.real)):.1e} of the largest",
        ]


class ModalAnalysis4(_ModalAnalysis):
    n_elements = 4


class ModalAnalysis16(_ModalAnalysis):
    n_elements = 16


# ------------------------------------------------------------------------------------------------
# (2) Exact Jacobian of the Leishman-Nguyen section Function
# ------------------------------------------------------------------------------------------------

class LeishmanNguyenJacobian:
    """Jacobian of all outputs (x_dot[8], C_N, C_M, C_C, C_l, C_d) w.r.t. all inputs
    (x[8], alpha, q, mach, speed, chord) at 20 sections (the seed paper's 5 stations x 4 blades)."""

    n_stations, n_blades = 5, 4
    what = "Leishman-Nguyen SC1095 section: exact Jacobian at 20 sections (5 x 4 blades)"
    baseline_what = "central differences of the same Function, one mapped call"

    def __init__(self) -> None:
        t0 = time.perf_counter()
        f = ua.build_section_function("SC1095", lift_slope="table")
        self.g, jac, self.n_z, self.n_y = _stacked(f)
        n = self.n_stations * self.n_blades
        self.jac_map = jac.map(n)
        self.t_build = time.perf_counter() - t0
        self.n = n
        self.g_map = self.g.map(2 * self.n_z * n)
        # Forward flight, mu = 0.3, Omega R = 221 m/s, a = 334 m/s: section speed and Mach vary
        # around the azimuth; states near their steady values.
        rng = np.random.default_rng(0)
        r = np.repeat(np.linspace(0.45, 0.95, self.n_stations), self.n_blades)
        psi = np.tile(np.arange(self.n_blades) * math.pi / 2 + 0.4, self.n_stations)
        speed = 221.0 * (r + 0.3 * np.sin(psi))
        alpha = np.radians(6.0) + 0.03 * np.cos(psi)
        x = alpha[None, :] + 0.01 * rng.standard_normal((8, n))
        self.z0 = np.vstack([x, alpha, 0.01 * np.sin(psi), speed / 334.0, speed, np.full(n, 0.527)])
        self.h = _steps(self.z0, 1.0)
        self.points = _fd_points(self.z0, self.h)

    def run(self):
        return np.array(self.jac_map(self.z0))

    def baseline(self):
        values = np.array(self.g_map(self.points))
        return _fd_jacobians(values, self.h, self.n)

    def notes(self) -> list[str]:
        exact = self.run().reshape(self.n_y, self.n, self.n_z).transpose(1, 0, 2)
        fd = self.baseline()
        err = np.max(np.abs(exact - fd) / (1.0 + np.abs(exact)))
        return [
            f"{self.n_y} outputs x {self.n_z} inputs per section; {2 * self.n_z} perturbed evaluations "
            f"per section; symbolic Jacobian built once in {_ms(self.t_build)} (not timed)",
            f"max abs(J - J_fd) / (1 + abs(J)) = {err:.1e} (steps 1e-6 relative)",
        ]


# ------------------------------------------------------------------------------------------------
# (3) Airfoil coefficients mapped over stations and blades
# ------------------------------------------------------------------------------------------------

class AirfoilMap:
    """Blended SC1095/SC1094R8 coefficients of the UH-60A blade at 32 Gauss stations x 4 blades."""

    n_stations, n_blades = 32, 4
    what = "blended airfoil coefficients, 32 stations x 4 blades, one mapped call"
    baseline_what = "Python loop, one call of the same Function per station and blade"

    def __init__(self) -> None:
        rotor = helisym.load_aircraft().main_rotor
        self.f = af.build_spanwise_function(rotor.airfoil_sections)
        n = self.n_stations * self.n_blades
        self.f_map = self.f.map(n)
        xg, _ = np.polynomial.legendre.leggauss(self.n_stations)
        r0 = rotor.root_cutout / rotor.radius
        r = r0 + (1.0 - r0) * (xg + 1.0) / 2.0
        psi = np.arange(self.n_blades) * math.pi / 2 + 0.3
        rr, pp = np.meshgrid(r, psi, indexing="ij")             # (stations, blades)
        speed = 221.0 * (rr + 0.3 * np.sin(pp))                 # mu = 0.3: reverse flow inboard near 270 deg
        alpha = np.radians(8.0) * (1.0 - rr) + np.radians(2.0) * np.cos(pp)
        alpha = np.where(speed < 0.0, math.pi - alpha, alpha)   # reverse-flow sections see ~180 deg
        self.alpha = alpha.ravel()[None, :]
        self.mach = (np.abs(speed) / 334.0).ravel()[None, :]
        self.r = rr.ravel()[None, :]

    def run(self):
        return [np.array(o) for o in self.f_map(self.alpha, self.mach, self.r)]

    def baseline(self):
        f = self.f
        out = np.empty((3, self.alpha.shape[1]))
        for i in range(self.n_stations):
            for j in range(self.n_blades):
                k = i * self.n_blades + j
                cl, cd, cm = f(self.alpha[0, k], self.mach[0, k], self.r[0, k])
                out[0, k], out[1, k], out[2, k] = float(cl), float(cd), float(cm)
        return out

    def notes(self) -> list[str]:
        mapped = np.vstack(self.run())
        looped = self.baseline()
        return [
            f"{self.alpha.shape[1]} sections, Mach {self.mach.min():.2f}-{self.mach.max():.2f}; "
            f"mapped and looped results differ by {np.max(np.abs(mapped - looped)):.1e}",
        ]


# ------------------------------------------------------------------------------------------------
# (4) Exact Jacobian of the Peters-He state derivative
# ------------------------------------------------------------------------------------------------

class PetersHeJacobian:
    """d x_dot / d (x, tau, mu, lambda_f, Omega) of the seed paper's 6-state Peters-He model."""

    what = "Peters-He 6-state x_dot: exact Jacobian w.r.t. (x, tau, mu, lambda_f, Omega)"
    baseline_what = "central differences of the same Function, one mapped call"

    def __init__(self) -> None:
        model = inf.build_inflow("peters_he")
        n = model.size
        p = ca.SX.sym("p", 2 * n + 3)
        x_dot = model.derivative(p[:n], p[n:2 * n], p[2 * n], p[2 * n + 1], p[2 * n + 2])[0]
        self.g = ca.Function("g", [p], [x_dot])
        self.jac = ca.Function("jac_g", [p], [ca.jacobian(x_dot, p)])
        self.n_z, self.n_y = p.shape[0], n
        # forward flight, mu = 0.22, lambda_f = 0.012, Omega = 27 rad/s; mean inflow 0.05
        rng = np.random.default_rng(3)
        x0 = np.r_[0.05 / math.sqrt(3.0), 0.004 * rng.standard_normal(n - 1)]
        t0 = np.r_[0.006, 5e-4 * rng.standard_normal(n - 1)]
        self.z0 = np.r_[x0, t0, 0.22, 0.012, 27.0][:, None]
        self.h = _steps(self.z0, 0.01)
        self.points = _fd_points(self.z0, self.h)
        self.g_map = self.g.map(self.points.shape[1])

    def run(self):
        return np.array(self.jac(self.z0))

    def baseline(self):
        return _fd_jacobians(np.array(self.g_map(self.points)), self.h, 1)[0]

    def notes(self) -> list[str]:
        exact, fd = self.run(), self.baseline()
        return [
            f"{self.n_y} x {self.n_z} Jacobian at one point (one rotor); {2 * self.n_z} perturbed evaluations",
            f"max abs(J - J_fd) / max abs(J) = {np.max(np.abs(exact - fd)) / np.max(np.abs(exact)):.1e}",
        ]


class RefineDerivatives:
    """The refinement's per-point derivatives of the averaged model (see the module docstring)."""

    def __init__(self) -> None:
        import importlib

        from helisym.maneuver import averaged_model
        from helisym.maneuver.reduced import _exact_terms, averaged_power, reduced_model

        replay = importlib.import_module("helisym.maneuver.replay")
        m = helisym.build_model(aero="quasi_steady", n_modes=3, n_elements=2, n_aero_stations=8)
        rm = reduced_model(averaged_model(m), grid_kn=(0.0, 20.0, 40.0, 60.0), rotor="quasi_static")
        p = rm.equilibria[0].p
        self.fine = replay._QuasiStaticAveraged(rm, p, workers=1)
        mm = rm.source
        lay = mm.states
        y, u = ca.MX.sym("y", lay.size), ca.MX.sym("u", 4)
        yd = mm.f(y, u, ca.DM(p))
        body = [lay.index(n) for n in replay._BODY_NAMES]
        yb = y[body]
        a = ca.vertcat(yd[body[0:6]] - _exact_terms(yb[0:3], yb[3:6], yb[6:9], rm.inertia), yd[self.fine.kept],
                       averaged_power(mm)(y, u, ca.DM(p)))
        self.direct = ca.Function("direct", [y, u], [a, ca.jacobian(a, y), ca.jacobian(a, u), ca.jacobian(yd, y),
                                                     ca.jacobian(yd, u)])
        eq = rm.equilibria[1]
        self.x, self.u = eq.x, eq.u
        self.what = (f"maneuver refinement's derivatives at one point ({mm.n_states}-state averaged model, "
                     f"{mm.n_azimuth} azimuths): one Jacobian of the rates, one gradient of the power")
        self.baseline_what = "each row set differentiated on its own"

    def run(self):
        return self.fine._j(self.x, self.u)

    def baseline(self):
        return self.direct(self.x, self.u)

    def notes(self) -> list[str]:
        diff = max(float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / max(1.0, float(np.max(np.abs(np.asarray(b)))))
                   for a, b in zip(self.run(), self.baseline()))
        return [f"largest difference of the outputs, relative to each one's largest entry: {diff:.1e}"]


CASES = {
    "modal_4": ModalAnalysis4,
    "modal_16": ModalAnalysis16,
    "ln_jacobian": LeishmanNguyenJacobian,
    "airfoil_map": AirfoilMap,
    "peters_he_jacobian": PetersHeJacobian,
    "refine_derivatives": RefineDerivatives,
}
