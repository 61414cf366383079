"""The assembled nonlinear helicopter model ``y_dot = f(y, u, t)`` (seed paper Eq. 1).

State vector (seed paper Eqs. 2-5 and 11), with the default configuration's sizes:

====================  =====  =============================================================
block                 size   content
====================  =====  =============================================================
rigid body            9      ``u v w p q r phi theta psi`` (Eq. 3)
rotor displacements   N M    per mode j: ``q_j0, q_j1c, q_j1s, q_jd`` multiblade coordinates (Eq. 4)
rotor rates           N M    their time derivatives
inflow                6      Peters-He ``a_1^0 a_3^0 a_2^1 a_4^1 b_2^1 b_4^1`` (Eq. 5)
unsteady aero         8 R N  Leishman-Nguyen states by blade, station, state (Eq. 11)
other                 3      tail-rotor inflow, downwash lag, sidewash lag
====================  =====  =============================================================

218 states for 4 blades, 5 modes, 5 unsteady stations. Controls (Eq. 6):
``u = [theta_0, theta_1s, theta_1c, theta_t]``. Time ``t`` enters through the azimuth of blade 1,
``psi = Omega t``.

Mechanics. The body is a rigid airframe carrying N elastic blades whose
equations (:mod:`helisym.model.rotor`) include the hub's motion. d'Alembert's principle gives the
body equations as the balance of every load on the aircraft: blade inertia, weight and airloads
(through the blade Function), airframe inertia and weight, fuselage, empennage and tail-rotor
airloads. The gross weight includes the blades; the inertia data are the airframe's without them
(see :func:`_mass_split`). The equations are linear in the unknown rates
``z = [u_dot v_dot w_dot p_dot q_dot r_dot, q_ddot (blades), inflow_dot]`` (the noncirculatory
unsteady loads and the apparent mass of the wake couple them); ``f`` solves that linear system
exactly, then evaluates the remaining state derivatives explicitly. The residual form
``r(y, y_dot, u, t)`` is available too for the harmonic-balance trim.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import casadi as ca
import numpy as np

from helisym.model import empennage as _emp
from helisym.model import fuselage as _fus
from helisym.model import tail_rotor as _tr
from helisym.model.atmosphere import isa
from helisym.model.blade import modal_analysis
from helisym.model.blade_dynamics import beam_points, block_diagonal, hub_frame
from helisym.model.inflow import build_inflow
from helisym.model.layout import Block, Layout
from helisym.model.mbc import coleman, coleman_derivative, mbc_names
from helisym.model.rigid_body import euler_rates, gravity_body, inertial_load
from helisym.model.symbolic import sum_of_products
from helisym.model import cache as _cache
from helisym.model import validate as _validate
from helisym.model.rotor import (AERO_MODELS, BladeFunctions, aero_stations, build_blade_functions, jacobian_split,
                                 pitch_at_azimuth)

__all__ = ["ModelConfig", "HelicopterModel", "build_model", "state_layout", "parameter_layout", "CONTROL_LAYOUT",
           "DESIGN_PARAMETERS", "DESIGN_UNITS", "COUPLED_BLOCKS", "airframe_mass", "airframe_mass_properties",
           "rotor_speed_of"]

CONTROL_LAYOUT = Layout([Block("pitch", ("theta_0", "theta_1s", "theta_1c", "theta_t"), "rad", "control")])
INFLOW_MODELS = ("peters_he", "pitt_peters", "uniform")
#: Design parameters that :func:`build_model` can make symbolic (``design=``), appended to the
#: model's parameter vector ``p = [rho, a_sound, d...]`` as offsets from the aircraft data (zero
#: by default): the aircraft CG shift in body axes at the fixed reference point (the data's CG,
#: where every load is taken; ``cg_x`` forward, ``cg_y`` to starboard, ``cg_z`` down [m]), the
#: stabilator incidence offset (trailing edge down positive [rad], added to the fixed or scheduled
#: incidence), the tail-rotor cant offset (added to ``tail_rotor.cant`` [rad]), the gross-weight
#: offset ``weight`` [N] (the mass added to or taken from the airframe) and the rotor-speed offset
#: ``rotor_speed`` [rad/s] (added to ``main_rotor.rotor_speed``; the tail rotor, geared to it,
#: turns at the same fraction of its own nominal speed; the blade modes stay those of the
#: build's modal speed, :attr:`ModelConfig.modal_rotor_speed`). Weight and CG offsets
#: follow the mass rule of a model built at that weight and CG (:func:`airframe_mass`: the
#: tabulated inertia about the loading's CG kept), so ``FlightCondition(weight=..., cg_station=...)``
#: on a model that has them as parameters needs no rebuild.
DESIGN_PARAMETERS = ("cg_x", "cg_y", "cg_z", "stabilator_incidence", "tail_rotor_cant", "weight", "rotor_speed")
DESIGN_UNITS = {"cg_x": "m", "cg_y": "m", "cg_z": "m", "stabilator_incidence": "rad", "tail_rotor_cant": "rad",
                "weight": "N", "rotor_speed": "rad/s"}
#: Standard gravity [m/s^2]: weight to mass, as :attr:`helisym.model.aircraft.MassProperties.mass`.
G0 = 9.80665
#: The atmosphere block of every model's parameter vector ``p`` (:func:`parameter_layout`).
ATMOSPHERE_BLOCK = Block("atmosphere", ("rho", "a_sound"), ("kg/m^3", "m/s"), "atmosphere")


def rotor_speed_of(model, p=None) -> float:
    """The rotor speed [rad/s] of ``model`` at the parameters ``p``:
    :meth:`HelicopterModel.rotor_speed` for a model that has it, else the aircraft's
    ``main_rotor.rotor_speed`` (model-like objects of the analysis functions)."""
    speed = getattr(model, "rotor_speed", None)
    return float(speed(p)) if callable(speed) else float(model.aircraft.main_rotor.rotor_speed)


def parameter_layout(design: tuple = ()) -> Layout:
    """The layout of a model's parameter vector ``p``: ``rho`` [kg/m^3], ``a_sound`` [m/s], then the
    design offsets ``design`` (:data:`DESIGN_PARAMETERS`, units :data:`DESIGN_UNITS`) if any."""
    blocks = [ATMOSPHERE_BLOCK]
    if design:
        blocks.append(Block("design", tuple(design), tuple(DESIGN_UNITS[d] for d in design), "design"))
    return Layout(blocks)


#: Largest fidelity counts :func:`build_model` accepts, the CLI's (``helisym.cli.COUNT_LIMITS``; far
#: above any use: the paper's model has 5 modes, 4 elements, 32 and 5 stations).
MAX_COUNTS = {"n_modes": 30, "n_elements": 200, "n_aero_stations": 1000, "n_unsteady_stations": 200}
#: Blade foreshortening options (:class:`ModelConfig`).
FORESHORTENING = ("exact", "quadratic")


@dataclass(frozen=True)
class ModelConfig:
    """Fidelity options: configuration, not code."""

    aero: str = "unsteady"
    inflow: str = "peters_he"
    n_modes: int = 5
    n_elements: int = 4
    n_aero_stations: int = 32
    n_unsteady_stations: int = 5
    altitude: float = 1600.2  #: [m] (5,250 ft, the seed study's)
    stabilator: str | None = None  #: None: the aircraft file's choice
    #: symbolic design offsets (:data:`DESIGN_PARAMETERS`) appended to ``p``; ``None`` (stored for
    #: an empty selection, so that the configuration of a model without them reads as before)
    design: tuple | None = None
    #: axial foreshortening of the blade kinematics: ``"exact"`` (inextensional) or ``"quadratic"``
    #: (the second-order form of the first round, kept to reproduce its spurious trims, #18)
    foreshortening: str = "exact"
    #: rotor speed at which the blade modes are computed [rad/s] (:func:`helisym.model.blade.modal_analysis`);
    #: ``None``: the aircraft's nominal ``main_rotor.rotor_speed``. The modal basis of a model that
    #: has the rotor speed as a parameter, and of a model rebuilt at another speed to compare with it
    modal_rotor_speed: float | None = None

    def __post_init__(self):
        if self.modal_rotor_speed is not None:
            w = float(self.modal_rotor_speed)
            if not (math.isfinite(w) and w > 0.0):
                raise ValueError(f"modal_rotor_speed: got {self.modal_rotor_speed!r}; expected a finite speed > 0 "
                                 "[rad/s] or None")
            object.__setattr__(self, "modal_rotor_speed", w)
        if self.foreshortening not in FORESHORTENING:
            raise ValueError(f"foreshortening must be one of {FORESHORTENING}, got {self.foreshortening!r}")
        design = tuple(self.design or ())
        bad = [d for d in design if d not in DESIGN_PARAMETERS]
        if bad or len(set(design)) != len(design):
            raise ValueError(f"design must be distinct names from {DESIGN_PARAMETERS}, got {self.design!r}")
        object.__setattr__(self, "design", design or None)
        if self.aero not in AERO_MODELS:
            raise ValueError(f"aero must be one of {AERO_MODELS}, got {self.aero!r}")
        if self.inflow not in INFLOW_MODELS:
            raise ValueError(f"inflow must be one of {INFLOW_MODELS}, got {self.inflow!r}")
        for name in ("n_modes", "n_elements", "n_aero_stations", "n_unsteady_stations"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
            if v > MAX_COUNTS[name]:
                raise ValueError(f"{name}: got {v}; expected at most {MAX_COUNTS[name]} (a model that size "
                                 "would take hours to build and gigabytes of memory)")

    @property
    def design_names(self) -> tuple[str, ...]:
        """The design parameters of ``p`` after ``rho, a_sound`` (empty for none)."""
        return tuple(self.design or ())


def _family(label: str) -> str:
    return label.split()[0]


def state_layout(mode_labels, n_blades: int, inflow_names, n_unsteady: int, aero: str) -> Layout:
    """The model's state layout (names, units, groups) for a configuration."""
    mb = mbc_names(n_blades)
    slug = [lab.replace(" ", "") for lab in mode_labels]
    disp = Block("rotor_q", tuple(f"q_{s}_{c}" for s in slug for c in mb), "1",
                 "rotor")
    rate = Block("rotor_q_dot", tuple(f"q_{s}_{c}_dot" for s in slug for c in mb), "1/s", "rotor")
    blocks = [Block("velocity", ("u", "v", "w"), "m/s", "rigid_body"),
              Block("rates", ("p", "q", "r"), "rad/s", "rigid_body"),
              Block("attitude", ("phi", "theta", "psi"), "rad", "rigid_body"),
              disp, rate,
              Block("inflow", tuple(inflow_names), "1", "inflow")]
    if aero == "unsteady":
        blocks.append(Block("unsteady", tuple(f"x{i + 1}_b{k + 1}_s{s + 1}" for k in range(n_blades)
                                              for s in range(n_unsteady) for i in range(8)), "1", "unsteady_aero"))
    blocks.append(Block("other", ("lambda_t", "eps_tail", "sigma_tail"), ("1", "rad", "rad"), "tail"))
    return Layout(blocks)


