"""Model core speed (issue #13): f and df/dy against a same-size reference, in one run.

Usage::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/model_core_bench.py [--compile] [--simulate]
        [--profile] [--aero unsteady] [--rounds 7]

For the default 218-state model (or ``--aero quasi_steady``) and the reference right-hand side of
the same size that this benchmark contains (``benchmarks/reference_model.py``: 218 states in the
same groups, the cheapest arrangement of the same work), it reports

- **operations**: SX-equivalent arithmetic of ``f`` (every called Function followed, a map counted
  once per call, an MX matrix product as the SX product of its operands; the linear solve of the
  coupled rates and the airfoil-table spline calls, reported as a number of calls, not counted),
  split by subsystem
  (blade structure at the Gauss points, airfoil stations, unsteady stations, inflow, airframe,
  glue), against the reference's; the same count of the structured Jacobian ``f.jacobian()``, and
  the size of the C of f with that Jacobian in one file (f as built, and the generated form that
  ``compile_rhs`` compiles);
- **f and df/dy in the VM**: medians and ranges of ``--rounds`` rounds, the two models timed
  alternately in each round (same machine state), and the same-run ratio; df/dy is
  ``ca.jacobian`` of f (through the model's structured Jacobian, plus the seeds and the scatter of
  CasADi's AD; the form whose C is generated below) and its cost in evaluations of f; the
  Jacobian's nonzeros and density; and ``f.jacobian()`` at the nominal output, the structured
  Jacobian as ``evaluate_jacobian``, the trims and the linearization call it (df/dy, df/du, df/dt);
- with ``--compile``: the C of f and of df/dy (bytes, and how much of it is numeric constants),
  ``gcc -O1`` compile time, and the compiled f and df/dy, both models, with the ratio; and f in
  the form helisym generates (``HelicopterModel.generation_functions``: the blades expanded to SX);
  the simulation's compiled real-time factor uses that form (``compile_rhs``); and the gcc time of
  df/dy and of that f compiled as helisym compiles them (``helisym.model.compiled``: store-dense
  output guards removed, the file split into units compiled at once) against the whole file;
- with ``--simulate``: the real-time factor of 10 s of free flight after a lateral stick step from
  the hover trim (VM; compiled as well with ``--compile``);
- with ``--profile``: where the VM time of f and of ``f.jacobian()`` goes, by called Function (each timed alone at random
  inputs, less the cost of a call from Python, times its calls per f; an MX Function's own
  instructions as "(own)"): the operation count is not the time -- small MX instructions cost
  more per operation than SX kernels (:func:`time_profile`); with ``--compile`` as well, one blade
  compiled as built and expanded to one SX Function, timed alternately.

Before and after a change of the model in one run: ``--save DIR`` writes this tree's f and df/dy
(CasADi serialization) and its operation count; ``--baseline DIR`` times them alternately with the
current ones (medians, ranges, ratios) and checks that both give the same values::

    git checkout <rev> -- model && .venv/bin/python benchmarks/model_core_bench.py --save /tmp/base
    git checkout HEAD -- model && .venv/bin/python benchmarks/model_core_bench.py --baseline /tmp/base

The load average is printed at the start and the end: the machine is shared, timings vary with it.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference_model import build_reference  # noqa: E402
from timing import fmt, median_time  # noqa: E402

from helisym.model.assembly import COUPLED_BLOCKS, build_model  # noqa: E402

U0 = np.radians([17.0, 1.0, -0.5, 14.0])
#: subsystems of the operation count: the first pattern that a called Function's name matches
CATEGORIES = (("blade structure (Gauss points)", r"structure_point"), ("airfoil stations", r"aero_station"),
              ("unsteady stations", r"unsteady_station"), ("inflow", r"inflow|forcing|peters_he|pitt|uniform"),
              ("airframe", r"fuselage|empennage|tail_rotor|wake|hub_wind"))


GLUE = "glue (frames, kinematics, multiblade, coupling)"


def category(name: str) -> str:
    for label, pat in CATEGORIES:
        if re.search(pat, name):
            return label
    return GLUE


#: MX operations that move or reshape data without arithmetic (no cost in the count)
_STRUCTURAL = {getattr(ca, k) for k in ("OP_GETNONZEROS", "OP_RESHAPE", "OP_TRANSPOSE", "OP_HORZCAT", "OP_VERTCAT",
                                        "OP_DIAGCAT", "OP_CONST", "OP_INPUT", "OP_OUTPUT", "OP_CALL", "OP_HORZREPMAT",
                                        "OP_HORZREPSUM", "OP_SETNONZEROS", "OP_ADDNONZEROS", "OP_PROJECT",
                                        "OP_HORZSPLIT", "OP_VERTSPLIT", "OP_SUBREF", "OP_SUBASSIGN", "OP_PARAMETER",
                                        "OP_DIAGSPLIT", "OP_GETNONZEROS_PARAM") if hasattr(ca, k)}
_SKIP_SX = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_PARAMETER, ca.OP_CALL}


def _mx_cost(x) -> int:
    """SX-equivalent arithmetic of one MX instruction: a matrix product as the SX product of its
    operands (constants with their values and zeros), any other operation one per nonzero."""
    if x.op() != ca.OP_MTIMES:
        return x.nnz()
    ops, syms = [], []
    for k, d in enumerate((x.dep(0), x.dep(1), x.dep(2))):
        if d.is_constant():
            ops.append(ca.SX(ca.DM(ca.evalf(d))))
        else:
            s = ca.SX.sym(f"d{k}", d.sparsity())
            ops.append(s)
            syms.append(s)
    g = ca.Function("mtimes_cost", syms, [ops[0] + ca.mtimes(ops[1], ops[2])])
    return sum(1 for k in range(g.n_instructions()) if g.instruction_id(k) not in _SKIP_SX)


def operation_count(fun: ca.Function) -> tuple[int, dict, int]:
    """SX-equivalent arithmetic of ``fun``, its split by :data:`CATEGORIES` (exclusive: a called
    Function's operations count under its own subsystem, or its caller's if it has none) and the
    number of calls of opaque Functions (airfoil-table splines) inside the SX kernels. MX glue is
    costed per instruction (:func:`_mx_cost`); linear solves and switches are not counted."""
    split, opaque = collections.Counter(), [0]

    def walk(f, cat, mult):
        own = category(f.name())
        cat = own if own != GLUE else cat
        cls = f.class_name()
        if cls == "Map":
            info = f.info()
            walk(info["f"], cat, mult * int(info["n"]))
        elif cls == "SXFunction":
            for k in range(f.n_instructions()):
                op = f.instruction_id(k)
                if op == ca.OP_CALL:
                    opaque[0] += mult
                elif op not in _SKIP_SX:
                    split[cat] += mult
        elif cls == "MXFunction":
            for k in range(f.n_instructions()):
                op = f.instruction_id(k)
                if op == ca.OP_CALL:
                    walk(f.instruction_MX(k).which_function(), cat, mult)
                elif op not in _STRUCTURAL:
                    split[cat] += mult * _mx_cost(f.instruction_MX(k))
        else:                                   # linear solves, switches: their own kernels, not counted
            split[f"not counted: {cls}"] += 0

    walk(fun, GLUE, 1)
    return sum(split.values()), dict(split), opaque[0]


def _call_overhead(fun: ca.Function) -> float:
    """Time of a call from Python of a Function with ``fun``'s inputs and no work (the argument
    conversion that a timing of ``fun`` alone includes) [s]."""
    ins = [ca.MX.sym(f"i{k}", fun.sparsity_in(k)) for k in range(fun.n_in())]
    empty = ca.Function("empty", ins, [ca.MX(1, 1)])
    args = _random_args(fun)
    return median_time(lambda: empty(*args), repeats=5, min_time=0.02, max_total=1.0)


def _random_args(fun: ca.Function, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [ca.DM(fun.sparsity_in(k), 0.1 * rng.normal(size=fun.nnz_in(k))) for k in range(fun.n_in())]


def time_profile(fun: ca.Function, depth: int = 3) -> list:
    """Where the VM time of ``fun`` goes: every Function it calls (following MX Functions and
    maps of MX Functions down to ``depth``), timed alone at random inputs (0.1 N(0, 1), the same
    sparsity) less the cost of a call from Python with no work, times the number of calls per
    ``fun`` call (a map's inner MX Function once per map call and element). Rows ``(name, class,
    calls per call of fun, time per call [s], total [s])``, the caller's own time (its instructions
    other than calls) as ``"(own)"`` rows. Random inputs exercise every branch alike; the split is
    an estimate, the total is checked against ``fun``'s own time by the caller."""
    rows = []

    def net(f):
        return max(median_time(lambda a=_random_args(f): f(*a), repeats=5, min_time=0.02, max_total=2.0)
                   - _call_overhead(f), 0.0)

    def walk(f, mult, level, prefix):
        t_self = net(f)
        children = collections.Counter()
        objs = {}
        if f.class_name() == "MXFunction" and level < depth:
            for k in range(f.n_instructions()):
                if f.instruction_id(k) == ca.OP_CALL:
                    g = f.instruction_MX(k).which_function()
                    children[g.name()] += 1
                    objs[g.name()] = g
        rows.append((prefix + f.name(), f.class_name(), mult, t_self, mult * t_self))
        spent = 0.0
        for name, n in children.items():
            g = objs[name]
            if g.class_name() == "Map" and g.info()["f"].class_name() == "MXFunction" and level + 1 < depth:
                inner = g.info()["f"]
                t_map = net(g)
                rows.append((prefix + "  " + name, "Map", mult * n, t_map, mult * n * t_map))
                spent += n * t_map
                walk(inner, mult * n * int(g.info()["n"]), level + 2, prefix + "    ")
            elif g.class_name() == "MXFunction" and level + 1 < depth:
                spent += n * walk(g, mult * n, level + 1, prefix + "  ")
            else:
                t = net(g)
                rows.append((prefix + "  " + name, g.class_name(), mult * n, t, mult * n * t))
                spent += n * t
        if children:
            own = max(t_self - spent, 0.0)
            rows.append((prefix + "  (own)", "", mult, own, mult * own))
        return t_self

    walk(fun, 1, 0, "")
    return rows


