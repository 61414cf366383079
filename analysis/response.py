"""Free-flight response to pilot inputs (seed paper Figs. 10 and 13).

:func:`simulate` (or :meth:`Simulator.run`, which keeps the built right-hand side for several
runs) integrates the model's explicit equations ``y_dot = f(y, u, t)`` (seed paper Eq. 1) from an
initial state (a trim's periodic state, or any state) with the controls ``u(t) = u0 + du(t)``: the trim blade pitch
plus a pilot-input perturbation (:mod:`helisym.analysis.inputs`, piecewise linear in time). It
returns a frozen :class:`TimeResponse`.

Integration
-----------
CVODES (SUNDIALS, through ``casadi.integrator("cvodes")``): variable-step, variable-order
(1 to 5) BDF with Newton iterations on a dense direct linear solver -- the stiff counterpart of the
variable-step, variable-order Adams solver DE/STEP the seed paper used (the blade, inflow and
unsteady-aerodynamic states make the helicopter problem stiff).

- **Restarts at the input breakpoints.** The run is split at every breakpoint of the input
  (``InputHistory.breakpoints``) and CVODES is started afresh on each piece (order 1, new
  step-size estimate), so no step ever straddles a kink or a jump. Inside a piece the controls are
  ``u0 + du_a + s (t - t_a)``, exactly linear (value and slope passed as parameters).
- **Output times without restarts.** Inside a piece, CVODES returns the state at the requested
  output times by its own interpolation (same order as the method) and keeps its history.
- **Jacobian.** CVODES' Newton matrices use the model's structured Jacobian
  ``model.f.jacobian()``, handed to CVODES directly: the right-hand side is a Function whose
  custom Jacobian is built from it (scaling and control chain rule), with CasADi's AD of it
  disabled, so CVODES' ``jacF`` is one call of it -- for compiled code too
  (``functions=compile_rhs(model)``). CasADi forms ``jacF`` by forward AD of the call, in sweeps
  of at most 64 directions, each sweep calling the custom Jacobian again (4 full Jacobians per
  Newton matrix for the 218-state model); the integrator is therefore built with the limit
  raised to the state count (:meth:`Simulator._integrator`): one call, 3.3 times cheaper. A
  model-like object's ``jac_f`` attribute ``(y, u, t) -> df/dy`` is used if present; ``jacobian="ad"`` lets CasADi differentiate the
  right-hand side expression. ``TimeResponse.info["jacobian"]`` records the choice.
- **From a trim.** ``simulate(model, trim, inputs, t_final)`` starts at
  ``trim.periodic_state(Omega t0)`` with ``trim.u`` and ``trim.p``.
- **Tolerances.** ``rtol`` relative, ``atol`` absolute per state [state units]. The default
  ``atol`` is :data:`DEFAULT_ATOL` in the rotor's natural units (:func:`natural_atol`: time
  ``1/Omega``, length ``R``), so that no state is held to an accuracy that is irrelevant at the
  requested one -- a scalar 1e-6 in SI units asked the blade modal rates [1/s] for 1e-6 and made
  them set the step (up to 2 times more steps, 2 times more Newton matrices). CasADi's CVODES takes one scalar
  ``abstol``: a per-state ``atol`` is realized by integrating the scaled state ``x = y / s`` with
  ``s = atol / min(atol)`` and ``abstol = min(atol)`` (same error test).
- **Linear algebra.** The Newton matrices ``I - gamma J`` of the helicopter model are nearly
  dense (88 % for the 218-state model), so CVODES factorizes them with dense LAPACK LU
  (``linear_solver="lapacklu"``), which makes full-model runs 1.2 to 1.4 times faster than the sparse
  ``csparse`` LU.
- **Progress and ctrl-C.** A tiny CasADi callback inside the right-hand side reports the time
  reached to a ``tqdm`` bar (shown only once a run has lasted ``progress_delay`` = 2 s) and is the
  Python code at which a pending ctrl-C is handled; the run is
  :func:`~helisym.model.interrupt.interruptible` (a SIGINT handler notes it), CVODES fails the step
  and the run re-raises ``KeyboardInterrupt`` at once.
  Nothing is returned and nothing is written (:meth:`TimeResponse.to_csv` writes atomically,
  after the run, and refuses to replace a file unless asked).

Outputs
-------
With ``outputs=True`` the model's ``outputs(y, u, t)`` Function is evaluated (mapped) at every
output time: rotor force and moment about the CG in body axes, section ``alpha``, ``mach``, ``cl``
as (n_t, n_stations, n_blades) arrays, inflow forcing, wake skew, advance ratio.
"""
from __future__ import annotations

import csv
import dataclasses
import io
import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from helisym.analysis.inputs import (PITCH_CHANNELS, STICK_CHANNELS, ChannelTable, InputHistory, combine, convert,
                                     read_channels, zero)
from helisym.io import atomic_write_text
from helisym.model.assembly import generated_form, rotor_speed_of
from helisym.model.interrupt import interrupt_noted, interruptible

__all__ = ["TimeResponse", "SimulationError", "Simulator", "simulate", "compile_rhs", "plot_response", "read_flight_test",
           "RIGID_BODY_CHANNELS", "OUTPUT_UNITS", "DISPLAY_UNITS", "DEFAULT_RTOL", "DEFAULT_ATOL", "natural_atol"]

#: Rigid-body channels and their SI units (seed paper Eq. 3).
RIGID_BODY_CHANNELS: dict[str, str] = {"u": "m/s", "v": "m/s", "w": "m/s", "p": "rad/s", "q": "rad/s",
                                       "r": "rad/s", "phi": "rad", "theta": "rad", "psi": "rad"}
#: SI units of the model's named outputs.
OUTPUT_UNITS: dict[str, str] = {"rotor_force_b": "N", "rotor_moment_b": "N*m", "alpha": "rad", "mach": "1",
                                "cl": "1", "tau": "1", "chi": "rad", "mu": "1"}
#: Default plotting unit for each SI unit.
DISPLAY_UNITS: dict[str, str] = {"rad": "deg", "rad/s": "deg/s"}

#: Default tolerances: relative, and absolute in the rotor's natural units (:func:`natural_atol`:
#: ``DEFAULT_ATOL`` for angles and nondimensional states, times ``Omega`` for rates [rad/s, 1/s],
#: times ``Omega R`` for speeds [m/s]). From the tolerance studies of ``docs/responses.md``
#: (check T2 and the full-model study): at these values the rigid-body response is within about
#: 1e-4 of its range of a tight reference (rtol 1e-8 or 1e-9), for the small and the full
#: models, in hover and at 120 kn.
DEFAULT_RTOL = 1e-4
DEFAULT_ATOL = 1e-6

_DEFAULT_OPTIONS = {"linear_multistep_method": "bdf", "max_order": 5, "max_num_steps": 200000,
                    "newton_scheme": "direct", "linear_solver": "lapacklu"}
#: Natural unit of each SI state unit in the rotor's units: time 1/Omega, length R.
_NATURAL_UNITS = {"1": lambda om, R: 1.0, "rad": lambda om, R: 1.0, "": lambda om, R: 1.0,
                  "1/s": lambda om, R: om, "rad/s": lambda om, R: om, "m/s": lambda om, R: om * R,
                  "m": lambda om, R: R}
_CSV_OUTPUTS = ("rotor_force_b", "rotor_moment_b")
_STAT_KEYS = ("nsteps", "nfevals", "n_call_jacF", "nlinsetups", "netfails", "nniters", "nncfails")
#: CVODES' timers [s], summed over the pieces: right-hand side (``daeF``) and Newton-matrix
#: (``jacF``) evaluations, wall clock and process time.
_TIME_KEYS = ("t_wall_daeF", "t_wall_jacF", "t_proc_daeF", "t_proc_jacF")