@dataclass(frozen=True)
class MassSplit:
    """The build's split of the aircraft mass (:func:`_mass_split`), blades at rest at the hub.

    Attributes
    ----------
    airframe_mass : float
        The aircraft's mass less the main-rotor blades [kg].
    airframe_cg_b : numpy.ndarray
        The airframe's mass centre about the reference point (the data CG), body axes [m].
    airframe_inertia : numpy.ndarray
        The airframe's inertia about its own mass centre, body axes [kg m^2].
    """

    airframe_mass: float
    airframe_cg_b: np.ndarray
    airframe_inertia: np.ndarray


@dataclass(frozen=True, eq=False)
class HelicopterModel:
    """A built model: named CasADi Functions and layouts (immutable).

    Attributes
    ----------
    f : casadi.Function
        ``f(y, u, t) -> y_dot`` at the configuration's altitude.
    f_p : casadi.Function
        ``f_p(y, u, t, p) -> y_dot`` with ``p = [rho, a_sound]`` [kg/m^3, m/s], followed by the
        design offsets of ``config.design`` (:data:`DESIGN_PARAMETERS`) if any.
    residual : casadi.Function
        ``residual(y, y_dot, u, t, p) -> r``, zero on the motion (implicit form, trim).
    outputs : casadi.Function
        ``outputs(y, u, t) -> hub loads, section alpha, Mach, C_l ...`` (names in ``output_names``)
        at the configuration's altitude (:attr:`outputs_p` ``(y, u, t, p)`` at any ``p``),
        and the airframe's component loads about the CG in body axes [N, N m]: ``fuselage_*``,
        ``stabilator_*``, ``fin_*``, ``tail_rotor_*`` (``_force_b``, ``_moment_b``), the tail rotor's
        ``tail_rotor_thrust`` [N] and ``tail_rotor_power`` [W], ``stabilator_incidence`` [rad] and
        the main rotor's mean induced inflow ``induced_inflow`` [-, over Omega R];
        with unsteady aerodynamics also ``ln_offset`` (8 n_u, N_b), the offsets ``x - delta`` of the
        Leishman-Nguyen states from the deficit states (:func:`helisym.model.rotor.ln_offset_kernel`).
    states : Layout
    controls : Layout
    fingerprint : str
        Hash of the configuration, the aircraft data and the code version (the cache key of
        :mod:`helisym.model.cache`; empty if the aircraft data cannot be hashed).
    mass_split : MassSplit
        The airframe's mass, CG and inertia of the build (blades excluded).
    inflow_model
        The main-rotor inflow model (:func:`helisym.model.inflow.build_inflow`).
    blade_functions : BladeFunctions
        The blade Functions (value, affine form, Jacobian).
    outputs_p : casadi.Function
        :attr:`outputs` with the parameters ``p`` as a fourth input, for flight conditions away from
        the configuration's altitude and for design offsets.
    reference_functions : mapping
        The unstructured reference graphs ``f_p`` and ``residual`` (tests of the structured ones).
    cache_status : str
        ``"off"``, ``"hit"`` (Functions loaded from the on-disk cache) or ``"miss"`` (built, then
        stored).
    info : mapping
        Read-only, the same derived data under the first round's keys (``fuselage_mass``,
        ``outputs_p``, ``cache``, ...): deprecated, use the fields above.

    Notes
    -----
    Calling the Functions directly (``model.f(y, u, t)``) performs no checks: CasADi propagates
    NaN and reports a wrong size as a sparsity error. The ``evaluate*`` methods are the checked
    numeric entry points (:mod:`helisym.model.validate`).
    """

    aircraft: Any
    config: ModelConfig
    states: Layout
    controls: Layout
    f: ca.Function
    f_p: ca.Function
    residual: ca.Function
    outputs: ca.Function
    modes: Any
    stations: Any
    blade: ca.Function
    p0: np.ndarray
    info: Mapping[str, Any] = field(default_factory=dict)
    fingerprint: str = ""
    mass_split: MassSplit | None = None
    inflow_model: Any = None
    blade_functions: BladeFunctions | None = None
    outputs_p: ca.Function | None = None
    reference_functions: Mapping[str, ca.Function] = field(default_factory=dict)
    cache_status: str = "off"

    def __post_init__(self):
        # ``info``: the same derived data under the first round's keys, read-only (kept for scripts
        # of the first round; use the typed fields)
        legacy = dict(self.info)
        if self.mass_split is not None:
            legacy.update(fuselage_mass=self.mass_split.airframe_mass,
                          fuselage_cg_offset_b=self.mass_split.airframe_cg_b,
                          fuselage_inertia=self.mass_split.airframe_inertia)
        legacy.update({k: v for k, v in (("design", self.config.design_names), ("inflow", self.inflow_model),
                                         ("blade_functions", self.blade_functions), ("outputs_p", self.outputs_p),
                                         ("reference", MappingProxyType(dict(self.reference_functions))),
                                         ("cache", self.cache_status)) if v is not None})
        object.__setattr__(self, "info", MappingProxyType(legacy))
        object.__setattr__(self, "reference_functions", MappingProxyType(dict(self.reference_functions)))

    def generation_functions(self) -> Mapping[str, ca.Function]:
        """``f``, ``f_p`` and ``residual`` in the form for generated code: the same Functions (names,
        inputs, values; their structured Jacobians) assembled around the blade's affine Function
        expanded to one SX Function.

        In the CasADi VM the blade as built -- MX glue (frame terms, modal expansions by constant
        matrices) around mapped SX kernels -- is the faster form; compiled, the glue's small matrix
        products dominate and the expanded blade is straight-line code, about 0.6 of the compiled
        ``f``'s time at 1 MB more C (docs/performance.md). :func:`helisym.codegen.model_functions`
        and :func:`helisym.analysis.response.compile_rhs` generate these (:func:`generated_form`).
        Built on the first call from the model's parts (under a second for the full model) and kept
        by the model for later calls; the rebuilt ``f`` and ``residual`` are checked against the
        model's at a sample state (1e-9 relative, or ``RuntimeError``).

        Returns
        -------
        mapping
            ``{"f", "f_p", "residual"}``.
        """
        kept = self.__dict__.get("_generation")
        if kept is not None:
            return kept
        bf = self.blade_functions
        if bf is None or self.mass_split is None or self.inflow_model is None:
            raise ValueError("generation_functions needs the model's blade Functions, mass split and inflow model "
                             "(a HelicopterModel from build_model)")
        ms = self.mass_split
        asm = _Assembly(ac=self.aircraft, modes=self.modes, stations=self.stations,
                        bfun=dataclasses.replace(bf, affine=bf.affine.expand()), infl=self.inflow_model,
                        lay=self.states, mass=(ms.airframe_mass, ms.airframe_cg_b, ms.airframe_inertia),
                        stabilator=self.config.stabilator, aero=self.config.aero, design=self.config.design_names)
        f_p, f, residual = asm.functions(self.p0)
        rng = np.random.default_rng(13)
        y = 0.01 * rng.normal(size=self.n_states)
        u, yd = np.radians([12.0, 1.0, -1.0, 10.0]), 0.01 * rng.normal(size=self.n_states)
        for what, a, b in (("f", f(y, u, 0.1), self.f(y, u, 0.1)),
                           ("residual", residual(y, yd, u, 0.1, self.p0), self.residual(y, yd, u, 0.1, self.p0))):
            a, b = np.asarray(a, float), np.asarray(b, float)
            if not np.max(np.abs(a - b)) <= 1e-9 * max(1.0, np.max(np.abs(b))):
                raise RuntimeError(f"generation_functions: the rebuilt {what} differs from the model's by "
                                   f"{np.max(np.abs(a - b)):.1e} (largest entry {np.max(np.abs(b)):.1e})")
        out = MappingProxyType({"f": f, "f_p": f_p, "residual": residual})
        object.__setattr__(self, "_generation", out)          # not a field: dataclasses.replace drops it
        return out

    @property
    def parameter_layout(self) -> Layout:
        """The layout of ``p`` (:func:`parameter_layout`): ``rho, a_sound`` and the design offsets."""
        return parameter_layout(self.config.design_names)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Names of the entries of ``p`` (:attr:`p0`): ``rho, a_sound`` and the design offsets."""
        return self.parameter_layout.names

    def rotor_speed(self, p=None) -> float:
        """The main-rotor speed [rad/s] at the parameter vector ``p`` (default :attr:`p0`): the
        aircraft's ``main_rotor.rotor_speed`` plus the design offset ``rotor_speed`` of a model
        built with it (``design=("rotor_speed",)``); the blade azimuth is ``psi = Omega t``."""
        omega = float(self.aircraft.main_rotor.rotor_speed)
        if "rotor_speed" in self.config.design_names:
            pv = np.asarray(self.p0 if p is None else p, dtype=float).ravel()
            omega += float(pv[self.parameter_layout.index("rotor_speed")])
        return omega

    @property
    def n_states(self) -> int:
        """Number of states (218 for the paper configuration)."""
        return self.states.size

    def _checked(self, y, u, t):
        return (_validate.check_state(self, y), _validate.check_controls(self, u),
                _validate.as_scalar("t", t, unit="s"))

    def evaluate(self, y, u, t=0.0) -> np.ndarray:
        """``y_dot = f(y, u, t)`` on numeric arguments, with checks at the API boundary.

        Parameters
        ----------
        y : array_like (n_states,)
            State (layout :attr:`states`, SI).
        u : array_like (4,)
            Blade pitch ``[theta_0, theta_1s, theta_1c, theta_t]`` [rad].
        t : float
            Time [s] (blade 1 at azimuth ``Omega t``).

        Raises
        ------
        helisym.model.validate.InputError
            (a ``ValueError``) for a wrong size or NaN/inf entries, naming the states.
        """
        y, u, t = self._checked(y, u, t)
        return np.array(self.f(y, u, t)).ravel()

    def evaluate_jacobian(self, y, u, t=0.0) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B) = (df/dy, df/du)`` (dense) through the structured Jacobian ``f.jacobian()``.

        The structured Jacobian takes the nominal output ``y_dot = f(y, u, t)`` as its last input
        (CasADi's convention; it is evaluated at those coupled rates), so ``f`` is evaluated first.
        """
        y, u, t = self._checked(y, u, t)
        y_dot = self.f(y, u, t)
        out = self.f.jacobian()(y, u, t, y_dot)
        return np.array(out[0]), np.array(out[1])

    def evaluate_residual(self, y, y_dot, u, t=0.0, p=None) -> np.ndarray:
        """``r = residual(y, y_dot, u, t, p)`` (``p`` defaults to :attr:`p0`), checked."""
        y, u, t = self._checked(y, u, t)
        yd = _validate.as_vector("y_dot", y_dot, self.states, what="the state derivative")
        pv = self.p0 if p is None else _validate.as_vector("p", p, self.parameter_names,
                                                           what="[kg/m^3, m/s, design offsets in SI]")
        return np.array(self.residual(y, yd, u, t, pv)).ravel()

    def evaluate_outputs(self, y, u, t=0.0) -> dict[str, np.ndarray]:
        """The :attr:`outputs` (rotor loads, section alpha, Mach, C_l, ...) as named numpy arrays, checked."""
        y, u, t = self._checked(y, u, t)
        res = self.outputs(y=y, u=u, t=t)
        return {k: np.array(v) for k, v in res.items()}