def _called(fun: ca.Function, name: str):
    """The Function named ``name`` that ``fun`` calls (through MX Functions and maps), or None."""
    if fun.name() == name:
        return fun
    if fun.class_name() == "Map":
        return _called(fun.info()["f"], name)
    if fun.class_name() == "MXFunction":
        for k in range(fun.n_instructions()):
            if fun.instruction_id(k) == ca.OP_CALL:
                hit = _called(fun.instruction_MX(k).which_function(), name)
                if hit is not None:
                    return hit
    return None


def implicit_step_in_situ(model, rounds: int = 5) -> dict:
    """Medians of ``f.jacobian()`` and of the ``residual_partials`` it calls, at the benchmark's
    state and the same coupled rates, timed alternately [s]: their difference is the
    implicit-function step (the solve for the coupled rates' Jacobian and the products after it)."""
    jf = model.f.jacobian()
    partials = _called(jf, "residual_partials")
    y0 = sample_state(model)
    yd = np.array(model.f(y0, U0, 0.013)).ravel()
    lay = model.states
    z_idx = np.concatenate([np.r_[lay.slice(b)] for b in COUPLED_BLOCKS])
    args_j = [y0, U0, 0.013, yd]
    args_p = [y0, U0, 0.013, model.p0, yd[z_idx]]
    t = interleaved({"jac_f": lambda: jf(*args_j), "partials": lambda: partials(*args_p)}, rounds)
    return {k: v[0] for k, v in t.items()}