class SimulationError(RuntimeError):
    """The integrator failed; ``partial`` holds the response up to the last completed output time."""

    def __init__(self, message: str, partial: "TimeResponse | None" = None):
        super().__init__(message)
        self.partial = partial


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class TimeResponse:
    """A simulated time history (immutable).

    Attributes
    ----------
    t : numpy.ndarray, shape (n_t,)
        Output times [s].
    y : numpy.ndarray, shape (n_t, n)
        States, SI (units in ``state_units``).
    u : numpy.ndarray, shape (n_t, 4)
        Blade-pitch controls ``[theta_0, theta_1s, theta_1c, theta_t]`` [rad], trim plus input
        (right-continuous at a jump).
    u0 : numpy.ndarray, shape (4,)
        Trim controls [rad].
    state_names, state_units : tuple of str
    inputs : InputHistory
        The perturbation applied, in blade pitch [rad].
    outputs : mapping
        Output name -> array over time (``(n_t,)``, ``(n_t, 3)`` or ``(n_t, n_stations, n_blades)``);
        empty if outputs were not requested.
    output_units : mapping
    rotor_speed : float or None
        ``Omega`` [rad/s]; blade k (1-based) is at azimuth ``Omega t + 2 pi (k - 1) / n_blades``.
    n_blades : int or None
    r_over_R : numpy.ndarray or None
        Radii of the section outputs' stations [-].
    hub_position_b : numpy.ndarray or None
        Hub centre relative to the CG, body axes [m].
    controls_data : object or None
        The aircraft's control data (for stick conversions).
    info : mapping
        Solver record: tolerances, Jacobian source, segments, breakpoints, CVODES counters, wall time.
    label : str
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    u0: np.ndarray
    state_names: tuple
    state_units: tuple
    inputs: InputHistory
    outputs: Mapping[str, np.ndarray] = field(default_factory=dict)
    output_units: Mapping[str, str] = field(default_factory=dict)
    rotor_speed: float | None = None
    n_blades: int | None = None
    r_over_R: np.ndarray | None = None
    hub_position_b: np.ndarray | None = None
    controls_data: Any = field(default=None, repr=False)
    info: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""

    def __post_init__(self):
        for name in ("t", "y", "u", "u0"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        if self.r_over_R is not None:
            object.__setattr__(self, "r_over_R", _frozen(self.r_over_R))
        if self.hub_position_b is not None:
            object.__setattr__(self, "hub_position_b", _frozen(self.hub_position_b))
        object.__setattr__(self, "outputs", MappingProxyType({k: _frozen(v) for k, v in dict(self.outputs).items()}))
        object.__setattr__(self, "output_units", MappingProxyType(dict(self.output_units)))
        object.__setattr__(self, "info", MappingProxyType(dict(self.info)))
        object.__setattr__(self, "state_names", tuple(self.state_names))
        object.__setattr__(self, "state_units", tuple(self.state_units))
        if self.y.shape != (self.t.size, len(self.state_names)):
            raise ValueError(f"y: shape {self.y.shape}; expected ({self.t.size}, {len(self.state_names)})")

    def __repr__(self) -> str:
        lab = f"{self.label!r}, " if self.label else ""
        return (f"TimeResponse({lab}{self.t.size} times on [{self.t[0]:g}, {self.t[-1]:g}] s, {self.y.shape[1]} states, "
                f"outputs {list(self.outputs) or 'none'})")

    # ---- accessors -----------------------------------------------------------------------------
    def _state_index(self, name: str) -> int:
        try:
            return self.state_names.index(name)
        except ValueError:
            close = [n for n in self.state_names if n.startswith(name[:1])][:12]
            raise KeyError(f"no state {name!r}; states include {', '.join(close) or ', '.join(self.state_names[:12])}") from None

    def state(self, name: str, unit: str | None = None, *, relative: bool = False) -> np.ndarray:
        """A state over time.

        Parameters
        ----------
        name : str
            State name (``"p"``, ``"phi"``, ``"q_flap1_1c"`` ...).
        unit : str, optional
            Unit to express it in (``"deg/s"``, ``"deg"``, ``"ft/s"``, ``"kn"`` ...); default SI.
        relative : bool
            Subtract the initial value (the change from trim).
        """
        i = self._state_index(name)
        v = self.y[:, i] - (self.y[0, i] if relative else 0.0)
        return convert(v, self.state_units[i], unit)

    def state_unit(self, name: str) -> str:
        """SI unit of a state."""
        return self.state_units[self._state_index(name)]

    def control(self, name: str, unit: str | None = None, *, perturbation: bool = False) -> np.ndarray:
        """A control over time: blade pitch ``theta_*`` [rad] or stick ``delta_*`` [m].

        Parameters
        ----------
        name : str
            ``theta_0, theta_1s, theta_1c, theta_t`` or ``delta_col, delta_lon, delta_lat, delta_ped``.
        unit : str, optional
            ``"deg"`` for pitch, ``"in"`` for stick ...; default SI.
        perturbation : bool
            The input only (from trim) instead of the absolute position.
        """
        if name in PITCH_CHANNELS:
            v = self.u[:, PITCH_CHANNELS.index(name)] - (self.u0[PITCH_CHANNELS.index(name)] if perturbation else 0.0)
            return convert(v, "rad", unit)
        if name in STICK_CHANNELS:
            if self.controls_data is None:
                raise ValueError(f"{name}: stick positions need the aircraft's control data (the model had none)")
            from helisym.model.controls import mixing_matrix, pitch_to_stick

            if perturbation:
                d = np.linalg.solve(mixing_matrix(self.controls_data), (self.u - self.u0).T).T
            else:
                d = np.array([pitch_to_stick(self.controls_data, ui) for ui in self.u])
            return convert(d[:, STICK_CHANNELS.index(name)], "m", unit)
        raise KeyError(f"no control {name!r}; expected one of {', '.join(PITCH_CHANNELS + STICK_CHANNELS)}")

    def output(self, name: str, unit: str | None = None) -> np.ndarray:
        """A model output over time, in ``unit`` (default SI; see ``output_units``)."""
        if name not in self.outputs:
            raise KeyError(f"no output {name!r}; available: {', '.join(self.outputs) or 'none (simulate with outputs=True)'}")
        return convert(self.outputs[name], self.output_units.get(name, "1"), unit)

    def channel(self, name: str, unit: str | None = None, *, relative: bool = False) -> np.ndarray:
        """A state, control or scalar output by name (what :func:`plot_response` draws)."""
        if name in self.state_names:
            return self.state(name, unit, relative=relative)
        if name in PITCH_CHANNELS or name in STICK_CHANNELS:
            return self.control(name, unit, perturbation=relative)
        if name in self.outputs and self.outputs[name].ndim == 1:
            v = self.output(name, unit)
            return v - v[0] if relative else v
        raise KeyError(f"no channel {name!r}: not a state, control or scalar output")

    def channel_unit(self, name: str) -> str:
        """SI unit of a channel."""
        if name in self.state_names:
            return self.state_unit(name)
        if name in PITCH_CHANNELS:
            return "rad"
        if name in STICK_CHANNELS:
            return "m"
        return self.output_units.get(name, "1")

    def at(self, t: float) -> int:
        """Index of the output time nearest to ``t`` [s]."""
        return int(np.argmin(np.abs(self.t - t)))

    def blade_azimuths(self) -> np.ndarray:
        """Azimuth of every blade at every output time [rad], shape (n_t, n_blades), in [0, 2 pi)."""
        if self.rotor_speed is None or self.n_blades is None:
            raise ValueError("the response has no rotor (rotor_speed, n_blades)")
        k = np.arange(self.n_blades)
        return np.mod(self.rotor_speed * self.t[:, None] + 2 * np.pi * k / self.n_blades, 2 * np.pi)

    # ---- files -------------------------------------------------------------------------------------
    def to_csv(self, path: str | Path, *, overwrite: bool = False, states: Sequence[str] | None = None,
               outputs: str | Sequence[str] | None = _CSV_OUTPUTS) -> Path:
        """Write the response as CSV, atomically (a crash or ctrl-C leaves no partial file).

        Columns ``t [s]``, the states, the four blade-pitch controls, then the outputs flattened
        (vectors ``name_x, _y, _z``; section arrays ``name_s<i>_b<k>``), every header cell with its
        SI unit in brackets, so :func:`read_flight_test` and :func:`~helisym.analysis.inputs.read_channels`
        read it back.

        Parameters
        ----------
        path : path
        overwrite : bool
            Replace an existing file (refused by default: ``FileExistsError``).
        states : sequence of str, optional
            States to write (default all).
        outputs : "all", sequence of str or None
            Outputs to write (default the rotor loads, if present).
        """
        names = list(self.state_names if states is None else states)
        cols = [self.t]
        head = ["t [s]"]
        for n in names:
            i = self._state_index(n)
            cols.append(self.y[:, i])
            head.append(f"{n} [{self.state_units[i]}]")
        for j, n in enumerate(PITCH_CHANNELS):
            cols.append(self.u[:, j])
            head.append(f"{n} [rad]")
        default = outputs == _CSV_OUTPUTS
        if outputs == "all":
            outputs = list(self.outputs)
        for n in outputs or ():
            if n not in self.outputs:
                if default:          # the default columns are written when the run has them
                    continue
                raise KeyError(f"no output {n!r}; available: {', '.join(self.outputs) or 'none'}")
            v = self.outputs[n]
            unit = self.output_units.get(n, "1")
            if v.ndim == 1:
                cols.append(v)
                head.append(f"{n} [{unit}]")
            elif v.ndim == 2:
                comp = "xyz" if v.shape[1] == 3 else [str(c + 1) for c in range(v.shape[1])]
                for c in range(v.shape[1]):
                    cols.append(v[:, c])
                    head.append(f"{n}_{comp[c]} [{unit}]")
            else:
                for i in range(v.shape[1]):
                    for k in range(v.shape[2]):
                        cols.append(v[:, i, k])
                        head.append(f"{n}_s{i + 1}_b{k + 1} [{unit}]")
        buf = io.StringIO()
        if self.label:
            buf.write(f"# {self.label}\n")
        buf.write(f"# helisym time response; {self.info.get('integrator', '')}; inputs: {self.inputs.source or 'none'}\n")
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(head)
        data = np.column_stack(cols)
        for row in data:
            w.writerow([repr(float(x)) for x in row])
        return atomic_write_text(path, buf.getvalue(), overwrite=overwrite)


# ---- the integration -------------------------------------------------------------------------------
class _Progress(ca.Callback):
    """``t -> 0`` inside the right-hand side: reports the time reached to a progress bar, and is the
    Python code at which a pending ctrl-C is raised (CasADi then fails the step, and the run
    re-raises ``KeyboardInterrupt``)."""

    def __init__(self):
        ca.Callback.__init__(self)
        self.bar, self.t0, self.t1 = None, 0.0, 0.0
        self.reached = 0.0
        self.construct("helisym_progress", {})

    def start(self, bar, t0: float, t1: float) -> None:
        self.bar, self.t0, self.t1, self.reached = bar, t0, t1, t0

    def stop(self) -> None:
        self.bar = None

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, 1)

    def eval(self, arg):
        t = min(float(arg[0]), self.t1)
        if t > self.reached:
            if self.bar is not None:
                self.bar.update(t - self.reached)
            self.reached = t
        return [ca.DM.zeros(1, 1)]


def _model_f(model) -> ca.Function:
    f = getattr(model, "f", None)
    if not isinstance(f, ca.Function):
        raise TypeError("model.f must be a casadi.Function f(y, u, t) -> y_dot")
    if f.n_in() != 3 or f.n_out() < 1:
        raise TypeError(f"model.f has {f.n_in()} inputs; expected (y, u, t)")
    return f


def _jacobian4(f: ca.Function, jac: ca.Function, n: int, nu: int, what: str) -> ca.Function:
    """``jac`` as ``(y, u, t, out_y_dot) -> (df/dy, df/du, df/dt)``, CasADi's Jacobian layout.

    ``jac`` is either in that layout already (``f.jacobian()``, or a compiled copy of it) or a
    ``(y, u, t) -> df/dy`` Function (the ``model.jac_f`` attribute), then completed with
    ``df/du`` and ``df/dt`` by AD of ``f``.
    """
    if jac.n_in() == 4 and jac.n_out() >= 3:
        if jac.size_out(0) != (n, n) or jac.size_out(1) != (n, nu) or jac.size_out(2) != (n, 1):
            raise TypeError(f"{what} must give (df/dy, df/du, df/dt) of shapes ({n}, {n}), ({n}, {nu}), ({n}, 1); "
                            f"got {jac.size_out(0)}, {jac.size_out(1)}, {jac.size_out(2)}")
        return jac
    if jac.n_in() != 3 or jac.size_out(0) != (n, n):
        raise TypeError(f"{what} must be a casadi.Function (y, u, t) -> df/dy of shape ({n}, {n}); "
                        f"got {jac.n_in()} inputs and output shape {jac.size_out(0)}")
    y, u, t, o = ca.MX.sym("y", n), ca.MX.sym("u", nu), ca.MX.sym("t"), ca.MX.sym("out_y_dot", n)
    fy = f(y, u, t)
    return ca.Function(f"jac_{f.name()}_completed", [y, u, t, o], [jac(y, u, t), ca.jacobian(fy, u), ca.jacobian(fy, t)],
                       ["y", "u", "t", "out_y_dot"], ["jac_y_dot_y", "jac_y_dot_u", "jac_y_dot_t"])


def _rhs(f: ca.Function, jac4: ca.Function | None, scale: np.ndarray, mask: np.ndarray | None, progress: ca.Function,
         sym=None):
    """The CVODES right-hand side in the scaled state ``x = y / s`` with piecewise-linear controls.

    ``ode(x, t, p) = m * f(s x, u(t), t) / s + progress(t)``, ``u(t) = p[0:4] + p[4:8] (t - p[8])``,
    ``m`` the hold mask (1, or 0 on held states). With ``jac4`` the returned Function carries the
    exact Jacobian ``d ode / d(x, t, p)`` built from it as its custom Jacobian, with CasADi's
    forward and reverse AD disabled: CVODES' Newton matrix (``jacF``) is then one call of
    ``jac4`` and a row and column scaling, whatever ``f`` is (VM graph or compiled code).
    """
    n = scale.size
    x, t, p = ca.MX.sym("x", n), ca.MX.sym("t"), ca.MX.sym("p", 9)
    if sym is not None:
        x, t, p = sym
    unit = bool(np.all(scale == 1.0))
    s = ca.DM(scale)
    m = None if mask is None else ca.DM(mask)
    u_t = p[0:4] + p[4:8] * (t - p[8])
    y = x if unit else s * x
    fy = f(y, u_t, t)
    fy_m = fy if m is None else m * fy
    ode = (fy_m if unit else fy_m / s) + progress(t)
    if jac4 is None:             # the expression itself, for CasADi's AD (no derivative of progress needed)
        return ode
    out = ca.MX.sym("out_ode", n)
    # the nominal f (the structured Jacobian uses the solved rates): from the nominal ode, or
    # recomputed when rows are held
    f_nom = f(y, u_t, t) if m is not None else (out if unit else s * out)
    jy, ju, jt = jac4(y, u_t, t, f_nom)[:3]
    if not (unit and m is None):                       # rows times m / s, columns times s
        row_d = ca.diag(ca.DM((np.ones(n) if mask is None else mask) / scale))
        jy = ca.mtimes(row_d, jy if unit else ca.mtimes(jy, ca.diag(s)))
        ju, jt = ca.mtimes(row_d, ju), ca.mtimes(row_d, jt)
    dt = jt + ca.mtimes(ju, p[4:8])
    dp = ca.horzcat(ju, ju * (t - p[8]), -ca.mtimes(ju, p[4:8]))
    cj = ca.Function("jac_rhs", [x, t, p, out], [jy, dt, dp], ["x", "t", "p", "out_ode"],
                     ["jac_ode_x", "jac_ode_t", "jac_ode_p"])
    return ca.Function("rhs", [x, t, p], [ode], ["x", "t", "p"], ["ode"],
                       {"custom_jacobian": cj, "jac_penalty": 0, "never_inline": True,
                        "enable_forward": False, "enable_reverse": False})


def _rotor_info(model, p=None) -> dict:
    out = {"rotor_speed": None, "n_blades": None, "r_over_R": None, "hub_position_b": None, "controls_data": None}
    ac = getattr(model, "aircraft", None)
    mr = getattr(ac, "main_rotor", None)
    if mr is not None:
        out["rotor_speed"] = rotor_speed_of(model, p)
        out["n_blades"] = int(mr.n_blades)
        # a model-like object may carry a rotor without the station geometry: then no hub
        # position; an error computing it from geometry that is there propagates
        if callable(getattr(ac, "body_position", None)) and getattr(mr, "hub_station", None) is not None:
            out["hub_position_b"] = np.asarray(ac.body_position(mr.hub_station), dtype=float)
    if ac is not None and getattr(ac, "controls", None) is not None:
        out["controls_data"] = ac.controls
    st = getattr(model, "stations", None)
    if st is not None and getattr(st, "r_over_R", None) is not None:
        out["r_over_R"] = np.asarray(st.r_over_R, dtype=float)
    return out


def natural_atol(model, value: float = DEFAULT_ATOL) -> np.ndarray:
    """Per-state absolute tolerances [state units]: ``value`` in the rotor's natural units.

    The classical rotor nondimensionalization (time ``1/Omega``, length ``R``; e.g. Johnson,
    *Rotorcraft Aeromechanics*, 2013, Sec. 1.3): a state in ``rad`` or nondimensional gets
    ``value``, a rate in ``rad/s`` or ``1/s`` (body rates, blade modal rates) ``value * Omega``,
    a speed in ``m/s`` ``value * Omega R``, a length in ``m`` ``value * R``. One tolerance then
    means the same accuracy for a blade coordinate and for its rate over a fraction of a
    revolution; an SI scalar would ask a modal rate [1/s] for ``Omega`` (27) times the accuracy
    of its coordinate.

    Parameters
    ----------
    model : HelicopterModel or model-like
        Needs ``states.units`` and ``aircraft.main_rotor`` (``rotor_speed`` [rad/s], ``radius``
        [m]); without them every state gets ``value``.
    value : float
        Nondimensional absolute tolerance, > 0.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Absolute tolerance of each state in its SI unit. Units other than the above get
        ``value`` unscaled.
    """
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"natural_atol: value must be a positive number, got {value}")
    n = _model_f(model).size1_in(0)
    lay = getattr(model, "states", None)
    mr = getattr(getattr(model, "aircraft", None), "main_rotor", None)
    units = tuple(getattr(lay, "units", ()) or ())
    if mr is None or len(units) != n:
        return np.full(n, value)
    om, radius = float(mr.rotor_speed), float(mr.radius)
    return np.array([value * _NATURAL_UNITS.get(u, _NATURAL_UNITS["1"])(om, radius) for u in units])


def _atol_scaling(atol, n: int) -> tuple[float, np.ndarray]:
    a = np.asarray(atol, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"atol must be a positive float or {n} positive values, got shape {a.shape}")
    amin = float(a.min())
    return amin, a / amin


#: Most output times of one run (at 72 per revolution of a 27 rad/s rotor, about an hour of flight;
#: the response of a full model holds about 1e6 x 60 x 8 bytes = 0.5 GB).
MAX_OUTPUT_TIMES = 1_000_000


def _output_grid(t0, t_final, t_out, dt_out, rotor_speed):
    if t_out is not None:
        g = np.asarray(t_out, dtype=float).ravel()
        if g.size == 0 or not np.all(np.isfinite(g)) or np.any(np.diff(g) <= 0):
            raise ValueError("t_out must be finite, strictly increasing times [s]")
        if g.size > MAX_OUTPUT_TIMES:
            raise ValueError(f"t_out: {g.size} output times; expected at most {MAX_OUTPUT_TIMES:,}")
        if g[0] < t0 - 1e-12 or g[-1] > t_final + 1e-12:
            raise ValueError(f"t_out must lie in [t0, t_final] = [{t0}, {t_final}] s; got [{g[0]}, {g[-1]}]")
        return g
    if dt_out is None:
        dt_out = (2 * np.pi / (72 * rotor_speed)) if rotor_speed else (t_final - t0) / 500.0
    if not dt_out > 0:
        raise ValueError(f"dt_out must be > 0 s, got {dt_out}")
    n = (t_final - t0) / dt_out
    if not n <= MAX_OUTPUT_TIMES:
        raise ValueError(f"dt_out = {dt_out:g} s over {t_final - t0:g} s gives {n:.3g} output times; expected at most "
                         f"{MAX_OUTPUT_TIMES:,} (a larger dt_out, or a shorter run)")
    n = max(1, int(math.floor(n + 1e-9)))
    g = t0 + dt_out * np.arange(n + 1)
    if t_final - g[-1] > 1e-9 * max(1.0, abs(t_final)):
        g = np.append(g, t_final)
    g[-1] = min(g[-1], t_final)
    return g


def _at_parameters(f_p: ca.Function, p: np.ndarray) -> tuple[ca.Function, ca.Function]:
    """``f_p`` at fixed parameters ``p`` as ``f(y, u, t)`` and its Jacobian ``(y, u, t, out) ->
    (df/dy, df/du, df/dt)``, both through ``f_p``'s own (structured) Jacobian."""
    n, nu = f_p.size1_in(0), f_p.size1_in(1)
    y, u, t, o = ca.MX.sym("y", n), ca.MX.sym("u", nu), ca.MX.sym("t"), ca.MX.sym("out_y_dot", n)
    pd = ca.DM(p)
    f = ca.Function("f_at_p", [y, u, t], [f_p(y, u, t, pd)], ["y", "u", "t"], ["y_dot"])
    jp = f_p.jacobian()
    jac = ca.Function("jac_f_at_p", [y, u, t, o], jp(y, u, t, pd, o)[:3], ["y", "u", "t", "out_y_dot"],
                      ["jac_y_dot_y", "jac_y_dot_u", "jac_y_dot_t"])
    return f, jac