def generated_form(model) -> Mapping[str, ca.Function]:
    """``f`` and ``residual`` of ``model`` as helisym generates code of them: a
    :class:`HelicopterModel`'s :meth:`~HelicopterModel.generation_functions` (the blades expanded to
    SX), a model-like object's own ``f`` and ``residual``."""
    gen = getattr(model, "generation_functions", None)
    if callable(gen):
        return gen()
    return {"f": model.f, "residual": getattr(model, "residual", None)}


def _mass_split(aircraft, points, n_blades, r_hub_b):
    """Mass, CG offset and inertia of the non-rotating airframe.

    The gross weight includes the blades: the airframe carries ``m - N m_blade``, placed so that
    the aircraft's CG (blades at rest, symmetric about the shaft) is the reference point. The
    inertia data are taken as the airframe's without the main-rotor blades, as in blade-element
    simulations of the GenHel family: the four UH-60A blades alone have a roll inertia about the
    CG (about 6,000 kg m^2) close to the tabulated total ``Ixx`` (6,317 kg m^2), which therefore
    cannot include them. They are about the aircraft CG; the airframe's own are shifted to its CG.
    """
    m_b = float(np.sum(points.mass))
    m_tot = aircraft.mass.mass
    m_f = m_tot - n_blades * m_b
    if m_f <= 0:
        raise ValueError(f"blade mass {n_blades} x {m_b:.1f} kg exceeds the aircraft mass {m_tot:.1f} kg")
    # Blades at rest are symmetric about the shaft: their joint mass centre is the hub centre.
    c_f = -n_blades * m_b * np.asarray(r_hub_b, float) / m_f
    i_f = aircraft.mass.inertia - m_f * (np.dot(c_f, c_f) * np.eye(3) - np.outer(c_f, c_f))
    if np.any(np.linalg.eigvalsh(i_f) <= 0):
        raise ValueError("airframe inertia about its own CG is not positive definite")
    return m_f, c_f, i_f


def blade_parts(aircraft, cfg: ModelConfig):
    """The blade's build-time data of a configuration: ``(modes, points, stations, r_hub_b)`` --
    the modal analysis, the beam points, the aerodynamic and unsteady stations and the hub centre
    in body axes [m], as :func:`build_model` builds its blade from them
    (:func:`helisym.model.rotor.build_blade_functions`)."""
    mr = aircraft.main_rotor
    modes = modal_analysis(mr, mr.rotor_speed if cfg.modal_rotor_speed is None else cfg.modal_rotor_speed,
                           n_elements=cfg.n_elements, n_modes=cfg.n_modes)
    exact_u = cfg.foreshortening == "exact"
    points = beam_points(modes, mr, n_gauss=4, exact_foreshortening=exact_u)
    st = aero_stations(mr, modes, cfg.n_aero_stations, cfg.n_unsteady_stations, exact_foreshortening=exact_u)
    return modes, points, st, aircraft.body_position(mr.hub_station)


def build_model(aircraft=None, *, aero: str = "unsteady", inflow: str = "peters_he", n_modes: int = 5,
                n_elements: int = 4, n_aero_stations: int = 32, n_unsteady_stations: int = 5,
                altitude: float = 1600.2, stabilator: str | None = None, design=None,
                cache: bool | str | _cache.Cache | None = None, foreshortening: str = "exact",
                modal_rotor_speed: float | None = None) -> HelicopterModel:
    """Build the nonlinear helicopter model.

    Parameters
    ----------
    aircraft : Aircraft, optional
        Default: the embedded UH-60A-class aircraft.
    aero : {"unsteady", "quasi_steady"}
        Leishman-Nguyen attached-flow states, or quasi-steady tables with stall.
    inflow : {"peters_he", "pitt_peters", "uniform"}
    n_modes, n_elements : int
        Blade modes kept and finite elements.
    n_aero_stations, n_unsteady_stations : int
        Blade-element stations and unsteady-state stations per blade.
    altitude : float
        ISA altitude of ``f`` [m] (``f_p`` takes the density and speed of sound as inputs).
    design : sequence of str, optional
        Design parameters made symbolic (:data:`DESIGN_PARAMETERS`): ``f_p``, ``residual`` and
        their Jacobians take ``p = [rho, a_sound, d...]`` with the offsets ``d`` in this order
        (``p0`` has them zero, so ``f`` is the nominal aircraft). Default ``None`` (or ``()``):
        ``p = [rho, a_sound]``, today's graphs. The CG offset moves the airframe's mass centre by ``delta m /
        m_f`` (the blades stay with the hub), so the aircraft CG moves by ``delta`` relative to the
        reference point where all loads are taken (the data CG); the airframe's inertia about its
        own mass centre is kept. In steady straight flight this is the same trim as rebuilding the
        aircraft with the CG moved (``FlightCondition(cg_station=...)``).
    foreshortening : {"exact", "quadratic"}
        Axial displacement of the blade kinematics: the exact inextensional one (default), or
        the quadratic form alone, whose lag restoring moment folds near 14 deg (kept only to
        reproduce the spurious trims of issue #18; :mod:`helisym.model.blade_dynamics`).
    cache : bool, path or Cache, optional
        On-disk cache of the built Functions (:mod:`helisym.model.cache`): ``True`` for the
        default directory (``$HELISYM_CACHE_DIR`` or ``~/.cache/helisym``), a path, ``False``
        for none; ``None`` (default) follows ``$HELISYM_CACHE`` and is off when it is unset.
        With a cache, ``f``, ``f_p``, ``residual``, ``outputs``, the structured Jacobian
        ``f.jacobian()``, the blade Functions and the reference graphs are loaded when an entry
        for this configuration, aircraft data and code version exists (about 5x faster than
        building the full model), else built and stored; the cheap Python parts (modes,
        stations, layout, inflow model) are always rebuilt. Off by default: an entry of the
        full model is ~29 MB, written silently into the user's home otherwise.

    Returns
    -------
    HelicopterModel
    """
    from helisym.model.aircraft import load_aircraft

    ac = aircraft if aircraft is not None else load_aircraft()
    cfg = ModelConfig(aero, inflow, n_modes, n_elements, n_aero_stations, n_unsteady_stations, altitude, stabilator,
                      tuple(design or ()), foreshortening, modal_rotor_speed)
    mr = ac.main_rotor
    nb = mr.n_blades
    big_r = mr.radius
    modes, points, st, r_hub = blade_parts(ac, cfg)
    infl = build_inflow(inflow, stations=st.r_over_R, weights=st.weight / big_r, n_blades=nb)
    lay = state_layout(modes.labels, nb, infl.state_names, n_unsteady_stations, aero)
    m_f, c_f, i_f = _mass_split(ac, points, nb, r_hub)
    atm = isa(altitude)
    p0 = parameter_layout(cfg.design_names).pack({"atmosphere": [atm.density, atm.speed_of_sound]}, default=0.0)
    n_p = p0.size

    def build() -> dict:
        """The expensive part: the blade Functions and the assembled graphs."""
        bfun = build_blade_functions(mr, modes, points, st, r_hub_b=r_hub, aero=aero)
        asm = _Assembly(ac=ac, modes=modes, stations=st, bfun=bfun, infl=infl, lay=lay, mass=(m_f, c_f, i_f),
                        stabilator=stabilator, aero=aero, design=cfg.design_names)
        f_p, f, residual = asm.functions(p0)
        outputs, outputs_p = asm.outputs(p0)
        return {"f": f, "f_p": f_p, "residual": residual, "outputs": outputs, "outputs_p": outputs_p,
                "jac_f": f.jacobian(),
                "blade": bfun.blade, "blade_affine": bfun.affine, "blade_jacobian": bfun.jacobian,
                "f_p_core": asm.reference["f_p"], "residual_core": asm.reference["residual"]}

    store = _cache.resolve_cache(cache)
    try:
        key = _cache.fingerprint("model", config=cfg, aircraft=ac)
    except TypeError as exc:  # aircraft data without a canonical form: no key, no cache
        key = ""
        if store is not None:
            import logging

            logging.getLogger("helisym.cache").warning("helisym cache: model not cached (%s)", exc)
    n = lay.size
    col = lambda k: [k, [n, 1]]  # noqa: E731
    ins = [col("y"), ["u", [4, 1]], ["t", [1, 1]]]
    expect = {"f": {"name": "f", "in": ins, "out": [col("y_dot")]},
              "f_p": {"name": "f_p", "in": ins + [["p", [n_p, 1]]], "out": [col("y_dot")]},
              "residual": {"name": "residual", "in": [col("y"), col("y_dot")] + ins[1:] + [["p", [n_p, 1]]],
                           "out": [col("r")]},
              "outputs": {"name": "outputs", "in": ins},
              "outputs_p": {"name": "outputs_p", "in": ins + [["p", [n_p, 1]]]},
              "jac_f": {"in": ins + [col("out_y_dot")],
                        "out": [["jac_y_dot_y", [n, n]], ["jac_y_dot_u", [n, 4]], ["jac_y_dot_t", [n, 1]]]}}
    fns, status = _cache.cached_functions(store, "model", key, build, expect=expect,
                                          meta={"config": dataclasses.asdict(cfg), "aircraft": ac.name})
    bfun = BladeFunctions(blade=fns["blade"], affine=fns["blade_affine"], jacobian=fns["blade_jacobian"])
    return HelicopterModel(aircraft=ac, config=cfg, states=lay, controls=CONTROL_LAYOUT, f=fns["f"], f_p=fns["f_p"],
                           residual=fns["residual"], outputs=fns["outputs"], modes=modes, stations=st,
                           blade=fns["blade"], p0=p0, fingerprint=key,
                           mass_split=MassSplit(airframe_mass=float(m_f), airframe_cg_b=np.asarray(c_f, dtype=float),
                                                airframe_inertia=np.asarray(i_f, dtype=float)),
                           inflow_model=infl, blade_functions=bfun, outputs_p=fns["outputs_p"],
                           reference_functions={"f_p": fns["f_p_core"], "residual": fns["residual_core"]},
                           cache_status=status)


