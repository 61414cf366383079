"""Linear models of the helicopter: exact A, B on a periodic orbit, multiblade, averaged, Floquet.

:func:`linearize` differentiates the model's ``f_p(y, u, t, p)`` at azimuth samples of a periodic
orbit ``y(psi)`` (the trimmed state), ``A(psi) = df/dy``, ``B(psi) = df/du``, by CasADi's exact AD
(``method="exact"``, the model's structured Jacobian ``f_p.jacobian()``) or by central finite
differences of the same Function evaluated in one batched (mapped) call
(``method="finite_difference"``, the seed paper's way, for comparison). The rotor modal
coordinates are already multiblade coordinates in the model's state; the unsteady airfoil states
are per blade (rotating frame, seed paper Eq. 11) and are transformed here to multiblade
coordinates *in the equations* (rate terms included) by
:func:`helisym.model.linear.multiblade`. The constant-coefficient model is the azimuth average
of the transformed matrices (the rule and the grid are those of ``multiblade``: the periodic
trapezoidal rule, exact for every harmonic below the number of samples). ``azimuth=`` returns the
transformed model frozen at one azimuth instead. :func:`periodic_linearization` keeps the
periodic matrices for a Floquet analysis (:meth:`PeriodicLinearModel.floquet`).

Coordinates of the unsteady airfoil states (``unsteady_coordinates``). The model carries the
deficits ``delta = x - o(y, u, t)`` of the Leishman-Nguyen states ``x`` (``model/rotor.py``,
"Deficit states"; ``o`` is the model output ``ln_offset``). ``"deficit"`` (default) linearizes in
the model's own coordinates; ``"leishman_nguyen"`` changes to ``x`` itself at each azimuth, before
the multiblade transformation and the average (:func:`leishman_nguyen_transform`): the
coordinates in which the seed paper's Eq. (24), ``x_dot = 0``, is the quasi-static elimination of
the airfoil states (``docs/linear.md``, condensation). The change is a periodic (Lyapunov)
transformation of the periodic system: the Floquet exponents are the same in both.

Mode identification by family: the model's layout lumps the blade modal coordinates into one
group ``rotor``; :func:`state_families` splits them into ``flap``, ``lag`` and ``torsion`` by the
blade mode labels (``model.modes.labels``), and :func:`linearize` hands that mapping to the
:class:`~helisym.model.linear.LinearModel` (``families``), which identifies poles with it.
"""
from __future__ import annotations

import re
import weakref
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from helisym.model.linear import LinearModel, MultibladeModel, _sub_layout, layout_from_names, multiblade
from helisym.model.assembly import rotor_speed_of
from helisym.model.layout import Layout
from helisym.model.mbc import mbc_names

__all__ = ["jacobian_functions", "state_jacobians", "state_families", "linearize", "periodic_linearization",
           "PeriodicLinearModel", "RIGID_BODY_OUTPUTS", "DEFAULT_N_PSI_PER_BLADE"]

#: Coordinates of the unsteady airfoil states in the linear model (module docstring).
UNSTEADY_COORDINATES = ("deficit", "leishman_nguyen")
#: Azimuth step [rad] of the central differences of ``y_of_psi`` when no rate of the orbit is given.
ORBIT_RATE_STEP = 1e-4

_UNSTEADY = re.compile(r"^x(\d+)_b(\d+)_s(\d+)$")
#: Default azimuth samples of the average per blade (see :func:`periodic_linearization`).
DEFAULT_N_PSI_PER_BLADE = 32
#: Default outputs of :func:`linearize`: the rigid-body states (identity rows of ``C``).
RIGID_BODY_OUTPUTS = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi")


# ----------------------------------------------------------------------------------------------
# Jacobians
# ----------------------------------------------------------------------------------------------
#: The Functions this module derives from a model (Jacobians, their maps, the Leishman-Nguyen
#: offsets), built once per model and owned here, not written into the model: ``id(model)`` ->
#: dict, each entry dropped when its model is garbage-collected.
_DERIVED: dict[int, dict] = {}


def _derived(model) -> dict:
    """This module's cache of Functions derived from ``model``."""
    key = id(model)
    cache = _DERIVED.get(key)
    if cache is None:
        cache = _DERIVED[key] = {}
        weakref.finalize(model, _DERIVED.pop, key, None)
    return cache


def jacobian_functions(model) -> ca.Function:
    """``(y, u, t, p) -> (A, B)``, the exact Jacobians of ``model.f_p`` (built once per model).

    Uses the model's structured Jacobian ``model.f_p.jacobian()`` (about 4 times faster than
    ``ca.jacobian`` of a call of the mapped graph, measured on the 218-state model). Its nominal
    output argument is used by the derivative (the model's rate solve reuses it), so it is given
    the value of ``f_p`` at the point, evaluated in the same Function.
    """
    cache = _derived(model)
    if "exact" not in cache:
        jf = model.f_p.jacobian()
        y = ca.MX.sym("y", model.n_states)
        u = ca.MX.sym("u", 4)
        t = ca.MX.sym("t")
        p = ca.MX.sym("p", model.f_p.size1_in(3))
        out = jf(y, u, t, p, model.f_p(y, u, t, p))
        cache["exact"] = ca.Function("jac_f", [y, u, t, p], [out[0], out[1]], ["y", "u", "t", "p"], ["A", "B"])
    return cache["exact"]