def blade_stages(model, rounds: int = 5) -> dict:
    """VM time of one blade's affine evaluation by stage, each stage a Function of the blade's
    inputs timed with the same DM arguments (no conversion in the timing): the call alone (a
    Function returning an input), the kernel inputs (``pre``: frame terms and modal expansions at
    the points and stations), ``pre`` and the mapped kernels, and the whole blade (with the
    outputs' assembly and the rate Jacobian). Differences of consecutive stages are the stages'
    costs: measured inside one evaluation, unlike the call-tree profile's separate timings. Built
    from the model's aircraft and configuration as :func:`helisym.model.assembly.build_model`
    builds its blade (:func:`helisym.model.assembly.blade_parts`, the private ``rotor._Blade``)."""
    from helisym.model import rotor as _rotor
    from helisym.model.assembly import blade_parts

    cfg, mr = model.config, model.aircraft.main_rotor
    bl = _rotor._Blade(mr, *blade_parts(model.aircraft, cfg), cfg.aero, "blade")
    m, n_a, n_u = bl.m, bl.n_a, bl.n_u
    sizes = {"q": m, "q_dot": m, "q_ddot": m, "x_u": 8 * n_u, "x_u_dot": 8 * n_u, "vel_b": 3, "omega_b": 3,
             "acc_b": 3, "omega_dot_b": 3, "g_b": 3, "lam": n_a, "lam_dot": n_a, "lam_u": n_u, "lam_u_dot": n_u}
    syms = {k: ca.MX.sym(k, sizes.get(k, 1)) for k in _rotor._BLADE_INPUTS}
    ins = [k for k in _rotor._BLADE_INPUTS if k not in _rotor.RATE_INPUTS + ("x_u_dot",)]
    rng = np.random.default_rng(0)
    omega = float(mr.rotor_speed)
    # a flight-like point (40 m/s forward, the rotor at its speed, small deflections and states),
    # so that the kernels take the branches of flight (attached flow, no reverse-flow blend)
    values = {"q": 0.02 * rng.normal(size=m), "q_dot": 0.2 * rng.normal(size=m), "x_u": 1e-3 * rng.normal(size=8 * n_u),
              "psi": 0.7, "Omega": omega, "theta": 0.25, "theta_dot": 0.1, "vel_b": [40.0, 1.0, 2.0],
              "omega_b": [0.01, -0.02, 0.005], "g_b": [0.3, 0.2, 9.8], "lam": np.full(n_a, 0.05 * omega * mr.radius),
              "lam_u": np.full(n_u, 0.05 * omega * mr.radius), "rho": 1.05, "a_sound": 330.0}
    args = [ca.DM(np.reshape(np.asarray(values[k], float), syms[k].shape)) for k in ins]
    pre = bl.pre(syms, True)
    ker = bl.kernels(pre, True)
    out = bl.evaluate(syms, True)
    flat = lambda d: [ca.vec(ca.MX(v)) for v in d]  # noqa: E731
    stages = {"call": [syms["q"]],
              "pre": flat([v for fam in ("P", "A", "U") if fam in pre for part in ("local", "shared")
                           for v in pre[fam][part].values()]),
              "pre + kernels": flat([v for fam in ker.values() for v in fam.values()]),
              "whole blade": flat([out[k] for k in _rotor.AFFINE_OUTPUTS] + [out["J"]])}
    funs = {k: ca.Function(f"stage_{i}", [syms[n] for n in ins], ca.cse(v)) for i, (k, v) in enumerate(stages.items())}
    t = interleaved({k: (lambda f=f: f(*args)) for k, f in funs.items()}, rounds)
    return {k: t[k][0] for k in stages}