def compile_rhs(model, directory: str | Path | None = None, *, opt: str = "-O1",
                timeout: float = 1800.0) -> tuple[ca.Function, ca.Function]:
    """Compiled copies of ``model.f`` and of its structured Jacobian ``model.f.jacobian()``.

    Generates C of both Functions (CasADi's code generator, the map structure kept; for a
    ``HelicopterModel`` its :meth:`~helisym.model.assembly.HelicopterModel.generation_functions`,
    the same values with the blades as straight-line code), compiles a
    shared library with :func:`helisym.codegen.compile_library` and loads the two as
    ``casadi.external`` Functions, for ``Simulator(model, functions=compile_rhs(model))``. The
    library is cached: a folder named after the SHA-256 of the generated C and the compiler
    flags, under ``directory`` (default ``<tempdir>/helisym_rhs``); a second call with the same
    model only regenerates the C (seconds) and loads the library.

    Parameters
    ----------
    model : HelicopterModel
    directory : path, optional
        Cache root.
    opt : str
        Optimization flag for the C compiler.
    timeout : float
        Compiler time limit [s] (the full model's Jacobian is several MB of C).

    Returns
    -------
    (f, jac) : casadi.Function
        ``f(y, u, t) -> y_dot`` and ``jac_f(y, u, t, out_y_dot) -> (df/dy, df/du, df/dt)``.
    """
    import hashlib
    import tempfile

    from helisym.model.compiled import BASENAME, CODEGEN_OPTIONS, compile_library

    _model_f(model)
    f = generated_form(model)["f"]              # a HelicopterModel's blades expanded to SX, same values
    jac = f.jacobian()
    root = Path(directory) if directory is not None else Path(tempfile.gettempdir()) / "helisym_rhs"
    root.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        cg = ca.CodeGenerator(f"{BASENAME}.c", {"with_header": False, **CODEGEN_OPTIONS})
        cg.add(f)
        cg.add(jac)
        cg.generate(tmp + "/")
        c_src = (Path(tmp) / f"{BASENAME}.c").read_bytes()
        key = hashlib.sha256(c_src + opt.encode()).hexdigest()[:20]
        folder = root / key
        lib = folder / f"lib{BASENAME}.so"
        if not lib.exists():
            work = Path(tmp) / "build"
            work.mkdir()
            (work / f"{BASENAME}.c").write_bytes(c_src)
            built = compile_library(work, opt=opt, timeout=timeout)
            folder.mkdir(exist_ok=True)
            tmp_lib = folder / f".{lib.name}.{key}.part"
            tmp_lib.write_bytes(built.read_bytes())
            tmp_lib.replace(lib)                     # atomic: a complete library or none
    return ca.external(f.name(), str(lib)), ca.external(jac.name(), str(lib))