def state_jacobians(model, y, u, t: float, *, p=None, method: str = "exact", step: float = 1e-6):
    """``A = df/dy`` and ``B = df/du`` at one point.

    Parameters
    ----------
    model : HelicopterModel
    y : array_like
        State (model layout).
    u : array_like
        Blade pitch ``[theta_0, theta_1s, theta_1c, theta_t]`` [rad].
    t : float
        Time [s] (blade-1 azimuth ``Omega t``).
    p : array_like, optional
        ``[rho, a_sound]`` [kg/m^3, m/s]; default ``model.p0`` (the configuration's altitude).
    method : {"exact", "finite_difference"}
        Exact AD, or central differences with steps ``step * max(1, |x|)`` evaluated in one
        mapped call of ``f_p`` (``2 (n + 4)`` evaluations on two threads). The truncation error
        is ``O(h^2 f''')`` and the round-off ``O(eps |f| / h)``; with ``h = 1e-6`` both are near
        ``1e-9`` of a row's scale for this model (measured: ``tests/analysis/test_linearize.py``).
    step : float, optional
        Relative step ``h`` of the finite differences.

    Returns
    -------
    (ndarray, ndarray)
        ``A`` (n, n) [1/s in the state units] and ``B`` (n, 4).
    """
    y = np.asarray(y, float).ravel()
    u = np.asarray(u, float).ravel()
    p = np.asarray(model.p0 if p is None else p, float).ravel()
    if y.size != model.n_states or u.size != 4:
        raise ValueError(f"y has {y.size} entries and u {u.size}; expected {model.n_states} and 4")
    if method == "exact":
        a, b = jacobian_functions(model)(y, u, t, p)
        return np.array(a), np.array(b)
    if method != "finite_difference":
        raise ValueError(f"method must be 'exact' or 'finite_difference', got {method!r}")
    if not step > 0:
        raise ValueError(f"step must be positive, got {step}")
    n, m = y.size, u.size
    hy = step * np.maximum(1.0, np.abs(y))
    hu = step * np.maximum(1.0, np.abs(u))
    k = np.arange(n)
    ys = np.repeat(y[:, None], 2 * (n + m), axis=1)
    us = np.repeat(u[:, None], 2 * (n + m), axis=1)
    ys[k, 2 * k] += hy
    ys[k, 2 * k + 1] -= hy
    j = np.arange(m)
    us[j, 2 * (n + j)] += hu
    us[j, 2 * (n + j) + 1] -= hu
    cache = _derived(model)
    fmap = cache.get(("fd", n + m))
    if fmap is None:
        fmap = cache[("fd", n + m)] = model.f_p.map(2 * (n + m), "thread", 2)
    vals = np.array(fmap(ys, us, t, p))
    d = (vals[:, 0::2] - vals[:, 1::2]) / (2 * np.concatenate([hy, hu]))
    return d[:, :n], d[:, n:]


# ----------------------------------------------------------------------------------------------
# Leishman-Nguyen coordinates of the unsteady states
# ----------------------------------------------------------------------------------------------
def ln_offset_functions(model) -> ca.Function:
    """``(y, u, t, y_dot) -> (o, K, L, K_dot, L_dot)``: the offsets of the Leishman-Nguyen states and
    their derivatives, exact (built once per model).

    ``o`` is the model output ``ln_offset`` (``x = delta + o``, stacked like the unsteady states
    of the layout: blade, station, state), ``K = do/dy`` and ``L = do/du`` its Jacobians (the
    columns of ``K`` at the unsteady states are zero: ``o`` does not depend on them) and
    ``K_dot``, ``L_dot`` their time derivatives along a motion ``(y(t), t)`` with rate ``y_dot``,
    ``dK/dt = (d/dy K) y_dot + dK/dt|_y`` (CasADi forward AD of the Jacobians: second
    derivatives of the station kinematics, no airfoil tables involved).

    Raises
    ------
    ValueError
        If the model has no ``ln_offset`` output (quasi-steady aerodynamics).
    """
    cache = _derived(model)
    if "ln_offset" not in cache:
        fo = model.outputs
        if "ln_offset" not in fo.name_out():
            raise ValueError(f"the model's outputs have no 'ln_offset' (aero={model.config.aero!r}); "
                             "Leishman-Nguyen coordinates need the unsteady aerodynamic model")
        ins = fo.mx_in()
        ex = fo.call(ins)
        y, u, t = (ins[fo.index_in(k)] for k in ("y", "u", "t"))
        o = ca.vec(ex[fo.index_out("ln_offset")])
        k_mat, l_mat = ca.jacobian(o, y), ca.jacobian(o, u)
        y_dot = ca.MX.sym("y_dot", y.sparsity())
        kl = ca.horzcat(k_mat, l_mat)
        kl_dot = ca.reshape(ca.jtimes(ca.vec(kl), ca.vertcat(y, t), ca.vertcat(y_dot, 1)), kl.shape)
        n = y.numel()
        cache["ln_offset"] = ca.Function("ln_offset_jacobians", [y, u, t, y_dot],
                                         [o, k_mat, l_mat, kl_dot[:, :n], kl_dot[:, n:]],
                                         ["y", "u", "t", "y_dot"], ["o", "K", "L", "K_dot", "L_dot"])
    return cache["ln_offset"]