def report_profile(model, compile_too: bool = False) -> None:
    for what, fun, depth in (("f", model.reference_functions["f_p"], 4),
                             ("the structured Jacobian f.jacobian()", model.f.jacobian(), 6)):
        rows = time_profile(fun, depth=depth)
        total = rows[0][4]
        print(f"time profile of {what} in the VM (random inputs; each Function timed alone less the call overhead; "
              f"total {fmt(total)}):")
        for name, cls, calls, t, tot in rows:
            print(f"   {name:64s} {cls:12s} x{calls:<4d} {fmt(t):>9s}  {fmt(tot):>9s}  {100 * tot / total:5.1f} %")
    step = implicit_step_in_situ(model)
    print(f"   the implicit-function step in situ (flight-like point): f.jacobian() {fmt(step['jac_f'])}, its "
          f"residual_partials at the same point {fmt(step['partials'])}: the step "
          f"{fmt(step['jac_f'] - step['partials'])} ({100 * (1 - step['partials'] / step['jac_f']):.0f} %; the "
          "split above times the children at random inputs and leaves the difference to the caller's own)")
    st = blade_stages(model)
    c = st["call"]
    parts = {"pre (frame terms, modal expansions)": st["pre"] - c, "the mapped kernels": st["pre + kernels"] - st["pre"],
             "outputs and rate Jacobian": max(st["whole blade"] - st["pre + kernels"], 0.0)}
    whole = st["whole blade"] - c
    print(f"   one blade by stage, in one evaluation each (call {fmt(c)} subtracted): whole {fmt(whole)}; "
          + "; ".join(f"{k} {fmt(v)} ({100 * v / whole:.0f} %)" for k, v in parts.items()))
    blade = _called(model.reference_functions["f_p"], "blade_affine")
    if blade is not None:
        sx = blade.expand()                      # glue and kernels as one SX Function (table calls kept)
        args = _random_args(blade)
        t = interleaved({"MX": lambda: blade(*args), "SX": lambda: sx(*args)}, 5)
        err = max(float(np.max(np.abs(np.array(a) - np.array(b)))) for a, b in zip(blade(*args), sx(*args))
                  if a.numel())
        print(f"   one blade (blade_affine) as built, MX with SX kernels: {fmt(t['MX'][0])}; expanded to one SX "
              f"Function ({sx.n_instructions():,} instructions): {fmt(t['SX'][0])} (SX / MX {t['SX'][0] / t['MX'][0]:.2f}; "
              f"max difference {err:.1e})")
        if compile_too:
            # the same two forms compiled (gcc -O1): the compiled path may want another form of the glue
            with tempfile.TemporaryDirectory(prefix="helisym-blade-c-") as wd:
                libs = {k: compiled(ca.Function(f"blade_{k}", fn.mx_in() if k == "mx" else fn.sx_in(),
                                                fn.call(fn.mx_in() if k == "mx" else fn.sx_in())), wd)
                        for k, fn in (("mx", blade), ("sx", sx))}
                tc = interleaved({k: (lambda c=c: c["fun"](*args)) for k, c in libs.items()}, 5)
                err_c = max(float(np.max(np.abs(np.array(a) - np.array(b))))
                            for a, b in zip(libs["sx"]["fun"](*args), blade(*args)) if a.numel())
                print(f"   one blade compiled: as built {fmt(tc['mx'][0])} (C {libs['mx']['c_bytes'] / 1e6:.2f} MB, gcc -O1 "
                      f"{libs['mx']['gcc_s']:.1f} s); expanded {fmt(tc['sx'][0])} (C {libs['sx']['c_bytes'] / 1e6:.2f} MB, gcc -O1 "
                      f"{libs['sx']['gcc_s']:.1f} s); expanded / as built {tc['sx'][0] / tc['mx'][0]:.2f} (max difference "
                      f"{err_c:.1e})")


