"""The model's form for generated code (:meth:`HelicopterModel.generation_functions`, issue #13).

The blades expanded to one SX Function compile to faster code; the Functions must be the model's
own in everything else: names, inputs, values and structured Jacobians, at random states, for
both aerodynamic models; a model without its parts is refused.
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from helisym.model.assembly import build_model, generated_form

SMALL = dict(n_modes=3, n_elements=2, n_aero_stations=8, n_unsteady_stations=3)


def _blade_classes(f: ca.Function) -> set:
    """Classes of the Functions that ``f``'s graph maps over the blades (followed down the calls)."""
    seen, out = set(), set()

    def walk(g):
        if g.name() in seen:
            return
        seen.add(g.name())
        if g.class_name() == "Map" and "blade_affine" in g.name():
            out.add(g.info()["f"].class_name())
        if g.class_name() == "MXFunction":
            for k in range(g.n_instructions()):
                if g.instruction_id(k) == ca.OP_CALL:
                    walk(g.instruction_MX(k).which_function())

    walk(f)
    return out


@pytest.mark.parametrize("aero", ["quasi_steady", "unsteady"])
def test_generation_functions_are_the_models_with_expanded_blades(aero):
    """f, f_p, residual and the structured Jacobian of f equal the model's to 1e-12 of each
    output's largest entry at five random states and controls; the same names and inputs; the
    blades they map are an SX Function (the model's: MX glue around SX kernels)."""
    m = build_model(aero=aero, **SMALL)
    gen = m.generation_functions()
    assert set(gen) == {"f", "f_p", "residual"}
    assert m.generation_functions() is gen and generated_form(m) is gen      # built once per model
    for k in gen:
        mine = getattr(m, k)
        assert gen[k].name() == mine.name() and gen[k].name_in() == mine.name_in()
    assert _blade_classes(m.f) == {"MXFunction"} and _blade_classes(gen["f"]) == {"SXFunction"}
    rng = np.random.default_rng(21)
    jac_m, jac_g = m.f.jacobian(), gen["f"].jacobian()
    for _ in range(5):
        y, yd = 0.05 * rng.normal(size=m.n_states), 0.05 * rng.normal(size=m.n_states)
        u, t = np.radians(rng.uniform([5, -5, -5, 0], [20, 5, 5, 15])), float(rng.uniform(0, 1))
        fy = m.f(y, u, t)
        pairs = [(gen["f"](y, u, t), fy), (gen["f_p"](y, u, t, m.p0), m.f_p(y, u, t, m.p0)),
                 (gen["residual"](y, yd, u, t, m.p0), m.residual(y, yd, u, t, m.p0))]
        pairs += list(zip(jac_g(y, u, t, fy), jac_m(y, u, t, fy)))
        for a, b in pairs:
            a, b = np.asarray(ca.densify(ca.DM(a))), np.asarray(ca.densify(ca.DM(b)))
            assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, np.max(np.abs(b)))


def test_generation_functions_need_the_models_parts():
    """A model without its blade Functions is refused (a copy made by ``dataclasses.replace`` does
    not inherit the original's generated form); a model-like object generates its own f."""
    m = build_model(aero="quasi_steady", **SMALL)
    m.generation_functions()
    with pytest.raises(ValueError, match="blade Functions"):
        dataclasses.replace(m, blade_functions=None).generation_functions()

    class Like:
        f, residual = m.f, m.residual

    assert generated_form(Like()) == {"f": m.f, "residual": m.residual}