def leishman_nguyen_transform(A, B, C, K, L, K_dot, L_dot, unsteady):
    """Linear equations in Leishman-Nguyen coordinates from those in deficit coordinates.

    With ``xi = [y_o; delta]`` the model's state (``unsteady`` the indices of ``delta``) and
    ``x = delta + o(y, u, t)``, the perturbations about a motion obey ``z = T(t) xi + E L(t) u``
    with ``z = [y_o; x]``, ``T = I + E K`` (``E`` places rows at ``unsteady``; ``K E = 0`` since
    ``o`` does not depend on ``delta``, so ``T^-1 = I - E K``). Differentiating along the motion for
    a constant input ``u``, ``z_dot = E (K_dot xi + L_dot u) + T (A xi + B u)`` and
    ``xi = T^-1 (z - E L u)`` give::

        A_z = (E K_dot + T A) T^-1,      B_z = T B + E L_dot - A_z E L,
        C_z = C T^-1,                    D_z = -C T^-1 E L = -C E L.

    ``B_z`` and ``D_z`` are the derivatives at fixed ``z`` (the Leishman-Nguyen states held),
    ``A_z`` is similar to ``A`` up to the ``K_dot`` term of a time-varying ``T``: a periodic
    ``T`` leaves the Floquet exponents unchanged. For a time-varying input the exact equations
    have an extra ``E L u_dot`` (the states ``x`` of the model jump with a pitch step, because its
    deficit equations leave out pilot control rates, ``model/rotor.py``); it is left out.

    Parameters
    ----------
    A, B, C : ndarray
        ``(n, n)``, ``(n, m)``, ``(p, n)`` in deficit coordinates [1/s, ...].
    K, L : ndarray
        ``do/dy`` (``(n_u, n)``), ``do/du`` (``(n_u, m)``).
    K_dot, L_dot : ndarray
        Their time derivatives along the motion [1/s].
    unsteady : array_like of int
        The ``n_u`` indices of the deficit states in ``xi``, in the row order of ``o``.

    Returns
    -------
    (ndarray, ndarray, ndarray, ndarray)
        ``A_z``, ``B_z``, ``C_z``, ``D_z`` (same state order and names as the input).
    """
    idx = np.asarray(unsteady, dtype=int)
    m = np.array(A, dtype=float)
    m[idx] += K @ A + K_dot
    a_z = m - m[:, idx] @ K
    b_z = np.array(B, dtype=float)
    b_z[idx] += K @ B + L_dot
    b_z -= a_z[:, idx] @ L
    c = np.asarray(C, dtype=float)
    c_z = c - c[:, idx] @ K
    d_z = -c[:, idx] @ L
    return a_z, b_z, c_z, d_z


# ----------------------------------------------------------------------------------------------
# State families
# ----------------------------------------------------------------------------------------------
def state_families(model, *, detail: bool = False) -> dict[str, str]:
    """Physical family of each blade modal coordinate of the model's state, by blade mode label.

    The model names the multiblade modal coordinates of blade mode ``"flap 2"``
    ``q_flap2_<c>`` and their rates ``q_flap2_<c>_dot`` (``c`` in ``0, 1c, 1s, ..., d``,
    :func:`helisym.model.mbc.mbc_names`), all in the layout group ``rotor``. Their family is the
    first word of the mode label (``flap``, ``lag``, ``torsion``: the dominant kinetic-energy
    share of the mode, :func:`helisym.model.blade.modal_analysis`). The other states keep their
    layout groups (``rigid_body``, ``inflow``, ``unsteady_aero``, ``tail``), which
    :class:`~helisym.model.linear.LinearModel` uses for states without a family.

    Parameters
    ----------
    model : HelicopterModel
    detail : bool, optional
        Give the mode label itself (``"flap 2"``) instead of its family (``"flap"``).

    Returns
    -------
    dict
        ``{state name: family}`` for every state of the ``rotor`` group.

    Raises
    ------
    ValueError
        If a state of the ``rotor`` group does not belong to any mode label (the naming scheme of
        :func:`helisym.model.assembly.state_layout` changed).
    """
    nb = model.aircraft.main_rotor.n_blades
    coords = mbc_names(nb)
    by_name: dict[str, str] = {}
    for label in model.modes.labels:
        slug = label.replace(" ", "")
        fam = label if detail else label.split()[0]
        for c in coords:
            by_name[f"q_{slug}_{c}"] = fam
            by_name[f"q_{slug}_{c}_dot"] = fam
    out: dict[str, str] = {}
    missing = []
    for name, group in zip(model.states.names, model.states.groups):
        if group != "rotor":
            continue
        if name in by_name:
            out[name] = by_name[name]
        else:
            missing.append(name)
    if missing:
        raise ValueError(f"rotor states {missing[:6]} match no blade mode label of {list(model.modes.labels)} "
                         "(expected q_<label without spaces>_<coordinate>[_dot])")
    return out