def sample_state(model, seed=0):
    rng = np.random.default_rng(seed)
    y = np.zeros(model.n_states)
    names = model.states.names
    if "a_1^0" in names:
        y[names.index("a_1^0")] = 0.05
    y[0] = 40.0
    grp = np.array(model.states.groups)
    return y + 0.2 * rng.normal(size=y.size) * np.where(grp == "rigid_body", 1.0, 0.05)


def interleaved(fns: dict, rounds: int) -> dict:
    """Median and range of each callable's time over ``rounds`` rounds, alternating within a round."""
    samples = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            samples[k].append(median_time(fn, repeats=3, min_time=0.05, max_total=5.0))
    return {k: (statistics.median(v), min(v), max(v)) for k, v in samples.items()}


def _jacobians(model, ref):
    ys = ca.MX.sym("y", model.n_states)
    fy = model.f(ys, U0, 0.013)
    jac = ca.Function("jac_helisym", [ys], [ca.cse(ca.jacobian(fy, ys))])
    f_h = ca.Function("f_helisym", [ys], [fy])
    ysx = ca.SX.sym("y", ref.size1_in(0))
    fr = ref(ysx, U0, 0.013)
    f_r = ca.Function("f_reference", [ysx], [fr])
    jac_r = ca.Function("jac_reference", [ysx], [ca.jacobian(fr, ysx)])
    return f_h, jac, f_r, jac_r