class _Assembly:
    """The assembled equations: constants, the Functions built once, and the graphs of ``f``,
    ``residual`` and their structured Jacobians."""

    def __init__(self, *, ac, modes, stations, bfun, infl, lay, mass, stabilator, aero, design=()):
        mr = ac.main_rotor
        self.design = tuple(design)
        self.p_lay = parameter_layout(self.design)
        self.n_p = self.p_lay.size
        self.i_rho, self.i_a = self.p_lay.index("rho"), self.p_lay.index("a_sound")
        self.m_tot = ac.mass.mass
        self.lay, self.infl, self.bfun = lay, infl, bfun
        self.nb, self.m = mr.n_blades, modes.n_modes
        self.n_a, self.n_u = stations.r_over_R.size, stations.unsteady_r_over_R.size
        self.n_in = infl.layout.size
        self.omega0, self.big_r = mr.rotor_speed, mr.radius
        self.unsteady = aero == "unsteady"
        self.m_f, self.c_f, self.i_f = mass
        self.i_data = np.asarray(ac.mass.inertia, dtype=float)       # about the aircraft CG, blades out
        self.weight_design = "weight" in self.design
        self.t_bh = hub_frame(mr.shaft_tilt)
        self.r_hub = ac.body_position(mr.hub_station)
        self.phase = mr.swashplate_phase
        self.speed_design = "rotor_speed" in self.design
        self.tr = _tr.build_tail_rotor(ac, cant_offset="tail_rotor_cant" in self.design, speed_ratio=self.speed_design)
        self.fus = _fus.build_fuselage(ac)
        self.emp = _emp.build_empennage(ac, schedule=stabilator, incidence_offset="stabilator_incidence" in self.design,
                                        cg_offset=any(d in self.design for d in ("cg_x", "cg_y", "cg_z")))
        self.wake = _fus.build_wake_interference(ac)
        self.i_flap = modes.labels.index("flap 1") if "flap 1" in modes.labels else 0
        self.slope_tip = float(modes.shapes([1.0]).w[0, self.i_flap] / (self.big_r - modes.root_radius))
        # The coupled rates z = [body accelerations, MBC accelerations, inflow rates] (layout order).
        self.z_idx = np.concatenate([np.r_[lay.slice(b)] for b in COUPLED_BLOCKS])
        self.e_idx = np.setdiff1d(np.arange(lay.size), self.z_idx)
        self.n_z = self.z_idx.size
        self.n_mbc = self.nb * self.m
        nb, m, n_a, n_u, n_in = self.nb, self.m, self.n_a, self.n_u, self.n_in
        # Functions built once.
        self.bmap = bfun.affine.map(nb, "serial")
        self.lam_map = _blade_inflow(infl, stations).map(nb, "serial")
        self.wind = _hub_wind(self.t_bh, self.r_hub)
        self.forcing_w = _forcing_matrix(infl, n_a, nb, self.big_r)
        self.r_xd, self.r_tau = _inflow_residual_matrices(infl, self.omega0)   # r_xd at Omega_0 (it is ~ 1/Omega)
        self.couple = _summed_map(_blade_coupling(bfun.affine.sparsity_out("J"), m, nb, n_a, n_u, n_in), nb,
                                  [10], [0, 1, 2, 3, 4, 5])
        self.e_air = _airframe_inertia_matrix(self.m_f, self.c_f, self.i_f)
        self.cg_design = any(d in self.design for d in ("cg_x", "cg_y", "cg_z"))
        if self.cg_design or self.weight_design:
            mfs, cfs, ifs = ca.SX.sym("m_f"), ca.SX.sym("c_f", 3), ca.SX.sym("i_f", 3, 3)
            self.e_air_fn = ca.Function("airframe_inertia_matrix", [mfs, cfs, ifs],
                                        [_airframe_inertia_matrix(mfs, cfs, ifs)])

    def design_value(self, p, name):
        """The design offset ``name`` from ``p`` (``None`` if it is not a design parameter)."""
        return p[self.p_lay.index(name)] if name in self.design else None

    def omega(self, p):
        """The main-rotor speed [rad/s] at ``p``: the nominal one plus the design offset
        ``rotor_speed`` of a model that has it (a constant otherwise)."""
        return self.omega0 + self.design_value(p, "rotor_speed") if self.speed_design else ca.DM(self.omega0)

    def airframe_mass(self, p):
        """``(m, m_f, c_f, I_f)`` of :func:`airframe_mass` at ``p``: constants of the build without the
        weight and CG design offsets."""
        if not (self.weight_design or self.cg_design):
            return self.m_tot, self.m_f, ca.DM(self.c_f), ca.DM(self.i_f)
        dw = self.design_value(p, "weight") if self.weight_design else ca.DM(0.0)
        return airframe_mass(self.m_tot, self.m_f, self.c_f, self.i_data, dw, self.cg_shift(p))

    def cg_shift(self, p):
        """The aircraft CG from the reference point [m], body axes: the design offsets ``cg_x, cg_y,
        cg_z`` (zero for those the model does not have)."""
        zero = ca.DM(0.0)
        return ca.vertcat(*[zero if self.design_value(p, n) is None else self.design_value(p, n)
                            for n in ("cg_x", "cg_y", "cg_z")])

    def airframe_cg(self, p):
        """The airframe's mass centre about the reference point [m] (:func:`airframe_mass`)."""
        return self.airframe_mass(p)[2]

    # -- pieces shared by f (MX) and the Jacobian glue (SX) -------------------------------------
    def kinematics(self, y, u, t, p) -> dict:
        """Blade-frame quantities from the state: multiblade transformation, inflow at the stations
        (value and sensitivities), blade pitch (SX or MX); ``Omega`` the rotor speed at ``p``."""
        nb, m, om = self.nb, self.m, self.omega(p)
        Y = self.lay.unpack(y)
        vel, omg, att = Y["velocity"], Y["rates"], Y["attitude"]
        psi1 = om * t
        psi_k = ca.horzcat(*[psi1 + 2 * np.pi * k / nb for k in range(nb)])       # (1, N)
        tm, tm_inv = coleman(psi1, nb)             # (N, N): rows blades
        dtm = coleman_derivative(psi1, nb)
        d2tm = -_coleman_second(psi1, nb)
        qm = ca.reshape(Y["rotor_q"], nb, m).T       # (M, N) per mode row, MBC columns
        qmd = ca.reshape(Y["rotor_q_dot"], nb, m).T
        mu, lam_f, mu_x, mu_y = self.wind(vel, omg, om * self.big_r)
        # The inflow states are in hub axes (no wind-axis rotation): the azimuth of the inflow
        # harmonics is the blades' own and its rate is Omega.
        th_k, dth_k = pitch_at_azimuth(u, psi_k, self.phase)
        return {
            "Y": Y, "vel": vel, "omg": omg, "att": att, "g_b": gravity_body(att[0], att[1]), "psi_k": psi_k,
            "tm": tm, "tm_inv": tm_inv, "qm": qm,
            "q_b": ca.mtimes(qm, tm.T),                                          # (M, N) blades
            "qd_b": ca.mtimes(qmd, tm.T) + om * ca.mtimes(qm, dtm.T),
            # q_ddot of the blades at zero MBC accelerations
            "qdd0_b": 2 * om * ca.mtimes(qmd, dtm.T) + om**2 * ca.mtimes(qm, d2tm.T),
            "mu": mu, "lam_f": lam_f, "mu_x": mu_x, "mu_y": mu_y,
            "inflow": self.lam_map(x=Y["inflow"], psi=psi_k), "theta": th_k, "theta_dot": om * dth_k,
            "x_u": ca.reshape(Y["unsteady"], 8 * self.n_u, nb) if self.unsteady else ca.DM.zeros(8 * self.n_u, nb),
            "Omega": om,
        }

    def airframe(self, k, u, p, tau) -> dict:
        """Fuselage, empennage and tail rotor loads, inflow wake quantities, explicit rates."""
        vel, omg, Y = k["vel"], k["omg"], k["Y"]
        rho = p[self.i_rho]
        x_in = Y["inflow"]
        dinfo = self.infl.derivative(x_in, tau, k["mu"], k["lam_f"], k["Omega"])
        lam_tot, v_t = dinfo[2], dinfo[3]
        # Longitudinal wake skew for the airframe interference (signed: negative in rearward
        # flight, where the tables' clamp at 0 applies); smooth through hover, unlike |mu|.
        chi = 2.0 * ca.atan(k["mu_x"] / (v_t + lam_tot))
        lam0 = lam_tot - k["lam_f"]
        oth = Y["other"]
        # longitudinal flapping a1f (positive aft tilt) from the first flap mode's cyclic coordinate
        beta_1c = k["qm"][self.i_flap, 1] * self.slope_tip if self.nb >= 3 else 0.0
        a1f = -beta_1c
        # the airframe's wake-interference Functions take lambda_0 over the nominal tip speed
        # (their wake velocity is lambda_0 Omega_0 R): at another rotor speed, lambda_0 Omega / Omega_0
        lam_w = lam0 * (k["Omega"] / self.omega0) if self.speed_design else lam0
        fo = self.fus(v_b=vel, omega_b=omg, rho=rho, lambda_0=lam_w, chi=chi, a1f=a1f)
        extra_e = {} if "stabilator_incidence" not in self.design else {
            "d_incidence": self.design_value(p, "stabilator_incidence")}
        if self.cg_design:
            extra_e["d_cg"] = self.cg_shift(p)
        eo = self.emp(v_b=vel, omega_b=omg, rho=rho, lambda_0=lam_w, chi=chi, a1f=a1f, theta_0=u[0], x_lag=oth[1:3],
                      **extra_e)
        v_tail_air = self.wake(lam_w, chi, a1f)[1]
        extra_t = {} if "tail_rotor_cant" not in self.design else {"d_cant": self.design_value(p, "tail_rotor_cant")}
        if self.speed_design:
            extra_t["speed_ratio"] = k["Omega"] / self.omega0
        to = self.tr(v_b=vel, omega_b=omg, rho=rho, theta_t=u[3], lambda_t=oth[0], v_air_b=v_tail_air, **extra_t)
        att = k["att"]
        return {"force": fo["force_b"] + eo["force_b"] + to["force_b"],
                "moment": fo["moment_b"] + eo["moment_b"] + to["moment_b"], "chi": chi,
                "components": {"fuselage_force_b": fo["force_b"], "fuselage_moment_b": fo["moment_b"],
                               "stabilator_force_b": eo["force_stab_b"], "stabilator_moment_b": eo["moment_stab_b"],
                               "fin_force_b": eo["force_fin_b"], "fin_moment_b": eo["moment_fin_b"],
                               "stabilator_incidence": eo["i_stab"],
                               "tail_rotor_force_b": to["force_b"], "tail_rotor_moment_b": to["moment_b"],
                               "tail_rotor_thrust": to["thrust"], "tail_rotor_power": to["power"],
                               "induced_inflow": lam0},
                "explicit": {"attitude": euler_rates(att[0], att[1], omg[0], omg[1], omg[2]),
                             "rotor_q": Y["rotor_q_dot"], "other": ca.vertcat(to["lambda_t_dot"], eo["x_lag_dot"])}}

    def inertia(self, vel, omg, g_b, acc, omgd, p):
        """The airframe's inertial load ``(f_in, m_in)`` (its own mass, CG offset and inertia)."""
        _, m_f, cf, i_f = self.airframe_mass(p)
        return inertial_load(m_f, cf, i_f, vel, omg, acc, omgd, g_b)

    # -- f: blades once, the coupled linear system, one solve -----------------------------------
    def core(self, y, u, t, p) -> dict:
        """Everything but the solve (MX): ``E z + r0 = 0`` gives the coupled rates ``z``."""
        nb, n_z, n_in = self.nb, self.n_z, self.n_in
        rho, a_snd = p[self.i_rho], p[self.i_a]
        k = self.kinematics(y, u, t, p)
        li, om = k["inflow"], k["Omega"]
        # Blades: value at zero rates and rate Jacobian (rotor.build_blade_functions), once.
        b0 = self.bmap(q=k["q_b"], q_dot=k["qd_b"], x_u=k["x_u"], psi=k["psi_k"], Omega=om,
                       theta=k["theta"], theta_dot=k["theta_dot"], vel_b=k["vel"], omega_b=k["omg"], g_b=k["g_b"],
                       lam=li["lam"], lam_u=li["lam_u"], rho=rho, a_sound=a_snd)
        cp = self.couple(out0=b0["out0"], J=b0["J"], tm_k=ca.reshape(k["tm"].T, 1, nb * nb), tm_inv_k=k["tm_inv"],
                         qdd0=k["qdd0_b"], phi=li["phi"], dlam=li["dlam"], phi_u=li["phi_u"], dlam_u=li["dlam_u"],
                         w_tau=self.forcing_w(k["psi_k"], rho, om), Omega=om)
        # Inflow equations (linear in the inflow rates and the forcing).
        x_in = k["Y"]["inflow"]
        res_in0 = self.infl.residual_hub(x_in, ca.DM.zeros(n_in), cp["tau0"], k["mu_x"], k["mu_y"], k["lam_f"], om)
        r_xd = self.r_xd * (self.omega0 / om) if self.speed_design else self.r_xd
        e_in = ca.horzcat(ca.MX(n_in, n_z - n_in), r_xd) + ca.mtimes(self.r_tau, cp["E_tau"])
        # Airframe loads and inertia (the inertia is linear in the body accelerations).
        af = self.airframe(k, u, p, cp["tau0"])
        zero3 = ca.DM.zeros(3)
        f_in0, m_in0 = self.inertia(k["vel"], k["omg"], k["g_b"], zero3, zero3, p)
        r_body = cp["r_body"] + ca.vertcat(af["force"] + f_in0, af["moment"] + m_in0)
        if self.cg_design or self.weight_design:
            _, m_f, _, i_f = self.airframe_mass(p)
            e_air = self.e_air_fn(m_f, self.airframe_cg(p), i_f)
        else:
            e_air = ca.DM(self.e_air)
        e_body = cp["E_body"] + ca.horzcat(e_air, ca.MX(6, n_z - 6))
        return {"E": ca.vertcat(e_body, cp["E_rot"], e_in), "r0": ca.vertcat(r_body, cp["r_rot"], res_in0),
                "cp": cp, "b0": b0, "chi": af["chi"], "mu": k["mu"], "explicit": af["explicit"]}

    def rate_blocks(self, c, z) -> dict:
        """State derivative blocks given the coupled rates ``z``."""
        nb, n_mbc = self.nb, self.n_mbc
        blocks = dict(c["explicit"])
        blocks.update({"velocity": z[0:3], "rates": z[3:6], "rotor_q_dot": z[6:6 + n_mbc], "inflow": z[6 + n_mbc:]})
        if self.unsteady:
            # x_u_dot = f_U, affine in z (the noncirculatory inputs alpha_u_dot).
            blocks["unsteady"] = -ca.vec(c["cp"]["o_x"] + ca.mtimes(c["cp"]["Jz_x"], ca.kron(ca.DM.eye(nb), z)))
        return blocks

    # -- the residual from the blades' outputs at given rates (Jacobian glue, SX) ---------------
    def blade_inputs(self, k, u, p, z, as_dict: bool = False):
        """The blades' inputs (stacked in the blade Function's input order, one column per blade;
        or by name with ``as_dict``) for the coupled rates ``z`` (``x_u_dot`` zero: the unsteady
        rows are explicit)."""
        nb, m, n_mbc = self.nb, self.m, self.n_mbc
        li = k["inflow"]
        acc, omgd, z_in = z[0:3], z[3:6], z[6 + n_mbc:]
        qmdd = ca.reshape(z[6:6 + n_mbc], nb, m).T
        qdd_b = ca.mtimes(qmdd, k["tm"].T) + k["qdd0_b"]
        rep = lambda v: ca.repmat(v, 1, nb)  # noqa: E731

        parts = {"q": k["q_b"], "q_dot": k["qd_b"], "q_ddot": qdd_b, "x_u": k["x_u"],
                 "x_u_dot": ca.DM.zeros(8 * self.n_u, nb), "psi": k["psi_k"], "Omega": rep(k["Omega"]),
                 "theta": k["theta"], "theta_dot": k["theta_dot"], "vel_b": rep(k["vel"]), "omega_b": rep(k["omg"]),
                 "acc_b": rep(acc), "omega_dot_b": rep(omgd), "g_b": rep(k["g_b"]), "lam": li["lam"],
                 "lam_dot": _per_blade_times(li["phi"], z_in, nb) + li["dlam"] * k["Omega"],
                 "lam_u": li["lam_u"], "lam_u_dot": _per_blade_times(li["phi_u"], z_in, nb) + li["dlam_u"] * k["Omega"],
                 "rho": rep(p[self.i_rho]), "a_sound": rep(p[self.i_a])}
        if as_dict:
            return parts
        return ca.vertcat(*[parts[n] for n in self.bfun.blade.name_in()])

    def residual_from_blades(self, k, u, p, z, b):
        """The residual (layout order; explicit rows at zero ``y_dot``) from the blades' affine
        outputs ``b`` (stacked, one column per blade) at the rates ``z``."""
        m, n_a, n_mbc = self.m, self.n_a, self.n_mbc
        res_b, f_b, m_b = b[0:m, :], b[m:m + 3, :], b[m + 3:m + 6, :]
        normal, x_res = b[m + 6:m + 6 + n_a, :], b[m + 6 + n_a:, :]
        rho = p[self.i_rho]
        tau = self.infl.forcing(normal, k["psi_k"], rho, k["Omega"], self.big_r)
        x_in = k["Y"]["inflow"]
        res_in = self.infl.residual_hub(x_in, z[6 + n_mbc:], tau, k["mu_x"], k["mu_y"], k["lam_f"], k["Omega"])
        af = self.airframe(k, u, p, tau)
        f_in, m_in = self.inertia(k["vel"], k["omg"], k["g_b"], z[0:3], z[3:6], p)
        res_mbc = ca.mtimes(res_b, k["tm_inv"].T)                              # (M, N) multiblade
        blocks = {"velocity": ca.sum2(f_b) + af["force"] + f_in, "rates": ca.sum2(m_b) + af["moment"] + m_in,
                  "rotor_q_dot": ca.reshape(res_mbc.T, n_mbc, 1), "inflow": res_in}
        blocks.update({key: -v for key, v in af["explicit"].items()})
        if self.unsteady:
            blocks["unsteady"] = ca.vec(x_res)
        return self.lay.pack(blocks)

    def jacobian_core(self) -> ca.Function:
        """``(y, u, t, p, z) -> (dr/dw, dr/dz)``, ``w = [y; u; t; p]``: the residual's partial
        derivatives at the coupled rates ``z`` (the explicit rates enter with the identity).

        Structured chain rule: the blades' inputs from the state and the residual from the
        blades' outputs differentiated symbolically (SX, sparse); the blades' own Jacobians from
        :attr:`helisym.model.rotor.BladeFunctions.jacobian`, mapped:
        ``dr/dw = dpost/dw + dpost/dB BD(dB/dbeta) dbeta/dw`` (and the same for ``z``).
        """
        nb, n = self.nb, self.lay.size
        sizes_w = (("y", n), ("u", 4), ("t", 1), ("p", self.n_p), ("z", self.n_z))
        ys, us, ts, ps, zs = (ca.SX.sym(k, s) for k, s in sizes_w)
        w = ca.vertcat(ys, us, ts, ps)
        k = self.kinematics(ys, us, ts, ps)
        beta = self.blade_inputs(k, us, ps, zs)
        n_beta = beta.size1()
        pre_val = ca.Function("assembly_pre", [ys, us, ts, ps, zs], [beta])
        pre, pre_c = jacobian_split("assembly_pre_jacobian", [ys, us, ts, ps, zs], [ca.vec(beta)] * 2, [w, zs])
        n_b = self.bfun.jacobian.size1_out(0)
        bs = ca.SX.sym("B", n_b, nb)
        r = self.residual_from_blades(k, us, ps, zs, bs)
        post, post_c = jacobian_split("assembly_post_jacobian", [ys, us, ts, ps, zs, bs], [r] * 3,
                                      [w, zs, ca.vec(bs)])
        ym, um, tm, pm, zm = (ca.MX.sym(k, s) for k, s in sizes_w)
        beta_m = pre_val(ym, um, tm, pm, zm)
        jbw, jbz = (c + v for c, v in zip(pre_c, pre(ym, um, tm, pm, zm)))
        bj = self.bfun.jacobian
        sizes = [bj.size1_in(i) for i in range(bj.n_in())]
        rows = ca.vertsplit(beta_m, np.cumsum([0] + sizes).tolist())
        bo = bj.map(nb, "serial")(*rows)
        bd = block_diagonal(bo[1], n_b, nb, n_beta)
        pw, pz, pb = (c + v for c, v in zip(post_c, post(ym, um, tm, pm, zm, bo[0])))
        # the product accumulated into the pattern of the sum (no projections for the "+")
        r_w = sum_of_products(pw, [(pb, ca.mtimes(bd, jbw))])
        r_z = sum_of_products(pz, [(pb, ca.mtimes(bd, jbz))])
        outs, onames = [r_w, r_z], ["dr_dw", "dr_dz"]
        if self.unsteady:
            # The unsteady rows of dr/dz as factors (rotor._Blade._unsteady_rate_factors): the
            # stations' gains K1 and d alpha_u_dot / dz (n_u N, n_z), r_z[unsteady] = -BD(K1) A.
            a_u = ca.mtimes(block_diagonal(bo[3], self.n_u, nb, n_beta), jbz)
            outs, onames = outs + [bo[2], a_u], onames + ["K1", "dalpha_u_dot_dz"]
        return ca.Function("residual_partials", [ym, um, tm, pm, zm], outs, ["y", "u", "t", "p", "z"], onames)

    # -- the Functions ----------------------------------------------------------------------------
    def functions(self, p0):
        lay, n = self.lay, self.lay.size
        y = ca.MX.sym("y", n)
        ydot = ca.MX.sym("y_dot", n)
        u = ca.MX.sym("u", 4)
        t = ca.MX.sym("t")
        n_p = self.n_p
        p = ca.MX.sym("p", n_p)
        z_idx, e_idx, n_mbc = self.z_idx.tolist(), self.e_idx.tolist(), self.n_mbc
        c = self.core(y, u, t, p)
        # Implicit residual r(y, y_dot, u, t, p).
        zs = ydot[z_idx]
        r_z = ca.mtimes(c["E"], zs) + c["r0"]
        YD = lay.unpack(ydot)
        g_rates = self.rate_blocks(c, zs)
        blocks = {b.name: YD[b.name] - g_rates[b.name] for b in lay.blocks
                  if b.name not in COUPLED_BLOCKS}
        blocks.update({"velocity": r_z[0:3], "rates": r_z[3:6], "rotor_q_dot": r_z[6:6 + n_mbc],
                       "inflow": r_z[6 + n_mbc:]})
        r_expr = lay.pack(blocks)
        # Explicit f: solve the coupled rates.
        z_sol = -ca.solve(c["E"], c["r0"], _LINSOL)
        ydot_expr = lay.pack(self.rate_blocks(c, z_sol))
        self._solution = (y, u, t, p, c, z_sol)
        # Structured Jacobians (implicit-function theorem on the residual).
        partials = self.jacobian_core()
        perm = np.argsort(np.concatenate([self.z_idx, self.e_idx])).tolist()
        n_e = len(e_idx)
        e_cols = ca.DM(ca.Sparsity.triplet(n, n_e, e_idx, list(range(n_e))), 1.0)
        dydot_dw = self._implicit_step(partials)
        out = ca.MX.sym("out_y_dot", n)
        jw = dydot_dw(y, u, t, p, out)
        split = [0, n, n + 4, n + 5, n + 5 + n_p]
        jac_fp = ca.Function("jac_f_p", [y, u, t, p, out], ca.horzsplit(jw, split),
                             ["y", "u", "t", "p", "out_y_dot"], ["jac_y_dot_y", "jac_y_dot_u", "jac_y_dot_t", "jac_y_dot_p"])
        opts = lambda jac: {"custom_jacobian": jac, "jac_penalty": 0, "never_inline": True,  # noqa: E731
                            "enable_forward": False, "enable_reverse": False}
        # The graphs themselves ("core", plain CasADi AD: the reference for checks) and the public
        # Functions, which call them and carry the structured Jacobians.
        f_p_core = ca.Function("f_p_core", [y, u, t, p], [ydot_expr], ["y", "u", "t", "p"], ["y_dot"])
        # Fresh symbols for the wrappers: a Function called on its own input symbols returns its
        # expressions instead of a call node.
        y2, ydot2, u2, t2, p2 = (ca.MX.sym(v.name(), v.sparsity()) for v in (y, ydot, u, t, p))
        f_p = ca.Function("f_p", [y2, u2, t2, p2], [f_p_core(y2, u2, t2, p2)], ["y", "u", "t", "p"], ["y_dot"],
                          opts(jac_fp))
        jw0 = dydot_dw(y, u, t, ca.DM(p0), out)
        jac_f = ca.Function("jac_f", [y, u, t, out], ca.horzsplit(jw0, split)[:3], ["y", "u", "t", "out_y_dot"],
                            ["jac_y_dot_y", "jac_y_dot_u", "jac_y_dot_t"])
        f = ca.Function("f", [y2, u2, t2], [f_p_core(y2, u2, t2, ca.DM(p0))], ["y", "u", "t"], ["y_dot"], opts(jac_f))
        out_r = ca.MX.sym("out_r", n)
        r_w, r_z, *_ = partials(y, u, t, p, zs)
        r_ydot = ca.horzcat(r_z, e_cols)[:, perm]
        jac_r = ca.Function("jac_residual", [y, ydot, u, t, p, out_r],
                            [r_w[:, 0:n], r_ydot, r_w[:, n:n + 4], r_w[:, n + 4], r_w[:, n + 5:n + 5 + n_p]],
                            ["y", "y_dot", "u", "t", "p", "out_r"],
                            ["jac_r_y", "jac_r_y_dot", "jac_r_u", "jac_r_t", "jac_r_p"])
        residual_core = ca.Function("residual_core", [y, ydot, u, t, p], [r_expr], ["y", "y_dot", "u", "t", "p"],
                                    ["r"])
        residual = ca.Function("residual", [y2, ydot2, u2, t2, p2], [residual_core(y2, ydot2, u2, t2, p2)],
                               ["y", "y_dot", "u", "t", "p"], ["r"], opts(jac_r))
        self.reference = {"f_p": f_p_core, "residual": residual_core}
        return f_p, f, residual

    def _implicit_step(self, partials):
        """``(y, u, t, p, y_dot) -> d y_dot / d w`` (MX, the state's order) from ``partials``
        (:meth:`jacobian_core`): the implicit-function theorem on the residual.

        The coupled rates' rows are ``dz = -D`` with ``D = r_z[z]^-1 r_w[z]``, the explicit rates'
        rows ``-(r_w[e] + r_z[e] dz)``, as ``-E r_w + (E r_z - Z) D`` (E: the explicit rows, Z: the
        coupled rows' places): the same pattern and values (to round-off: the sums run in another
        order) as stacking and permuting the two, without the stacking's intermediate 218 x 225
        matrices (issue #13: the C's sparsity patterns and copies; validation MC11). Of the explicit
        rows only the unsteady ones depend on z, rank one per station: ``E r_z = -S BD(K1) A`` (S
        their places), so ``E r_z D = -S BD(K1) (A D)``, a product by the ``n_u N`` rows of A
        instead of the ``8 n_u N`` of ``r_z[unsteady]`` (validation MC12); without unsteady states
        ``E r_z`` is zero.
        """
        n = self.lay.size
        z_idx, e_idx = self.z_idx.tolist(), self.e_idx.tolist()
        u_rows = self.lay.slice("unsteady") if self.unsteady else slice(0, 0)
        u_idx = list(range(u_rows.start, u_rows.stop))
        if set(partials.sparsity_out(1).row()) & (set(e_idx) - set(u_idx)):
            raise RuntimeError("structured Jacobian: an explicit row other than the unsteady states depends on the "
                               "coupled rates; the implicit-function step here does not apply")
        e_rows = ca.DM(ca.Sparsity.triplet(n, n, e_idx, e_idx), 1.0)           # keeps the explicit rows
        z_rows = ca.DM(ca.Sparsity.triplet(n, len(z_idx), z_idx, list(range(len(z_idx)))), 1.0)
        scatter = ca.DM(ca.Sparsity.triplet(n, len(u_idx), u_idx, list(range(len(u_idx)))), -1.0)   # -S

        def dydot_dw(yy, uu, tt, pp, yd):
            r_w, r_z, *factors = partials(yy, uu, tt, pp, yd[z_idx])
            d = ca.solve(r_z[z_idx, :], r_w[z_idx, :], _LINSOL)
            # -E r_w - Z D (+ the unsteady term), every product accumulated into the pattern of
            # the whole sum (symbolic.sum_of_products)
            terms = [(-e_rows, r_w), (-z_rows, d)]
            if factors:
                k1, a_u = factors
                gain = ca.mtimes(scatter, block_diagonal(k1, 8, k1.size2(), 1))      # (n, n_u N): -S BD(K1)
                terms.append((gain, ca.mtimes(a_u, d)))
            return sum_of_products(None, terms)

        return dydot_dw

    def outputs(self, p0):
        y, u, t, p, c, z_sol = self._solution
        cp = c["cp"]
        loads = cp["r_body"] + ca.mtimes(cp["E_body"], z_sol)                 # the blades' loads
        tau = cp["tau0"] + ca.mtimes(cp["E_tau"], z_sol)
        # Section quantities from the blades at the solved rates: the unsteady C_l then includes
        # the noncirculatory part driven by the accelerations (alpha_u_dot), which the blades'
        # zero-rate split (b0) leaves out.
        k = self.kinematics(y, u, t, p)
        parts = self.blade_inputs(k, u, p, z_sol, as_dict=True)
        blades = self.bfun.blade.map(self.nb, "serial")(**{n: parts[n] for n in self.bfun.blade.name_in()})
        # Airframe component loads (about the CG, body axes) at the solved rates, for load and power
        # breakdowns (helisym.trim.breakdown); the same expressions as in f.
        comp = self.airframe(k, u, p, tau)["components"]
        out_exprs = [loads[0:3], loads[3:6], blades["alpha"], blades["mach"], blades["cl"], tau, c["chi"], c["mu"],
                     *comp.values()]
        outputs = ca.Function("outputs_p", [y, u, t, p], out_exprs, ["y", "u", "t", "p"],
                              ["rotor_force_b", "rotor_moment_b", "alpha", "mach", "cl", "tau", "chi", "mu",
                               *comp.keys()])
        ys, us, ts, ps = (ca.MX.sym(v.name(), v.sparsity()) for v in (y, u, t, p))
        names = list(outputs.name_out())
        outs, outs_p = list(outputs(ys, us, ts, ca.DM(p0))), list(outputs(ys, us, ts, ps))
        if self.unsteady:
            # ln_offset (8 n_u, N_b): x - delta, the offsets of the Leishman-Nguyen states from the
            # deficit states carried (rotor.ln_offset_kernel), stacked like the unsteady states. A
            # function of the state and the controls only, kept out of the rate solve so that its
            # Jacobian (the change to Leishman-Nguyen coordinates, analysis/linearize.py) is cheap.
            off_of = lambda pp: self._ln_offset(ys, us, ts, pp)  # noqa: E731
            outs.append(off_of(ca.DM(p0)))
            outs_p.append(off_of(ps))
            names.append("ln_offset")
        # ln_offset stays outside the call of the rate-solving part (its Jacobian must not go
        # through the blades' rate solve: linearize.ln_offset_functions)
        at_p0 = ca.Function("outputs", [ys, us, ts], outs, ["y", "u", "t"], names)
        outputs_p = ca.Function("outputs_p", [ys, us, ts, ps], outs_p, ["y", "u", "t", "p"], names)
        return at_p0, outputs_p

    def _ln_offset(self, ys, us, ts, ps):
        """``x - delta`` of the Leishman-Nguyen states (8 n_u, N_b) at ``(y, u, t, p)``."""
        nb, ks = self.nb, self.kinematics(ys, us, ts, ps)
        rep = lambda v: ca.repmat(v, 1, nb)  # noqa: E731
        off = self.bfun.ln_offset.map(nb, "serial")(
            q=ks["q_b"], q_dot=ks["qd_b"], psi=ks["psi_k"], Omega=rep(ks["Omega"]), theta=ks["theta"],
            vel_b=rep(ks["vel"]), omega_b=rep(ks["omg"]), lam_u=ks["inflow"]["lam_u"])
        return off["ln_offset"]