def _unsteady_blades(states: Layout):
    """Per-blade index lists of the unsteady states, same quantity order on every blade."""
    per_blade: dict[int, list[tuple[int, int, int]]] = {}
    for idx, name in enumerate(states.names):
        mt = _UNSTEADY.match(name)
        if mt:
            i, k, s = (int(g) for g in mt.groups())
            per_blade.setdefault(k, []).append((s, i, idx))
    if not per_blade:
        return [], []
    blades = [[idx for _, _, idx in sorted(per_blade[k])] for k in sorted(per_blade)]
    names = [f"x{i}_s{s}" for s, i, _ in sorted(per_blade[min(per_blade)])]
    return blades, names


# ----------------------------------------------------------------------------------------------
# Periodic linear model
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PeriodicLinearModel:
    """The linearized helicopter on a periodic orbit, in multiblade coordinates.

    ``z_dot = A(psi) z + B(psi) u``, ``y = C(psi) z`` with ``psi = Omega t`` the azimuth of blade
    1: the rotating-frame Jacobians of the model with the per-blade unsteady states transformed to
    multiblade coordinates (:func:`helisym.model.linear.multiblade`); without per-blade
    states (quasi-steady aerodynamics) the model's own Jacobians, whose rotor states are already
    multiblade coordinates.

    Attributes
    ----------
    rotor_speed : float
        ``Omega`` [rad/s].
    n_blades : int
    states, inputs, outputs : Layout
        Of the multiblade model.
    families : mapping
        ``{state name: family}`` (:func:`state_families`).
    psi : ndarray
        Azimuth grid of the average [rad].
    A_psi : ndarray, (n_psi, n, n)
        ``A`` on the grid.
    operating_point : mapping
        Linearization method, grid, aerodynamics, airspeed, trim controls, stick mixing.
    multiblade_model : MultibladeModel or None
        The transformation (None without per-blade states).
    D_avg : ndarray or None
        Azimuth average of the feedthrough (nonzero only for outputs at unsteady states in
        Leishman-Nguyen coordinates; None: zero).
    """

    rotor_speed: float
    n_blades: int
    states: Layout
    inputs: Layout
    outputs: Layout
    families: Mapping[str, str]
    psi: np.ndarray
    A_psi: np.ndarray
    B_avg: np.ndarray
    C_avg: np.ndarray
    operating_point: Mapping[str, Any]
    multiblade_model: MultibladeModel | None = field(repr=False)
    _A_fn: Callable = field(repr=False)
    _B_fn: Callable = field(repr=False)
    _C_fn: Callable = field(repr=False)
    _period: list = field(default_factory=list, repr=False)
    D_avg: np.ndarray | None = None
    _D_fn: Callable | None = field(default=None, repr=False)
    _rebuild: Callable | None = field(default=None, repr=False)
    _reduce: Callable | None = field(default=None, repr=False)

    @property
    def n_states(self) -> int:
        """Number of states of the periodic linear model."""
        return self.states.size

    def A(self, psi: float) -> np.ndarray:
        """``A`` at azimuth ``psi`` [rad] (an exact Jacobian there, then the transformation) [1/s]."""
        return self._A_fn(float(psi))

    def B(self, psi: float) -> np.ndarray:
        """``B`` at azimuth ``psi`` [rad]."""
        return self._B_fn(float(psi))

    def C(self, psi: float) -> np.ndarray:
        """``C`` at azimuth ``psi`` [rad]."""
        return self._C_fn(float(psi))

    def D(self, psi: float) -> np.ndarray:
        """``D`` at azimuth ``psi`` [rad] (zero but for outputs at Leishman-Nguyen states)."""
        if self._D_fn is None:
            return np.zeros((self.outputs.size, self.inputs.size))
        return self._D_fn(float(psi))

    def with_unsteady_coordinates(self, coordinates: str) -> "PeriodicLinearModel":
        """The same periodic model with the unsteady states in ``coordinates`` (``"deficit"`` or
        ``"leishman_nguyen"``, :func:`periodic_linearization`), reusing the rotating-frame
        Jacobians already computed (only the offsets' Jacobians are new)."""
        if coordinates == self.operating_point.get("unsteady_coordinates"):
            return self
        if self._rebuild is None:
            raise ValueError("this model has no unsteady states to change coordinates of")
        return self._rebuild(coordinates)

    def reduced_order(self, *, coordinates: str = "leishman_nguyen", max_condition: float = 1e12) -> LinearModel:
        """The seed paper's Eq. (24) on the periodic model: the per-blade unsteady airfoil states
        held quasi-static on the blades at each azimuth, then the azimuth average.

        At each grid azimuth the rotating-frame equations (in ``coordinates``) are condensed,
        ``x_dot = 0`` for every blade's unsteady states (:func:`helisym.model.linear.condense`
        formulas; in Leishman-Nguyen coordinates ``A22`` is block diagonal, one 8 x 8 block per
        station and blade), and the reduced matrices -- whose states are all fixed-frame -- are
        averaged on the grid of :meth:`averaged`. Quasi-static on the blades is the seed paper's
        condition for its per-blade states (Eq. 11); condensing before averaging keeps the
        azimuth variation of the airfoil time constants (``c / U`` with ``U`` between
        ``Omega r - V`` and ``Omega r + V``), which an average-then-condense loses in forward flight
        (``docs/linear.md``, condensation).

        Parameters
        ----------
        coordinates : {"leishman_nguyen", "deficit"}, optional
            The states held quasi-static: the Leishman-Nguyen states (Eq. 24) or the model's deficits.
        max_condition : float, optional
            Largest accepted condition number of ``A22`` at any azimuth.

        Returns
        -------
        LinearModel
            The model's states without the unsteady ones (the quasi-steady model's layout), the
            inputs and outputs of this model; ``operating_point`` gains ``condensed_states``
            (the per-blade names) and ``condensation_frame = "rotating, per azimuth"``.
        """
        if self._reduce is None:
            raise ValueError("this model has no unsteady states to condense")
        return self._reduce(coordinates, max_condition)

    def _d_avg(self) -> np.ndarray:
        return np.zeros((self.outputs.size, self.inputs.size)) if self.D_avg is None else np.array(self.D_avg)

    def averaged(self, *, stride: int = 1) -> LinearModel:
        """The constant-coefficient model: azimuth averages of ``A``, ``B``, ``C`` on the grid.

        Parameters
        ----------
        stride : int, optional
            Average ``A`` over every ``stride``-th grid point only (``B`` and ``C`` stay the
            full-grid averages): ``stride=2`` gives the half-grid model whose poles, compared with
            the full grid's, show whether the average has converged (at no extra Jacobian).
        """
        stride = int(stride)
        if stride < 1 or self.psi.size % stride:
            raise ValueError(f"stride must divide the {self.psi.size} grid points, got {stride}")
        op = dict(self.operating_point)
        op["model"] = "azimuth average"
        op["n_psi_average"] = int(self.psi.size // stride)
        return LinearModel(self.A_psi[::stride].mean(axis=0), self.B_avg, self.C_avg, self._d_avg(), self.states,
                           self.inputs, self.outputs, op, dict(self.families))

    def frozen(self, psi: float) -> LinearModel:
        """The model frozen at azimuth ``psi`` [rad] (multiblade coordinates, rate terms included)."""
        op = dict(self.operating_point)
        op["model"] = "frozen azimuth"
        op["azimuth_rad"] = float(psi)
        return LinearModel(self.A(psi), self.B(psi), self.C(psi), self.D(psi), self.states, self.inputs,
                           self.outputs, op, dict(self.families))

    def period(self, *, rtol: float = 1e-8, psi0: float = 0.3702) -> float:
        """Smallest period of ``A(psi)`` [s] among ``2 pi / (k Omega)``, ``k = N, N/2, 1``.

        On a trimmed orbit built from one reference blade (all blades identical), the multiblade
        matrices repeat every blade passage, ``2 pi / N`` -- except that the differential
        coordinate of an even N changes sign then, so the period is ``2 pi / (N / 2)``; a
        general orbit has ``2 pi``. Each candidate ``tau`` is accepted if
        ``max |A(psi0 + Omega tau) - A(psi0)| <= rtol max |A(psi0)|`` at the (generic) azimuth
        ``psi0`` [rad]; the result is cached.
        """
        if self._period:
            return self._period[0]
        a0 = self.A(psi0)
        scale = np.abs(a0).max()
        nb = self.n_blades
        ks = [nb] + ([nb // 2] if nb % 2 == 0 and nb > 2 else [])
        tau = 2 * np.pi / self.rotor_speed
        for k in ks:
            cand = 2 * np.pi / (k * self.rotor_speed)
            if np.abs(self.A(psi0 + self.rotor_speed * cand) - a0).max() <= rtol * scale:
                tau = cand
                break
        self._period.append(tau)
        return tau

    def floquet(self, *, method: str = "magnus", n_steps: int = 64, period: float | None = None,
                workers: int | None = None, **kwargs):
        """Floquet analysis of ``z_dot = A(Omega t) z`` (:func:`helisym.model.floquet.floquet`).

        Parameters
        ----------
        method : {"magnus", "integrate", "hill"}, optional
            Default the fourth-order Magnus integrator (a product of matrix exponentials: stable
            on the stiff unsteady-aerodynamic states), with exact Jacobians at its two Gauss
            points per step (``2 n_steps`` Jacobians).
        n_steps : int, optional
            Magnus steps over one period.
        period : float, optional
            Period [s]; default :meth:`period` (the shortest verified one, so the exponents are
            defined modulo ``2 pi i / period``).
        workers : int, optional
            Magnus: threads evaluating the steps (Jacobians and exponentials) at once
            (:func:`helisym.model.floquet.monodromy`; the result does not depend on it). Default:
            the cores this process may use, at most 4.
        **kwargs
            Passed on to ``floquet``.

        Returns
        -------
        FloquetResult
        """
        from helisym.model.floquet import floquet

        tau = self.period() if period is None else float(period)
        om = self.rotor_speed
        if method == "magnus":
            from helisym.model.parallel import available_cores

            kwargs["workers"] = available_cores(4) if workers is None else workers
        return floquet(lambda t: self.A(om * t), tau, method=method, n_steps=n_steps, **kwargs)


def _operating_point(model, trim, method: str, n_psi: int, p=None) -> dict[str, Any]:
    from helisym.model.controls import mixing_matrix

    op: dict[str, Any] = {"method": method, "n_psi": int(n_psi), "aero": model.config.aero,
                          "n_states_model": int(model.n_states),
                          "rotor_speed_rad_s": rotor_speed_of(model, p),
                          "stick_mixing_rad_per_m": mixing_matrix(model.aircraft.controls).tolist()}
    if trim is not None:
        c = trim.condition
        op.update({"airspeed_m_s": float(c.airspeed), "airspeed_kn": float(c.airspeed_kn),
                   "turn_rate_rad_s": float(c.turn_rate), "flight_path_angle_rad": float(c.flight_path_angle),
                   "trim_controls_rad": {k: float(v) for k, v in trim.controls.items()},
                   "trim_attitude_rad": {k: float(v) for k, v in trim.attitude.items()},
                   "rho_kg_m3": float(trim.p[model.parameter_layout.index("rho")]), "max_trim_residual": float(trim.max_residual)})
    return op


def periodic_linearization(model, trim=None, *, y_of_psi: Callable | None = None, u=None, p=None,
                           method: str = "exact", n_psi: int | None = None,
                           outputs: Sequence[str] = RIGID_BODY_OUTPUTS, unsteady_coordinates: str = "deficit",
                           y_rate_of_psi: Callable | None = None) -> PeriodicLinearModel:
    """The periodic linear model about an orbit, in multiblade coordinates.

    Parameters
    ----------
    model : HelicopterModel
    trim : TrimResult, optional
        Gives ``y_of_psi = trim.periodic_state``, ``u = trim.u`` and ``p = trim.p``.
    y_of_psi : callable, optional
        ``psi [rad] -> y`` on the periodic orbit (blade 1 at ``psi``), instead of ``trim``.
    u : array_like, optional
        Controls ``[theta_0, theta_1s, theta_1c, theta_t]`` [rad].
    p : array_like, optional
        ``[rho, a_sound]`` [kg/m^3, m/s] (default ``trim.p``, else ``model.p0``).
    method : {"exact", "finite_difference"}
    n_psi : int, optional
        Azimuth samples of the average (default :data:`DEFAULT_N_PSI_PER_BLADE` ``N = 128`` for
        four blades). The multiblade matrices of identical blades on a trimmed orbit carry
        harmonics at multiples of N/2 per rev only (N/2: the differential coordinate changes sign
        from blade to blade), and the periodic trapezoidal rule on ``n_psi`` points aliases the
        harmonics of ``n_psi``/rev onto the mean. In forward flight those harmonics decay slowly
        -- the airfoil tables are interpolated linearly, so ``A(psi)`` jumps where a section
        crosses a breakpoint and its harmonics fall off only like ``1/h`` -- and the average
        converges like ``1/n_psi`` at worst (the measured convergence of the poles in n_psi:
        ``docs/linear.md``, generated by ``docs/gen_linear.py``). Compare with
        ``PeriodicLinearModel.averaged(stride=2)``.
    outputs : sequence of str
        State names observed by ``C`` (identity rows), default the rigid-body states.
    unsteady_coordinates : {"deficit", "leishman_nguyen"}
        States of the unsteady airfoil model: the model's deficits ``delta`` (default), or the
        Leishman-Nguyen states ``x = delta + o`` (module docstring; the transformation of
        :func:`leishman_nguyen_transform` at each azimuth, before the multiblade transformation,
        with ``K``, ``L`` and their rates along the orbit from :func:`ln_offset_functions`; same
        state names). Without unsteady states (quasi-steady model) both are the same.
    y_rate_of_psi : callable, optional
        ``psi [rad] -> dy/dt`` on the orbit [state units/s], for the rate of the transformation
        (default ``trim.periodic_rate``; with ``y_of_psi`` alone, central differences of
        ``y_of_psi`` with the step :data:`ORBIT_RATE_STEP`).

    Returns
    -------
    PeriodicLinearModel

    Long by design: the nested ``jac``, ``jac_ln``, ``build`` and ``reduce`` share this call's caches of
    per-azimuth Jacobians, so the model in either coordinate set and its condensation cost one pass over
    the orbit.
    """
    if unsteady_coordinates not in UNSTEADY_COORDINATES:
        raise ValueError(f"unsteady_coordinates must be one of {UNSTEADY_COORDINATES}, got {unsteady_coordinates!r}")
    if trim is not None:
        y_of_psi = trim.periodic_state
        u = trim.u if u is None else u
        p = trim.p if p is None else p
        y_rate_of_psi = trim.periodic_rate if y_rate_of_psi is None else y_rate_of_psi
    if y_of_psi is None or u is None:
        raise ValueError("give a trim result, or y_of_psi and u")
    if method not in ("exact", "finite_difference"):
        raise ValueError(f"method must be 'exact' or 'finite_difference', got {method!r}")
    u = np.asarray(u, float).ravel()
    p = np.asarray(model.p0 if p is None else p, float).ravel()
    omega = rotor_speed_of(model, p)
    nb = int(model.aircraft.main_rotor.n_blades)
    npsi = int(n_psi or DEFAULT_N_PSI_PER_BLADE * nb)
    if npsi < 1:
        raise ValueError(f"n_psi must be >= 1, got {npsi}")
    cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def jac(psi):
        key = float(np.mod(psi, 2 * np.pi))
        if key not in cache:
            cache[key] = state_jacobians(model, y_of_psi(key), u, key / omega, p=p, method=method)
        return cache[key]

    lay = model.states
    unknown = [o for o in outputs if o not in set(lay.names)]
    if unknown:
        raise KeyError(f"outputs {unknown} are not states of the model; states: {list(lay.names[:12])} ...")
    c_rows = np.array([lay.index(o) for o in outputs], dtype=int)
    c_mat = np.zeros((c_rows.size, lay.size))
    c_mat[np.arange(c_rows.size), c_rows] = 1.0
    out_lay = layout_from_names(list(outputs), [lay.units[i] for i in c_rows], [lay.groups[i] for i in c_rows])
    families = state_families(model)
    op0 = _operating_point(model, trim, method, npsi, p)
    blades, quantities = _unsteady_blades(lay)
    psi = 2 * np.pi * np.arange(npsi) / npsi
    if not blades:  # quasi-steady model: nothing per blade, the states are fixed-frame already
        op0["unsteady_coordinates"] = unsteady_coordinates
        a_grid = np.array([jac(q)[0] for q in psi])
        b_avg = np.mean([jac(q)[1] for q in psi], axis=0)
        return PeriodicLinearModel(omega, nb, lay, model.controls, out_lay, families, psi, a_grid, b_avg, c_mat,
                                   op0, None, lambda q: jac(q)[0], lambda q: jac(q)[1], lambda q: c_mat)
    unst = np.r_[lay.slice("unsteady")]
    if y_rate_of_psi is None:
        h = ORBIT_RATE_STEP

        def y_rate_of_psi(q):
            return omega * (np.asarray(y_of_psi(q + h), float) - np.asarray(y_of_psi(q - h), float)) / (2 * h)
    ln_cache: dict[float, tuple] = {}

    def jac_ln(q):
        key = float(np.mod(q, 2 * np.pi))
        if key not in ln_cache:
            a, b = jac(key)
            _, k_m, l_m, kd, ld = (np.array(v) for v in
                                   ln_offset_functions(model)(y_of_psi(key), u, key / omega, y_rate_of_psi(key)))
            ln_cache[key] = leishman_nguyen_transform(a, b, c_mat, k_m, l_m, kd, ld, unst)
        return ln_cache[key]

    def build(coordinates: str) -> PeriodicLinearModel:
        """The periodic model in ``coordinates``, from the shared caches of rotating-frame Jacobians."""
        if coordinates not in UNSTEADY_COORDINATES:
            raise ValueError(f"unsteady_coordinates must be one of {UNSTEADY_COORDINATES}, got {coordinates!r}")
        op = dict(op0, unsteady_coordinates=coordinates)
        a_fn, b_fn, c_fn, d_fn = (lambda q: jac(q)[0]), (lambda q: jac(q)[1]), c_mat, None
        if coordinates == "leishman_nguyen":
            a_fn, b_fn = (lambda q: jac_ln(q)[0]), (lambda q: jac_ln(q)[1])
            if np.any(c_mat[:, unst]):  # outputs at unsteady states: C and D vary with azimuth
                c_fn, d_fn = (lambda q: jac_ln(q)[2]), (lambda q: jac_ln(q)[3])
        mb = multiblade(a_fn, b_fn, blade_states=blades, rotor_speed=omega, C_of_psi=c_fn, states=lay,
                        quantity_names=quantities, n_psi=npsi)
        op["averaging_change"] = float(mb.averaging_change)
        d_avg = None if d_fn is None else np.mean([d_fn(q) for q in mb.psi], axis=0)
        return PeriodicLinearModel(omega, nb, mb.states, model.controls, out_lay, families, mb.psi, mb.A_psi,
                                   mb.B_avg, mb.C_avg, op, mb, mb.A, mb.B, mb.C, D_avg=d_avg, _D_fn=d_fn,
                                   _rebuild=build, _reduce=reduce)

    keep = np.setdiff1d(np.arange(lay.size), unst)

    def reduce(coordinates: str, max_condition: float) -> LinearModel:
        """Eq. (24) at each azimuth of the grid, then the average (PeriodicLinearModel.reduced_order)."""
        if coordinates not in UNSTEADY_COORDINATES:
            raise ValueError(f"coordinates must be one of {UNSTEADY_COORDINATES}, got {coordinates!r}")
        sums = None
        worst = 0.0
        for q in psi:
            if coordinates == "leishman_nguyen":
                a, b, c, d = jac_ln(q)
            else:
                (a, b), c, d = jac(q), c_mat, np.zeros((c_mat.shape[0], b_dim))
            a22 = a[np.ix_(unst, unst)]
            cond = float(np.linalg.cond(a22))
            worst = max(worst, cond)
            if not np.isfinite(cond) or cond > max_condition:
                raise np.linalg.LinAlgError(f"cannot condense the unsteady states at azimuth {q:.4f} rad: A22 has "
                                            f"condition number {cond:.3g} > {max_condition:.1g}")
            x_a = np.linalg.solve(a22, np.hstack([a[np.ix_(unst, keep)], b[unst]]))
            a12, c2 = a[np.ix_(keep, unst)], c[:, unst]
            n_k = keep.size
            red = (a[np.ix_(keep, keep)] - a12 @ x_a[:, :n_k], b[keep] - a12 @ x_a[:, n_k:],
                   c[:, keep] - c2 @ x_a[:, :n_k], d - c2 @ x_a[:, n_k:])
            sums = red if sums is None else tuple(s_ + r_ for s_, r_ in zip(sums, red))
        a_r, b_r, c_r, d_r = (v / psi.size for v in sums)
        op = dict(op0, unsteady_coordinates=coordinates, model="azimuth average of the per-azimuth condensation",
                  n_psi_average=int(psi.size), condensed_states=tuple(lay.names[i] for i in unst),
                  condensation_frame="rotating, per azimuth", max_condition_A22=worst)
        states = _sub_layout(lay, keep)
        return LinearModel(a_r, b_r, c_r, d_r, states, model.controls, out_lay, op,
                           {k: v for k, v in families.items() if k in set(states.names)})

    b_dim = model.controls.size

    return build(unsteady_coordinates)


def linearize(model, trim=None, *, y_of_psi: Callable | None = None, u=None, p=None, method: str = "exact",
              n_psi: int | None = None, azimuth: float | None = None,
              outputs: Sequence[str] = RIGID_BODY_OUTPUTS, unsteady_coordinates: str = "deficit") -> LinearModel:
    """Linear model of the helicopter about a periodic orbit.

    Parameters
    ----------
    model : HelicopterModel
    trim : TrimResult, optional
        Gives ``y_of_psi = trim.periodic_state``, ``u = trim.u`` and ``p = trim.p``.
    y_of_psi : callable, optional
        ``psi [rad] -> y`` on the periodic orbit (blade 1 at ``psi``), instead of ``trim``.
    u : array_like, optional
        Controls ``[theta_0, theta_1s, theta_1c, theta_t]`` [rad].
    p : array_like, optional
        ``[rho, a_sound]`` [kg/m^3, m/s] (default ``trim.p``, else ``model.p0``).
    method : {"exact", "finite_difference"}
    n_psi : int, optional
        Azimuth samples of the average (default ``32 N``; see :func:`periodic_linearization`).
    azimuth : float, optional
        Return the multiblade model frozen at this azimuth [rad] instead of the average.
    outputs : sequence of str
        State names observed by ``C`` (identity rows, units of the states), default the
        rigid-body states.
    unsteady_coordinates : {"deficit", "leishman_nguyen"}
        The model's deficit states, or the Leishman-Nguyen states themselves (the coordinates of
        the seed paper's Eq. 24 condensation; see :func:`periodic_linearization`).

    Returns
    -------
    LinearModel
        States: the model's, with the unsteady states replaced by their multiblade coordinates
        (``x<i>_s<s>_0, _1c, _1s, _d``); inputs: the blade pitch [rad] (stick inputs through
        :meth:`~helisym.model.linear.LinearModel.with_stick_inputs`); outputs: ``outputs``;
        ``families`` from :func:`state_families` (flap, lag, torsion for the blade modes);
        ``operating_point`` with the method, the grid, the flight condition, the trim controls
        and the stick mixing ``stick_mixing_rad_per_m``.
    """
    plm = periodic_linearization(model, trim, y_of_psi=y_of_psi, u=u, p=p, method=method, n_psi=n_psi,
                                 outputs=outputs, unsteady_coordinates=unsteady_coordinates)
    return plm.averaged() if azimuth is None else plm.frozen(azimuth)