def compiled(fun: ca.Function, workdir: str, pipeline: bool = False) -> dict:
    """Generate C for ``fun``, compile with gcc -O1, load; sizes and times. ``pipeline``: compile
    as helisym does (:func:`helisym.model.compiled._compile`: output guards removed where dense,
    the file split into units compiled at once, :func:`helisym.model.compiled.compile_jobs`
    processes), else the generated file whole, as CasADi writes it."""
    from helisym.model import compiled as _compiled

    cg = ca.CodeGenerator(f"{fun.name()}.c", {"with_header": False, **_compiled.CODEGEN_OPTIONS})
    cg.add(fun)
    t0 = time.perf_counter()
    path = cg.generate(workdir + os.sep)
    gen = time.perf_counter() - t0
    text = open(path).read()
    consts = sum(len(m) for m in re.findall(r"static const casadi_real [^;]*;", text))
    lib = os.path.join(workdir, f"{fun.name()}{'_pipeline' if pipeline else ''}.so")
    t0 = time.perf_counter()
    units = 1
    if pipeline:
        units = _compiled._compile("gcc", "-O1", Path(path), Path(lib), 1800.0)
    else:
        subprocess.run(["gcc", "-O1", "-shared", "-fPIC", path, "-o", lib, "-lm"], check=True)
    cc = time.perf_counter() - t0
    return {"c_bytes": len(text), "const_bytes": consts, "gen_s": gen, "gcc_s": cc, "units": units,
            "fun": ca.external(fun.name(), lib)}


def simulate_rtf(model, functions=None, duration: float = 10.0) -> float:
    from helisym.analysis.inputs import step
    from helisym.analysis.response import simulate
    from helisym.trim import FlightCondition, trim

    tr = trim(model, FlightCondition.from_knots(0.0))
    t0 = time.perf_counter()
    simulate(model, tr, step("delta_lat", 1.0, 0.25, ramp=0.1, units="in"), duration, outputs=False,
             progress=False, functions=functions)
    return duration / (time.perf_counter() - t0)


def _load() -> str:
    try:
        return " ".join(open("/proc/loadavg").read().split()[:3])
    except OSError:
        return "n/a"


def report_ops(model, ref) -> None:
    total, split, calls = operation_count(model.reference_functions["f_p"])
    r_total, _, _ = operation_count(ref)
    print(f"operations of f: helisym {total:,}, reference {r_total:,} (ratio {total / r_total:.1f}); "
          f"helisym also calls airfoil-table splines {calls:,} times (not counted)")
    for k, v in sorted(split.items(), key=lambda kv: -kv[1]):
        print(f"   {v:>9,}  {100 * v / total:5.1f} %  {k}")
    j_total, j_split, j_calls = operation_count(model.f.jacobian())
    print(f"operations of the structured Jacobian f.jacobian(): {j_total:,} ({j_total / total:.1f} f); "
          f"airfoil-table splines and their derivatives called {j_calls:,} times (not counted)")
    for k, v in sorted(j_split.items(), key=lambda kv: -kv[1]):
        print(f"   {v:>9,}  {100 * v / j_total:5.1f} %  {k}")
    gen = model.generation_functions()["f"]
    pairs = {"f as built and f.jacobian()": (model.f, model.f.jacobian()),
             "the generated f and its Jacobian (compile_rhs)": (gen, gen.jacobian())}
    print("C of f and its structured Jacobian in one file (helisym's codegen options): " +
          "; ".join(f"{k} {c_bytes(*fns) / 1e6:.2f} MB" for k, fns in pairs.items()))


def c_bytes(*funs: ca.Function) -> int:
    """Size of the C that CasADi generates for ``funs`` in one file with helisym's options."""
    from helisym.model import compiled as _compiled

    cg = ca.CodeGenerator("size.c", {"with_header": False, **_compiled.CODEGEN_OPTIONS})
    for fn in funs:
        cg.add(fn)
    with tempfile.TemporaryDirectory(prefix="helisym-core-bench-") as wd:
        return os.path.getsize(cg.generate(wd + os.sep))