#: Linear solver of the coupled rate system (dense, 32 x 32 for the default model) and of the
#: Jacobian's implicit-function solve: CasADi's QR, which code generation supports (LAPACK's LU is
#: a little faster in the VM but cannot be generated).
_LINSOL = "qr"
#: The state blocks whose rates are coupled through the accelerations (``z``: body accelerations,
#: MBC accelerations, inflow rates), solved together; the other blocks' rates are explicit.
COUPLED_BLOCKS = ("velocity", "rates", "rotor_q_dot", "inflow")

# Derivatives of f, f_p and residual: each carries its structured Jacobian (``custom_jacobian``)
# and has CasADi's forward and reverse AD of its graph disabled, so that every derivative request
# -- ``jacobian``, ``jtimes``, ``gradient``, the forward and reverse Functions that ``map``,
# integrators and NLP solvers build -- goes through that Jacobian (CasADi then multiplies it with
# the seeds). AD of the graph would differentiate the blades' rate Jacobians (second order) at
# about three evaluations of f per direction; the structured Jacobian costs about eight for all
# directions.


def _summed_map(fun: ca.Function, n: int, reduce_in, reduce_out):
    """``fun`` mapped ``n`` times with the outputs ``reduce_out`` summed, as a callable returning a
    dict. Structurally empty outputs are not reduced by the map (CasADi's code generator fails on
    them) but returned as zeros."""
    sums = [i for i in reduce_out if fun.sparsity_out(i).nnz() > 0]
    mapped = fun.map(f"{fun.name()}_map", "serial", n, reduce_in, sums)

    def call(**kwargs):
        res = mapped(**kwargs)
        for i in reduce_out:
            if i not in sums:
                res[fun.name_out(i)] = ca.MX(fun.sparsity_out(i).size1(), fun.sparsity_out(i).size2())
        return res
    return call