def _held_states(model, hold, n: int) -> tuple[int, ...]:
    """Indices of the held states: groups, blocks or names of ``model.states``."""
    if not hold:
        return ()
    lay = getattr(model, "states", None)
    if lay is None:
        raise ValueError("hold= needs the model's state layout (model.states)")
    if isinstance(hold, str):
        hold = (hold,)
    idx: set[int] = set()
    groups = tuple(getattr(lay, "groups", ()))
    blocks = {b.name: b for b in getattr(lay, "blocks", ())}
    for item in hold:
        if item in groups:
            idx.update(i for i, g in enumerate(groups) if g == item)
        elif item in blocks:
            sl = lay.slice(item)
            idx.update(range(sl.start, sl.stop))
        elif item in lay.names:
            idx.add(lay.names.index(item))
        else:
            raise ValueError(f"hold: {item!r} is not a state group ({', '.join(sorted(set(groups)))}), "
                             f"block ({', '.join(blocks)}) or state name")
    return tuple(sorted(idx))


class Simulator:
    """A model prepared for free-flight integration (the CVODES right-hand side built once).

    Building the right-hand side (with its Jacobian) costs up to a few seconds on the first run; a
    ``Simulator`` keeps it, so several runs of the same model (inputs, initial states) pay it once.
    :func:`simulate` is ``Simulator(model, ...).run(...)``. Not re-entrant: one run at a time.

    Parameters
    ----------
    model : HelicopterModel or model-like
        Needs ``f``, a ``casadi.Function`` ``(y[n], u[4], t) -> y_dot[n]``. Optional attributes:
        ``states`` (a Layout: names, units, groups), ``outputs`` (Function of ``(y, u, t)``),
        ``f_p`` (``(y, u, t, p) -> y_dot``, for ``p=``), ``jac_f`` (``(y, u, t) -> df/dy``),
        ``aircraft`` (rotor speed, blade count, hub position, control mixing),
        ``stations.r_over_R``.
    rtol : float
        Relative tolerance of CVODES' local error test.
    atol : float, array_like (n,) or None
        Absolute tolerance [state units]: one value for every state, or one per state. None
        (default): :data:`DEFAULT_ATOL` in the rotor's natural units, ``natural_atol(model)``.
    jacobian : {"auto", "model", "ad"}
        Source of the Newton matrices' ``df/dy``. ``"auto"``: ``model.jac_f`` if the model has
        one, else ``f.jacobian()`` -- for a :class:`~helisym.model.assembly.HelicopterModel`
        the structured Jacobian that ``f`` carries -- handed to CVODES as the custom Jacobian of
        its right-hand side (one call per Newton matrix). ``"model"``: ``model.jac_f``, required.
        ``"ad"``: CasADi differentiates the right-hand side expression itself (which, for the
        helicopter model, still ends in ``f``'s Jacobian, plus CasADi's bookkeeping).
    max_step : float, optional
        Largest step [s] (default: unlimited).
    integrator_options : mapping, optional
        Extra CVODES options for ``casadi.integrator`` (override the defaults), e.g. ``step0``,
        ``max_order`` (default 5), ``linear_solver`` (default ``"lapacklu"``, dense LU;
        ``"csparse"`` sparse LU).
    functions : (casadi.Function, casadi.Function), optional
        ``(f, jac)`` to integrate instead of ``model.f`` and its Jacobian, with the signatures of
        ``model.f`` and ``model.f.jacobian()`` -- e.g. compiled copies from :func:`compile_rhs`.
        The Jacobian is attached explicitly, so compiled code keeps its compiled Jacobian.
    p : array_like (2,), optional
        Atmosphere ``[rho, a_sound]`` [kg/m^3, m/s] when it differs from the model's
        configuration (``model.f_p`` is integrated then); a trim's ``p`` (:meth:`run_trim`).
    hold : sequence of str, optional
        State groups (``"rigid_body"``), blocks (``"velocity"``) or names whose derivatives are
        set to zero: those states stay at their initial values (e.g. the airframe held at a trim
        while the rotor, inflow and unsteady states evolve under fixed controls).
    """

    def __init__(self, model, *, rtol: float = DEFAULT_RTOL, atol: float | Sequence[float] | None = None, jacobian: str = "auto",
                 max_step: float | None = None, integrator_options: Mapping[str, Any] | None = None,
                 functions: tuple[ca.Function, ca.Function] | None = None, p=None,
                 hold: Sequence[str] | None = None):
        f = _model_f(model)
        n, nu = f.size1_in(0), f.size1_in(1)
        if nu != 4:
            raise ValueError(f"model.f takes {nu} controls; expected 4 (blade pitch)")
        if not (np.isfinite(rtol) and rtol > 0):
            raise ValueError(f"rtol must be a positive number, got {rtol}")
        jac_attr = getattr(model, "jac_f", None)
        if jacobian not in ("auto", "model", "ad"):
            raise ValueError(f"jacobian must be 'auto', 'model' or 'ad', got {jacobian!r}")
        if jacobian == "model" and jac_attr is None:
            raise ValueError("jacobian='model' but the model has no jac_f")
        self.p = None
        if p is not None:
            p = np.asarray(p, dtype=float).ravel()
            p0 = getattr(model, "p0", None)
            n_p = p0.size if p0 is not None else 2      # [rho, a_sound] and any design offsets
            if p.size != n_p or not np.all(np.isfinite(p)) or np.any(p[:2] <= 0):
                raise ValueError(f"p must be [rho, a_sound] > 0 [kg/m^3, m/s] (then the model's {n_p - 2} design "
                                 f"offsets), {n_p} finite values, got {p}")
            if p0 is not None and np.allclose(p, p0, rtol=1e-13, atol=0):
                p = None
            elif getattr(model, "f_p", None) is None:
                raise ValueError("p differs from the model's configuration but the model has no f_p")
            self.p = p
        if functions is not None:
            if self.p is not None:
                raise ValueError("functions= integrates the given f at its own atmosphere; p= cannot change it")
            f, jac = functions
            if not (isinstance(f, ca.Function) and isinstance(jac, ca.Function)):
                raise TypeError("functions must be a pair of casadi.Function (f, jac)")
            if f.size1_in(0) != n or f.size1_in(1) != nu or f.size1_out(0) != n:
                raise ValueError(f"functions: f must map (y[{n}], u[{nu}], t) -> y_dot[{n}] like model.f")
            jac_src = f"given ({f.name()}, {jac.name()})"
        elif self.p is not None:
            f, jac = _at_parameters(model.f_p, self.p)
            jac_src = "f_p.jacobian() at p (custom)"
        elif jac_attr is not None and jacobian != "ad":
            jac, jac_src = jac_attr, "model.jac_f (custom)"
        else:
            jac, jac_src = f.jacobian(), "f.jacobian() (custom)"
        self.model = model
        self.n_states = n
        self.rtol = float(rtol)
        #: the tolerance as given (float, per-state tuple, or DEFAULT_ATOL for the natural default)
        #: and its units ("SI" or "rotor")
        self.atol_units = "rotor" if atol is None else "SI"
        if atol is None:
            atol_values = natural_atol(model, DEFAULT_ATOL)
            self.atol = DEFAULT_ATOL
        else:
            atol_values = atol
            self.atol = float(atol) if np.ndim(atol) == 0 else tuple(np.asarray(atol, dtype=float).ravel())
        self.jacobian_source = "CasADi AD of the right-hand side" if jacobian == "ad" else jac_src
        self.uses_model_jacobian = jacobian != "ad" and jac_attr is not None and functions is None and self.p is None
        jac4 = None if jacobian == "ad" else _jacobian4(f, jac, n, nu, "model.jac_f" if jac is jac_attr else "jac")
        abstol, self._scale = _atol_scaling(atol_values, n)
        self.held = _held_states(model, hold, n)
        mask = None
        if self.held:
            mask = np.ones(n)
            mask[list(self.held)] = 0.0
        opts = dict(_DEFAULT_OPTIONS)
        opts.update({"reltol": self.rtol, "abstol": abstol})
        if max_step is not None:
            opts["max_step_size"] = float(max_step)
        opts.update(integrator_options or {})
        self.options = MappingProxyType(opts)
        self._rotor = _rotor_info(model, self.p)
        # One right-hand side for every run and piece: CasADi then reuses its derivative
        # Functions, and a piece's integrator is built in a few hundredths of a second.
        self._progress = _Progress()
        x, tt, p_sym = ca.MX.sym("x", n), ca.MX.sym("t"), ca.MX.sym("p", 9)   # p: u at t_a (4), slope (4), t_a
        rhs = _rhs(f, jac4, self._scale, mask, self._progress, sym=(x, tt, p_sym))
        self._rhs_function = None if jac4 is None else rhs
        self._dae = {"x": x, "t": tt, "p": p_sym, "ode": rhs if jac4 is None else rhs(x, tt, p_sym)}

    def __repr__(self) -> str:
        return (f"Simulator({self.n_states} states, rtol {self.rtol:g}, atol {self._atol_text()}, "
                f"jacobian {self.jacobian_source}{', held ' + str(len(self.held)) if self.held else ''})")

    def _atol_text(self) -> str:
        if self.atol_units == "rotor":
            return f"{self.atol:g} in rotor units (1/Omega, R)"
        return f"{self.atol:g}" if isinstance(self.atol, float) else "per state"

    def _integrator(self, name: str, t0: float, grid: Sequence[float]) -> ca.Function:
        """CVODES on ``[t0, grid]`` with one evaluation of the structured Jacobian per Newton matrix.

        CasADi builds CVODES' ``jacF`` by forward AD of the right-hand side's call node, in
        sweeps of at most ``GlobalOptions.getMaxNumDir()`` (64) directions, and each sweep
        evaluates the custom Jacobian anew: 4 full ``jac_f`` calls for the 218-state model (its
        Jacobian is 88 % dense, so the column colouring needs ~n directions). The limit is raised
        to the state count while the integrator is built (and restored): one sweep, one call.
        """
        previous = ca.GlobalOptions.getMaxNumDir()
        ca.GlobalOptions.setMaxNumDir(max(previous, self.n_states + 16))
        try:
            return ca.integrator(name, "cvodes", self._dae, t0, list(grid), dict(self.options))
        finally:
            ca.GlobalOptions.setMaxNumDir(previous)

    def run(self, y0, u0, inputs: InputHistory | Sequence[InputHistory] | None, t_final: float, *, t0: float = 0.0,
            t_out: Sequence[float] | None = None, dt_out: float | None = None, outputs: bool | Sequence[str] = True,
            progress: bool = True, progress_delay: float = 2.0, label: str = "") -> TimeResponse:
        """Integrate from ``y0`` at ``t0`` to ``t_final`` under ``u0`` plus the inputs.

        Parameters
        ----------
        y0 : array_like, shape (n,)
            State at ``t0`` (the trim state at that azimuth), SI.
        u0 : array_like, shape (4,)
            Trim blade pitch ``[theta_0, theta_1s, theta_1c, theta_t]`` [rad].
        inputs : InputHistory, sequence of them, or None
            Perturbations from ``u0``; stick histories are converted through the aircraft's
            mixing. None: no input.
        t_final : float
            End time [s] (absolute, on the same clock as ``t0`` and the inputs).
        t0 : float
            Start time [s]; blade 1 is at azimuth ``Omega t0``.
        t_out : array_like, optional
            Output times [s] within ``[t0, t_final]``.
        dt_out : float, optional
            Output spacing [s] when ``t_out`` is not given. Default: 5 deg of azimuth for a
            rotor model (0.0032 s at 27 rad/s), else ``(t_final - t0) / 500``.
        outputs : bool or sequence of str
            Evaluate ``model.outputs`` at the output times (all, none, or the named ones).
        progress : bool
            Show a tqdm progress bar (only once a run has lasted ``progress_delay`` seconds).
        label : str
            Name of the run (legend of :func:`plot_response`).

        Returns
        -------
        TimeResponse

        Raises
        ------
        SimulationError
            If CVODES fails (``partial`` holds the response up to the failure).
        KeyboardInterrupt
            On ctrl-C, promptly (at the next evaluation of ``f``); nothing is returned.

        Long by design: one integration loop (input breakpoints, output sampling, the progress bar and
        the partial result on failure) over shared integrator state.
        """
        n, model, rot, scale = self.n_states, self.model, self._rotor, self._scale
        y0 = np.asarray(y0, dtype=float).ravel()
        u0 = np.asarray(u0, dtype=float).ravel()
        if y0.size != n:
            raise ValueError(f"y0: expected {n} values, got {y0.size}")
        if not np.all(np.isfinite(y0)):
            raise ValueError(f"y0: NaN or inf at {', '.join(_names(model, n)[i] for i in np.flatnonzero(~np.isfinite(y0))[:5])}")
        if u0.size != 4 or not np.all(np.isfinite(u0)):
            raise ValueError(f"u0: expected 4 finite blade-pitch values [rad], got {u0.size} values {u0}")
        t0, t_final = float(t0), float(t_final)
        if not (math.isfinite(t0) and math.isfinite(t_final) and t_final > t0):
            raise ValueError(f"t_final = {t_final} s must be finite and exceed t0 = {t0} s")
        if inputs is None:
            hist = zero()
        else:
            hs = [inputs] if isinstance(inputs, InputHistory) else list(inputs)
            if any(h.space == "stick" for h in hs) and rot["controls_data"] is None:
                raise ValueError("stick inputs need the aircraft's control mixing (model.aircraft.controls)")
            hist = combine(hs, rot["controls_data"]) if hs else zero()
        grid = _output_grid(t0, t_final, t_out, dt_out, rot["rotor_speed"])

        from tqdm.auto import tqdm

        bar = tqdm(total=t_final - t0, unit="s", desc=label or "simulate", delay=progress_delay, disable=not progress,
                   leave=False, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")
        cb = self._progress
        cb.start(bar, t0, t_final)
        segments = hist.segments(t0, t_final)
        ys = np.full((grid.size, n), np.nan)
        done = 0                                     # output times produced so far
        if grid[0] <= t0:
            ys[0] = y0
            done = 1
        xk = y0 / scale
        stats = dict.fromkeys(_STAT_KEYS, 0) | dict.fromkeys(_TIME_KEYS, 0.0)
        wall = _time.perf_counter()
        cpu = _time.process_time()
        with interruptible():                        # a ctrl-C inside CVODES: KeyboardInterrupt
            try:
                for si, (ta, tb, va, slope) in enumerate(segments):
                    # output times on (ta, tb]; one within 1e-12 s of tb is taken at tb
                    tol = 1e-12 * max(1.0, abs(tb))
                    stop = done + int(np.searchsorted(grid[done:], tb + tol, side="right"))
                    sel = grid[done:stop]
                    seg_grid = sel.copy()
                    if seg_grid.size and seg_grid[-1] >= tb - tol:
                        seg_grid[-1] = tb
                    else:
                        seg_grid = np.append(seg_grid, tb)
                    integ = self._integrator(f"simulate_piece{si}", ta, seg_grid.tolist())
                    pk = np.concatenate([u0 + va, slope, [ta]])
                    try:
                        res = integ(x0=xk, p=pk)
                    except RuntimeError as exc:
                        if interrupt_noted() or "KeyboardInterrupt" in str(exc):
                            raise KeyboardInterrupt from None
                        why = str(exc).strip().splitlines()[-1]
                        partial = (_assemble(model, grid[:done], ys[:done], hist, u0, rot, {}, label, {"failed": why})
                                   if done else None)
                        raise SimulationError(f"CVODES failed on the piece [{ta:g}, {tb:g}] s after reaching "
                                              f"t = {cb.reached:.6g} s: {why}", partial) from None
                    st = integ.stats()
                    for k in _STAT_KEYS:
                        stats[k] += int(st.get(k, 0))
                    for k in _TIME_KEYS:
                        v = float(st.get(k, 0.0))
                        stats[k] += v if math.isfinite(v) else 0.0
                    xf = np.array(res["xf"]).reshape(n, -1).T * scale       # (len(seg_grid), n)
                    ys[done:stop] = xf[:sel.size]
                    done = stop
                    xk = xf[-1] / scale
            finally:
                cb.stop()
                bar.close()
        wall = _time.perf_counter() - wall
        cpu = _time.process_time() - cpu
        if done != grid.size:  # pragma: no cover - bookkeeping guard
            raise RuntimeError(f"internal error: {done} of {grid.size} output times produced")
        info = {"integrator": f"CVODES BDF (variable order <= {self.options['max_order']}), "
                              f"rtol {self.rtol:g}, atol {self._atol_text()}, {self.options['linear_solver']}",
                "rtol": self.rtol, "atol": self.atol, "atol_units": self.atol_units,
                "jacobian": self.jacobian_source, "held_states": len(self.held),
                "pieces": len(segments),
                "breakpoints": tuple(float(b) for b in hist.breakpoints if t0 < b < t_final),
                "wall_time_s": wall, "process_time_s": cpu, **stats}
        outs = {}
        if outputs:
            w0 = _time.perf_counter()
            outs = _evaluate_outputs(model, grid, ys, hist, u0, outputs, progress, progress_delay, label, p=self.p)
            info["wall_time_outputs_s"] = _time.perf_counter() - w0
        return _assemble(model, grid, ys, hist, u0, rot, outs, label, info)


    def run_trim(self, trim, inputs: InputHistory | Sequence[InputHistory] | None, t_final: float, *,
                 t0: float = 0.0, **kwargs) -> TimeResponse:
        """Integrate from a trim: ``y0 = trim.periodic_state(Omega t0)``, ``u0 = trim.u``.

        Parameters
        ----------
        trim : TrimResult
            A trim of this Simulator's model (same state layout and configuration). Its
            atmosphere ``trim.p`` must be the Simulator's (``Simulator(model, p=trim.p)`` when
            the condition sets its own altitude).
        inputs, t_final, t0, **kwargs
            See :meth:`run`; ``t0`` [s] fixes the start azimuth ``psi_0 = Omega t0`` of blade 1.
        """
        y0, u0 = _trim_start(self.model, trim, t0, self.p)
        label = kwargs.pop("label", "")
        r = self.run(y0, u0, inputs, t_final, t0=t0, label=label, **kwargs)
        info = dict(r.info)
        info["start"] = (f"trim at {trim.condition.airspeed_kn:g} kn, H = {trim.harmonics}, "
                         f"psi_0 = {math.degrees(rotor_speed_of(self.model, self.p) * t0) % 360.0:g} deg")
        return dataclasses.replace(r, info=info)


def _is_trim(obj) -> bool:
    return all(hasattr(obj, k) for k in ("periodic_state", "u", "p", "condition"))


def _trim_start(model, trim, t0: float, p_sim) -> tuple[np.ndarray, np.ndarray]:
    """Initial state and controls of a run from ``trim`` at ``t0``, after consistency checks."""
    tm = getattr(trim, "model", None)
    lay = getattr(model, "states", None)
    if tm is not None and tm is not model:
        if lay is not None and tuple(tm.states.names) != tuple(lay.names):
            raise ValueError(f"the trim is of a model with {tm.n_states} states ({tm.config.aero}); this model has "
                             f"{len(lay.names)} ({getattr(getattr(model, 'config', None), 'aero', '?')}): give the "
                             "model that was trimmed (trim.model)")
        if getattr(tm, "config", None) != getattr(model, "config", None) or (
                getattr(tm.aircraft, "mass", None) != getattr(model.aircraft, "mass", None)):
            raise ValueError("the trim's model differs from this one (configuration or mass): simulate trim.model")
    p_model = getattr(model, "p0", None) if p_sim is None else p_sim
    if p_model is not None and not np.allclose(np.asarray(trim.p, float), p_model, rtol=1e-12, atol=0):
        raise ValueError(f"the trim's atmosphere p = {np.asarray(trim.p).tolist()} differs from the integrated one "
                         f"{np.asarray(p_model).tolist()}: use Simulator(model, p=trim.p)")
    psi0 = rotor_speed_of(model, p_model) * float(t0)
    y0 = np.asarray(trim.periodic_state(psi0), dtype=float).ravel()
    return y0, np.asarray(trim.u, dtype=float).ravel()


def simulate(model, start, *args, t0: float = 0.0, t_out: Sequence[float] | None = None,
             dt_out: float | None = None, outputs: bool | Sequence[str] = True, rtol: float = DEFAULT_RTOL,
             atol: float | Sequence[float] | None = None, max_step: float | None = None, jacobian: str = "auto",
             progress: bool = True, progress_delay: float = 2.0,
             integrator_options: Mapping[str, Any] | None = None, functions=None, hold=None,
             label: str = "", **named) -> TimeResponse:
    """Integrate the model's free flight under pilot inputs.

    Two call forms::

        simulate(model, trim, inputs, t_final, ...)        # from a TrimResult
        simulate(model, y0, u0, inputs, t_final, ...)      # from any state and controls

    From a trim, the run starts on the trimmed periodic orbit at blade-1 azimuth
    ``psi_0 = Omega t0``, ``y0 = trim.periodic_state(psi_0)``, with the trim controls
    ``u0 = trim.u`` and the trim's atmosphere ``trim.p``; the inputs are perturbations from
    ``trim.u``. This is ``Simulator(model, p=trim.p, ...).run_trim(trim, ...)``.

    Parameters
    ----------
    model
        See :class:`Simulator`.
    start : TrimResult or array_like (n,)
        The trim, or the initial state ``y0`` (then the next positional argument is ``u0``).
    inputs, t_final
        Positional (or by keyword): see :meth:`Simulator.run`.
    t0, t_out, dt_out, outputs, progress, progress_delay, label
        See :meth:`Simulator.run`.
    rtol, atol, max_step, jacobian, integrator_options, functions, hold
        See :class:`Simulator`. Defaults: ``rtol = 1e-4`` (:data:`DEFAULT_RTOL`), ``atol = 1e-6``
        in the rotor's natural units (:data:`DEFAULT_ATOL`, :func:`natural_atol`), the model's
        structured Jacobian (``f.jacobian()``) handed to CVODES, dense LAPACK LU.

    Returns
    -------
    TimeResponse

    Examples
    --------
    One-inch right lateral stick step at 0.5 s, ramped over 0.1 s, from the hover trim::

        from helisym.analysis.inputs import step
        tr = helisym.trim(model, FlightCondition.from_knots(0.0))
        r = helisym.simulate(model, tr, step("delta_lat", 1.0, 0.5, ramp=0.1, units="in"), 3.0)
        r.state("p", "deg/s")
    """
    from_trim = _is_trim(start)
    names = ("inputs", "t_final") if from_trim else ("u0", "inputs", "t_final")
    if len(args) > len(names):
        raise TypeError(f"simulate() takes {len(names)} positional arguments after the "
                        f"{'trim' if from_trim else 'initial state'}; got {len(args)}")
    vals = dict(zip(names, args))
    for k, v in named.items():
        if k not in names or k in vals:
            raise TypeError(f"simulate() got an unexpected or repeated argument {k!r}")
        vals[k] = v
    missing = [k for k in names if k not in vals]
    if missing:
        raise TypeError(f"simulate() missing {', '.join(missing)}")
    sim = Simulator(model, rtol=rtol, atol=atol, jacobian=jacobian, max_step=max_step,
                    integrator_options=integrator_options, functions=functions, hold=hold,
                    p=start.p if from_trim and functions is None else None)
    kw = dict(t0=t0, t_out=t_out, dt_out=dt_out, outputs=outputs, progress=progress, progress_delay=progress_delay,
              label=label)
    if from_trim:
        return sim.run_trim(start, vals["inputs"], vals["t_final"], **kw)
    return sim.run(start, vals["u0"], vals["inputs"], vals["t_final"], **kw)


def _names(model, n):
    lay = getattr(model, "states", None)
    return tuple(lay.names) if lay is not None else tuple(f"y{i}" for i in range(n))


def _controls_at(hist: InputHistory, u0: np.ndarray, t: np.ndarray) -> np.ndarray:
    return u0[None, :] + hist.values_at(np.asarray(t, dtype=float), side="right").reshape(-1, 4)


def _assemble(model, t, ys, hist, u0, rot, outs, label, info) -> TimeResponse:
    lay = getattr(model, "states", None)
    n = ys.shape[1]
    names = _names(model, n)
    units = tuple(lay.units) if lay is not None else ("1",) * n
    ounits = {k: OUTPUT_UNITS.get(k, "1") for k in outs}
    return TimeResponse(t=t, y=ys, u=_controls_at(hist, u0, t), u0=u0, state_names=names, state_units=units,
                        inputs=hist, outputs=outs, output_units=ounits, rotor_speed=rot["rotor_speed"],
                        n_blades=rot["n_blades"], r_over_R=rot["r_over_R"], hub_position_b=rot["hub_position_b"],
                        controls_data=rot["controls_data"], info=info, label=label)


def _evaluate_outputs(model, t, ys, hist, u0, which, progress, delay, label, chunk: int = 256, p=None) -> dict:
    fo = getattr(model, "outputs", None)
    fo_p = getattr(model, "info", {}).get("outputs_p") if p is not None else None
    if fo_p is not None:       # outputs at the simulation's density (Simulator(p=...)), not the model's altitude
        fo, p_col = fo_p, np.asarray(p, dtype=float).reshape(-1, 1)
    if fo is None:
        if which is True:
            return {}
        raise ValueError("outputs requested but the model has no outputs Function")
    if not isinstance(fo, ca.Function):
        raise TypeError("model.outputs must be a casadi.Function (y, u, t) -> outputs")
    names = fo.name_out()
    keep = names if which is True else list(which)
    bad = [k for k in keep if k not in names]
    if bad:
        raise KeyError(f"unknown output(s) {', '.join(bad)}; the model gives {', '.join(names)}")
    u = _controls_at(hist, u0, t)
    from tqdm.auto import tqdm

    store = {k: [] for k in keep}
    with tqdm(total=t.size, unit="pt", desc=(label + " " if label else "") + "outputs", delay=delay,
              disable=not progress, leave=False) as bar:
        for a in range(0, t.size, chunk):
            b = min(t.size, a + chunk)
            m = b - a
            args = [ys[a:b].T, u[a:b].T, t[a:b][None, :]] + ([np.repeat(p_col, m, axis=1)] if fo_p is not None else [])
            res = fo.map(m)(*args)
            res = res if isinstance(res, (list, tuple)) else [res]
            for i, k in enumerate(names):
                if k not in store:
                    continue
                r, c = fo.size_out(i)
                arr = np.array(res[i]).reshape(r, m, c).transpose(1, 0, 2)
                if c == 1:
                    arr = arr[:, :, 0]
                    if r == 1:
                        arr = arr[:, 0]
                store[k].append(arr)
            bar.update(m)
    return {k: np.concatenate(v, axis=0) for k, v in store.items()}


# ---- flight-test files and plots -------------------------------------------------------------------
def read_flight_test(path: str | Path, *, units: str | Mapping[str, str] | None = None,
                     ignore_unknown: bool = False) -> ChannelTable:
    """Read a flight-test (or :meth:`TimeResponse.to_csv`) file of response channels.

    The same validation as :func:`helisym.analysis.inputs.from_csv`: a ``t`` column, known
    channel names (rigid-body states ``u v w p q r phi theta psi`` and the pitch and stick
    channels), known units (header ``p [deg/s]`` or ``units=``), strictly increasing finite time,
    finite values. ``ignore_unknown`` skips other columns (e.g. the modal states of a
    ``to_csv`` file) instead of failing.
    """
    known = dict(RIGID_BODY_CHANNELS) | {n: "rad" for n in PITCH_CHANNELS} | {n: "m" for n in STICK_CHANNELS}
    return read_channels(path, known, units=units, ignore_unknown=ignore_unknown)


def _responses(responses, labels):
    if isinstance(responses, TimeResponse):
        responses = [responses]
    if isinstance(responses, Mapping):
        if labels is not None:
            raise ValueError("give labels either as mapping keys or as labels=, not both")
        return [(str(k), v) for k, v in responses.items()]
    responses = list(responses)
    if labels is None:
        labels = [r.label or f"run {i + 1}" for i, r in enumerate(responses)]
    labels = list(labels)
    if len(labels) != len(responses):
        raise ValueError(f"{len(labels)} labels for {len(responses)} responses")
    return list(zip(labels, responses))


def plot_response(responses, channels: Sequence[str] = ("p", "q", "r", "phi", "theta", "psi"), ax=None, *,
                  labels: Sequence[str] | None = None, units: Mapping[str, str] | None = None,
                  relative: bool = False, flight_test=None, flight_test_units: str | Mapping[str, str] | None = None,
                  flight_test_label: str = "flight test", ncols: int = 2, styles: Sequence[Mapping] | None = None,
                  legend: bool = True) -> dict[str, Any]:
    """Overlay time histories of several responses (e.g. quasi-steady and unsteady) and flight test.

    Parameters
    ----------
    responses : TimeResponse, sequence or mapping label -> TimeResponse
    channels : sequence of str
        States, controls (``delta_lat``, ``theta_1c`` ...) or scalar outputs; one axes each.
    ax : matplotlib Axes or sequence of Axes, optional
        One axes per channel; default a new (headless) figure with ``ncols`` columns.
    labels : sequence of str, optional
        Legend entries (default each response's ``label``).
    units : mapping, optional
        Channel -> plotting unit; default deg for angles, deg/s for rates, in for sticks, SI otherwise.
    relative : bool
        Plot changes from the initial value (controls: the input perturbation).
    flight_test : path or ChannelTable, optional
        Measured time histories with (some of) the same channels, read by :func:`read_flight_test`.
        Its values are plotted as they are (with ``relative``, minus their first sample).
    flight_test_units : str or mapping, optional
        Units for flight-test columns whose header has none.
    styles : sequence of mappings, optional
        Line keyword arguments per response.

    Returns
    -------
    dict
        ``axes`` (channel -> Axes), ``lines`` (label -> channel -> Line2D), ``flight_test``
        (channel -> Line2D), ``figure``. Never calls ``show()``.
    """
    runs = _responses(responses, labels)
    channels = list(channels)
    if not channels:
        raise ValueError("no channels to plot")
    if ax is None:
        from matplotlib.figure import Figure

        nrows = int(math.ceil(len(channels) / ncols))
        fig = Figure(figsize=(4.5 * min(ncols, len(channels)), 2.4 * nrows + 0.6))
        axs = fig.subplots(nrows, min(ncols, len(channels)), sharex=True, squeeze=False).ravel()
        for extra in axs[len(channels):]:
            extra.set_visible(False)
        axs = list(axs[:len(channels)])
    else:
        axs = [ax] if not isinstance(ax, (list, tuple, np.ndarray)) else list(np.ravel(ax))
        if len(axs) != len(channels):
            raise ValueError(f"{len(axs)} axes for {len(channels)} channels")
        fig = axs[0].figure
    table = None
    if flight_test is not None:
        table = flight_test if isinstance(flight_test, ChannelTable) else read_flight_test(flight_test, units=flight_test_units)
        if not any(c in table for c in channels):
            raise ValueError(f"{table.path} has none of the plotted channels {', '.join(channels)} "
                             f"(columns: {', '.join(table.columns)})")
    art: dict[str, Any] = {"axes": {}, "lines": {lab: {} for lab, _ in runs}, "flight_test": {}, "figure": fig}
    for c, a in zip(channels, axs):
        si = runs[0][1].channel_unit(c) if runs else (table.si_units.get(c) if table is not None else None)
        unit = (units or {}).get(c) or ("in" if c in STICK_CHANNELS else DISPLAY_UNITS.get(si, None))
        for i, (lab, r) in enumerate(runs):
            kw = dict(styles[i]) if styles is not None else {}
            (ln,) = a.plot(r.t, r.channel(c, unit, relative=relative), label=lab, **kw)
            art["lines"][lab][c] = ln
        if table is not None and c in table:
            v = convert(table[c], table.si_units[c], unit)
            (ln,) = a.plot(table.t, v - (v[0] if relative else 0.0), "k--", lw=1.0, label=flight_test_label)
            art["flight_test"][c] = ln
        a.set_ylabel(f"{'d' if relative else ''}{c} [{unit or si}]")
        a.grid(True, alpha=0.3)
        art["axes"][c] = a
    for a in axs[-min(ncols, len(axs)):]:
        a.set_xlabel("t [s]")
    if legend:
        axs[0].legend(fontsize="small")
    return art