def save(out: str, model, f_h, jac) -> int:
    """Write f, df/dy and the operation count of this tree (the baseline of a later run)."""
    os.makedirs(out, exist_ok=True)
    f_h.save(os.path.join(out, "f.casadi"))
    jac.save(os.path.join(out, "jac.casadi"))
    total, split, calls = operation_count(model.reference_functions["f_p"])
    with open(os.path.join(out, "ops.json"), "w") as fh:
        json.dump({"total": total, "split": split, "spline_calls": calls}, fh, indent=1)
    print(f"saved f, df/dy and the operation count to {out}")
    return 0


def against_baseline(base: str, model, f_h, jac, y0, rounds: int) -> int:
    """Time the saved baseline's f and df/dy alternately with this tree's; compare their values."""
    f_b, jac_b = (ca.Function.load(os.path.join(base, n)) for n in ("f.casadi", "jac.casadi"))
    ops_b = json.load(open(os.path.join(base, "ops.json")))
    total, _, _ = operation_count(model.reference_functions["f_p"])
    print(f"operations of f: baseline {ops_b['total']:,}, now {total:,} ({total / ops_b['total']:.2f})")
    for name, a, b in (("f", f_h, f_b), ("df/dy", jac, jac_b)):
        va, vb = np.array(a(y0)), np.array(b(y0))
        print(f"   {name}: max |now - baseline| = {np.max(np.abs(va - vb)):.1e} (of max |baseline| "
              f"{np.max(np.abs(vb)):.1e})")
    t = interleaved({"f baseline": lambda: f_b(y0), "f now": lambda: f_h(y0),
                     "df/dy baseline": lambda: jac_b(y0), "df/dy now": lambda: jac(y0)}, rounds)
    for k, (med, lo, hi) in t.items():
        print(f"   {k:16s} {fmt(med):>9s}  (range {fmt(lo)} - {fmt(hi)})")
    print(f"   now / baseline: f {t['f now'][0] / t['f baseline'][0]:.2f}, df/dy "
          f"{t['df/dy now'][0] / t['df/dy baseline'][0]:.2f}")
    print(f"load average at the end: {_load()}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aero", default="unsteady", choices=("unsteady", "quasi_steady"))
    ap.add_argument("--rounds", type=int, default=7, help="alternating timing rounds (medians, ranges)")
    ap.add_argument("--compile", action="store_true", help="also generate, compile (gcc -O1) and time the C")
    ap.add_argument("--simulate", action="store_true", help="also the real-time factor of 10 s of flight")
    ap.add_argument("--save", metavar="DIR", help="write this tree's f and df/dy and operation count to DIR, stop")
    ap.add_argument("--baseline", metavar="DIR", help="time the f and df/dy saved with --save against this tree's")
    ap.add_argument("--profile", action="store_true", help="also the VM time of f and of its structured Jacobian split by the Functions they call")
    args = ap.parse_args(argv)
    print(f"load average at start: {_load()} (2 cores)")
    model = build_model(aero=args.aero)
    ref = build_reference()
    print(f"helisym {model.n_states} states ({args.aero}); reference {ref.size1_in(0)} states")
    report_ops(model, ref)
    if args.profile:
        report_profile(model, compile_too=args.compile)
    f_h, jac, f_r, jac_r = _jacobians(model, ref)
    y0 = sample_state(model)
    if args.save:
        return save(args.save, model, f_h, jac)
    if args.baseline:
        return against_baseline(args.baseline, model, f_h, jac, y0, args.rounds)
    for name, j in (("helisym", jac), ("reference", jac_r)):
        sp = j.sparsity_out(0)
        print(f"df/dy {name}: {sp.nnz():,} nonzeros, density {sp.nnz() / (sp.size1() * sp.size2()):.1%}")
    # the structured Jacobian as the trims, linearization and evaluate_jacobian call it: f.jacobian()
    # at the nominal output (df/dy, df/du, df/dt), without the seeds and the scatter of ca.jacobian
    jf = model.f.jacobian()
    jf_args = [y0, U0, 0.013, f_h(y0)]
    t = interleaved({"f helisym": lambda: f_h(y0), "f reference": lambda: f_r(y0),
                     "df/dy helisym": lambda: jac(y0), "df/dy reference": lambda: jac_r(y0),
                     "f.jacobian()": lambda: jf(*jf_args)}, args.rounds)
    for k, (med, lo, hi) in t.items():
        print(f"   {k:18s} {fmt(med):>9s}  (range {fmt(lo)} - {fmt(hi)})")
    print(f"   f.jacobian() (all of df/dy, df/du, df/dt) / df/dy through ca.jacobian: "
          f"{t['f.jacobian()'][0] / t['df/dy helisym'][0]:.2f}")
    print(f"   f: helisym / reference {t['f helisym'][0] / t['f reference'][0]:.2f}; df/dy: "
          f"{t['df/dy helisym'][0] / t['df/dy reference'][0]:.2f}; df/dy in f evaluations: helisym "
          f"{t['df/dy helisym'][0] / t['f helisym'][0]:.1f}, reference {t['df/dy reference'][0] / t['f reference'][0]:.1f}")
    if args.compile:
        with tempfile.TemporaryDirectory(prefix="helisym-core-bench-") as wd:
            # and f as helisym generates it (codegen, compile_rhs): the blades expanded to SX
            ys = ca.MX.sym("y", model.n_states)
            f_g = ca.Function("f_helisym_generated", [ys], [model.generation_functions()["f"](ys, U0, 0.013)])
            libs = {k: compiled(fn, wd) for k, fn in (("f helisym", f_h), ("df/dy helisym", jac),
                                                       ("f reference", f_r), ("df/dy reference", jac_r),
                                                       ("f generated", f_g))}
            for k, c in libs.items():
                print(f"   C of {k:16s} {c['c_bytes'] / 1e6:6.2f} MB ({c['const_bytes'] / 1e6:.2f} MB constants), "
                      f"generated {c['gen_s']:.1f} s, gcc -O1 {c['gcc_s']:.1f} s")
            # the same C compiled as helisym compiles it (unguarded where store-dense, split into
            # units compiled at once), against the whole files above, in the same run
            from helisym.model.compiled import compile_jobs

            for k in ("df/dy helisym", "f generated"):
                fn = {"df/dy helisym": jac, "f generated": f_g}[k]
                c = compiled(fn, wd, pipeline=True)
                err = float(np.max(np.abs(np.array(c["fun"](y0)) - np.array(libs[k]["fun"](y0)))))
                tp = interleaved({"whole": lambda: libs[k]["fun"](y0), "prepared": lambda: c["fun"](y0)}, args.rounds)
                print(f"   {k:16s} compiled as helisym does ({c['units']} units, {compile_jobs()} jobs): gcc -O1 "
                      f"{c['gcc_s']:.1f} s against {libs[k]['gcc_s']:.1f} s whole ({c['gcc_s'] / libs[k]['gcc_s']:.2f}); "
                      f"run time {fmt(tp['prepared'][0])} against {fmt(tp['whole'][0])} "
                      f"({tp['prepared'][0] / tp['whole'][0]:.2f}); max difference {err:.1e}")
            tc = interleaved({k: (lambda c=c: c["fun"](y0)) for k, c in libs.items()}, args.rounds)
            for k, (med, lo, hi) in tc.items():
                err = float(np.max(np.abs(np.array(libs[k]["fun"](y0)) - np.array(
                    {"f helisym": f_h, "df/dy helisym": jac, "f reference": f_r, "df/dy reference": jac_r,
                     "f generated": f_h}[k](y0)))))
                print(f"   compiled {k:18s} {fmt(med):>9s}  (range {fmt(lo)} - {fmt(hi)}; max |C - VM| {err:.1e})")
            print(f"   compiled f: helisym / reference {tc['f helisym'][0] / tc['f reference'][0]:.2f}; df/dy: "
                  f"{tc['df/dy helisym'][0] / tc['df/dy reference'][0]:.2f}; f as generated (blades expanded) / "
                  f"reference {tc['f generated'][0] / tc['f reference'][0]:.2f}, / f as built "
                  f"{tc['f generated'][0] / tc['f helisym'][0]:.2f}")
    if args.simulate:
        print(f"10 s of flight, VM: real-time factor {simulate_rtf(model):.2f}")
        if args.compile:
            from helisym.analysis.response import compile_rhs

            print(f"10 s of flight, compiled: real-time factor {simulate_rtf(model, compile_rhs(model)):.2f}")
    print(f"load average at the end: {_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