def _per_blade_times(phi, z_in, nb: int):
    """``[phi_1 z_in, ..., phi_N z_in]`` for ``phi = [phi_1, ..., phi_N]`` (horizontal blocks)."""
    return ca.mtimes(phi, ca.kron(ca.DM.eye(nb), z_in))


def _blade_inflow(infl, st) -> ca.Function:
    """Induced inflow at one blade's stations and its sensitivities (SX).

    ``(x, psi) -> lam (n_a), phi = d lam / dx, dlam = d lam / d psi`` at the aerodynamic stations and
    ``lam_u, phi_u, dlam_u`` at the unsteady ones, for the blade at (wind-relative) azimuth ``psi``.
    The inflow is linear in the states, so ``lam_dot = phi x_dot + dlam psi_dot``. Evaluated with
    a one-blade copy of the inflow model (:func:`helisym.model.inflow.build_inflow` with the same
    states), whose matrix form shares the azimuthal harmonics between the stations.
    """
    n_in = infl.layout.size
    x = ca.SX.sym("x", n_in)
    psi = ca.SX.sym("psi")
    outs = []
    for r in (st.r_over_R, st.unsteady_r_over_R):  # aerodynamic and unsteady stations
        if r.size >= 2:
            one = build_inflow(infl.model, states=infl.states if infl.model == "peters_he" else None,
                               stations=r, n_blades=1)
            lam = one.inflow(x, ca.DM(r), psi)
        else:
            lam = infl.inflow_point(x, float(r[0]), psi)
        outs += [lam, ca.jacobian(lam, x), ca.jacobian(lam, psi)]
    return ca.Function("blade_inflow", [x, psi], ca.cse(outs), ["x", "psi"],
                       ["lam", "phi", "dlam", "lam_u", "phi_u", "dlam_u"])


def _hub_wind(t_bh, r_hub) -> ca.Function:
    """``(V, omega, Omega R) -> mu, lambda_f, mu_x, mu_y``: the hub's wind in units of the tip speed (SX).

    ``mu_x, mu_y`` are the downstream components of the in-plane wind in hub axes (``mu_x > 0`` in
    forward flight, ``psi = 0`` over the tail): the inflow works in hub axes with them
    (:func:`helisym.model.inflow.hub_gain_matrix`), smooth through hover, where a wind direction
    is undefined. ``mu`` is their magnitude (reported, and in the mass-flow parameter through
    ``mu^2`` only).
    """
    vel, omg, tip_speed = ca.SX.sym("vel_b", 3), ca.SX.sym("omega_b", 3), ca.SX.sym("tip_speed")
    v_hub = ca.mtimes(ca.DM(t_bh).T, vel + ca.cross(omg, ca.DM(r_hub)))   # hub velocity, hub axes
    mu = ca.sqrt(v_hub[0] ** 2 + v_hub[1] ** 2 + 1e-8) / tip_speed
    lam_f = -v_hub[2] / tip_speed
    # the air moves past the hub at -v_hub: downstream along +x for forward flight, and the
    # downstream azimuth atan2(-v_y, v_x) (psi increases with the rotation) gives mu_y = -v_y
    mu_x, mu_y = v_hub[0] / tip_speed, -v_hub[1] / tip_speed
    return ca.Function("hub_wind", [vel, omg, tip_speed], [mu, lam_f, mu_x, mu_y], ["vel_b", "omega_b", "tip_speed"],
                       ["mu", "lambda_f", "mu_x", "mu_y"])


def _forcing_matrix(infl, n_a: int, nb: int, radius: float) -> ca.Function:
    """``(psi (1, N), rho, Omega) -> W`` (n_in, n_a N): the inflow forcing ``tau = W vec(L_sec)`` (linear)."""
    l_sec = ca.SX.sym("L", n_a, nb)
    psi = ca.SX.sym("psi", 1, nb)
    rho, omega = ca.SX.sym("rho"), ca.SX.sym("Omega")
    tau = infl.forcing(l_sec, psi, rho, omega, radius)
    w = ca.substitute(ca.jacobian(tau, ca.vec(l_sec)), ca.vec(l_sec), ca.DM.zeros(n_a * nb))
    return ca.Function("inflow_forcing_matrix", [psi, rho, omega], [w], ["psi", "rho", "Omega"], ["W"])


def _inflow_residual_matrices(infl, omega: float):
    """``d res / d x_dot`` and ``d res / d tau`` of the inflow residual (constant: it is linear in both)."""
    n = infl.layout.size
    args = [ca.SX.sym(k, n) for k in ("x", "x_dot", "tau")] + [ca.SX.sym(k) for k in ("mu_x", "mu_y", "lam_f")]
    res = infl.residual_hub(*args, omega)
    jac = ca.Function("j", args, [ca.jacobian(res, args[1]), ca.jacobian(res, args[2])])
    a, b = jac(0.1 * np.ones(n), 0, 0, 0.1, 0.02, 0.01)
    return ca.DM(a), ca.DM(b)


def airframe_mass(m, m_f, c_f, inertia, d_weight=0.0, d_cg=(0.0, 0.0, 0.0)):
    """Aircraft mass, airframe mass, CG and central inertia with the weight and CG offsets.

    The rule of a model *built* at the weight ``W + d_weight`` with its CG at ``d_cg`` (body axes)
    from the reference point (:func:`_mass_split`), so that one built model with these offsets as
    parameters and a rebuilt model describe the same aircraft:

    - mass ``m' = m + dm``, ``dm = d_weight / g0``, joining the airframe: ``m_f' = m_f + dm``;
    - the CG shift carried by the airframe alone (the blades stay with the hub): airframe mass
      centre ``c_f' = c_f m_f / m_f' + (m' / m_f') d_cg`` about the reference point, so that the
      aircraft's (blades at the hub) is ``d_cg``;
    - the tabulated inertia ``inertia`` taken about the aircraft CG of the loading, blades
      excluded, as the data give it: the airframe's central inertia is
      ``I - m_f' (|e|^2 1 - e e^T)`` with ``e = c_f' - d_cg`` its mass centre about that CG.

    The loads stay taken about the reference point (the data's CG): only the reference point
    differs from a rebuilt model, whose reference point is the new CG. Numbers (the build's
    values, :func:`airframe_mass_properties`) or CasADi expressions (the model's design offsets).

    Parameters
    ----------
    m, m_f : float
        Aircraft and airframe mass of the build [kg].
    c_f : array_like
        Airframe mass centre about the reference point of the build [m], body axes.
    inertia : array_like
        Tabulated inertia about the reference point, blades excluded [kg m^2].
    d_weight : float or casadi expression
        Gross-weight offset [N].
    d_cg : sequence or casadi expression
        Aircraft CG shift (forward, starboard, down) [m].
    """
    dm = d_weight / G0
    m_tot, mf = m + dm, m_f + dm
    cf0 = ca.DM(np.asarray(c_f, dtype=float).reshape(3, 1)) * (m_f / mf)
    d = d_cg if isinstance(d_cg, (ca.SX, ca.MX, ca.DM)) else ca.DM(np.asarray(d_cg, dtype=float).reshape(3, 1))
    c_new = cf0 + (m_tot / mf) * d
    e = c_new - d                                         # airframe mass centre about the aircraft CG
    inertia_f = ca.DM(np.asarray(inertia, dtype=float)) - mf * (ca.dot(e, e) * ca.DM.eye(3) - ca.mtimes(e, e.T))
    return m_tot, mf, c_new, inertia_f


def airframe_mass_properties(model, p=None) -> dict:
    """:func:`airframe_mass` of a built model at its parameter vector ``p`` (default ``model.p0``).

    Returns ``{"mass", "airframe_mass"`` [kg], ``"airframe_cg_b"`` [m], ``"airframe_inertia"``
    [kg m^2]``}`` as numbers, the design offsets ``weight`` and ``cg_x, cg_y, cg_z`` of ``p`` applied.
    """
    p = np.asarray(model.p0 if p is None else p, dtype=float).ravel()
    names = model.parameter_names
    val = {n: float(p[i]) for i, n in enumerate(names)}
    split = model.mass_split
    m, mf, cf, inertia = airframe_mass(model.aircraft.mass.mass, split.airframe_mass, split.airframe_cg_b,
                                       model.aircraft.mass.inertia,
                                       val.get("weight", 0.0), [val.get(k, 0.0) for k in ("cg_x", "cg_y", "cg_z")])
    return {"mass": float(m), "airframe_mass": float(mf), "airframe_cg_b": np.array(ca.DM(cf)).ravel(),
            "airframe_inertia": np.array(ca.DM(inertia))}


def _airframe_inertia_matrix(m_f, c_f, i_f):
    """``d[f_in; m_in] / d[V_dot; omega_dot]`` of the airframe's inertial load
    (:func:`helisym.model.rigid_body.inertial_load`, affine in the accelerations, so its Jacobian is
    free of them and of the velocities): a numpy array for a numeric ``m_f, c_f, i_f``, an SX
    expression for symbolic ones (the CG and weight design offsets)."""
    acc, omgd = ca.SX.sym("acc", 3), ca.SX.sym("omgd", 3)
    symbolic = any(isinstance(v, ca.SX) for v in (m_f, c_f, i_f))
    zero = ca.SX.zeros(3, 1)
    cf = c_f if isinstance(c_f, ca.SX) else np.asarray(c_f, float)
    inertia = i_f if isinstance(i_f, ca.SX) else np.asarray(i_f, float)
    f_in, m_in = inertial_load(m_f, cf, inertia, zero, zero, acc, omgd, zero)
    jac = ca.jacobian(ca.vertcat(f_in, m_in), ca.vertcat(acc, omgd))
    if symbolic:
        return jac
    return np.array(ca.Function("j", [acc, omgd], [jac])(0, 0))


def _blade_coupling(j_sparsity, m: int, nb: int, n_a: int, n_u: int, n_in: int) -> ca.Function:
    """One blade's contribution to the coupled rate system ``E z + r0`` (MX; mapped and summed).

    The blade's outputs are ``out0 + J rates`` (:func:`helisym.model.rotor.affine_blade`) and its
    rates are affine in ``z = [V_dot, omega_dot, MBC accelerations, inflow rates]``: ``q_ddot = (T_k
    kron I) z_q + qdd0``, the inflow rates ``phi z_in + dlam Omega`` (hub-axis inflow). So the
    blade's outputs are ``o + Jz z`` with ``Jz = J A`` and ``o = out0 + J b``; returned are the rows
    that enter the body equations (summed), the MBC residuals (``kron(., T_inv[:, k])``, summed), the
    inflow forcing (``W_k`` normal loads, summed) and the unsteady-state rows (per blade).
    """
    n_out = j_sparsity.size1()
    out0 = ca.MX.sym("out0", n_out)
    jac = ca.MX.sym("J", j_sparsity)
    tm_k = ca.MX.sym("tm_k", 1, nb)
    tm_inv_k = ca.MX.sym("tm_inv_k", nb, 1)
    qdd0 = ca.MX.sym("qdd0", m)
    phi, dlam = ca.MX.sym("phi", n_a, n_in), ca.MX.sym("dlam", n_a)
    phi_u, dlam_u = ca.MX.sym("phi_u", n_u, n_in), ca.MX.sym("dlam_u", n_u)
    w_tau = ca.MX.sym("w_tau", n_in, n_a)
    om = ca.MX.sym("Omega")
    jq, ja, jo = jac[:, 0:m], jac[:, m:m + 3], jac[:, m + 3:m + 6]
    jl, jlu = jac[:, m + 6:m + 6 + n_a], jac[:, m + 6 + n_a:]
    jz = ca.horzcat(ja, jo, ca.kron(jq, tm_k), ca.mtimes(jl, phi) + ca.mtimes(jlu, phi_u))
    # the inflow's azimuthal rate Omega dlam/dpsi, through the loads' inflow sensitivities
    o = out0 + ca.mtimes(jq, qdd0) + om * (ca.mtimes(jl, dlam) + ca.mtimes(jlu, dlam_u))
    r_res, r_fm, r_n, r_x = slice(0, m), slice(m, m + 6), slice(m + 6, m + 6 + n_a), slice(m + 6 + n_a, n_out)
    ins = [out0, jac, tm_k, tm_inv_k, qdd0, phi, dlam, phi_u, dlam_u, w_tau, om]
    names = ["out0", "J", "tm_k", "tm_inv_k", "qdd0", "phi", "dlam", "phi_u", "dlam_u", "w_tau", "Omega"]
    outs = [jz[r_fm, :], ca.kron(jz[r_res, :], tm_inv_k), ca.mtimes(w_tau, jz[r_n, :]), o[r_fm],
            ca.kron(o[r_res], tm_inv_k), ca.mtimes(w_tau, o[r_n]), o[r_x], jz[r_x, :]]
    return ca.Function("blade_coupling", ins, outs, names,
                       ["E_body", "E_rot", "E_tau", "r_body", "r_rot", "tau0", "o_x", "Jz_x"])




def _coleman_second(psi, nb):
    """``-d^2 T / d psi^2`` (the harmonic rows scale by n^2)."""
    t, _ = coleman(psi, nb)
    k = (nb - 1) // 2
    scale = [0.0] + [float(n * n) for n in range(1, k + 1) for _ in (0, 1)] + ([0.0] if nb % 2 == 0 and nb > 1 else [])
    return t * ca.repmat(ca.DM(scale).T, nb, 1) if isinstance(t, (ca.SX, ca.MX)) else t * np.array(scale)
