"""C code generation of the model: self-contained sources, header, build file, README, example.

``helisym codegen --out DIR`` (and :func:`generate`) writes

- ``helisym_model.c`` / ``helisym_model.h``: CasADi-generated C of the model Functions -- the
  right-hand side ``f(y, u, t)``, its Jacobians ``jac_f_y``, ``jac_f_u``, the implicit residual
  ``residual(y, y_dot, u, t, p)`` and the outputs -- with the model's map structure kept (shared
  kernels called in loops), so the code stays small;
- ``states.csv``: the state layout (index, name, unit, group) and ``controls.csv``;
- ``example.c``: a program evaluating ``f`` and the residual at a given state (the one passed to
  :func:`generate`, e.g. a trimmed state, written into ``example_state.h``), printing the norms;
- ``Makefile``: builds the shared library and the example with the system C compiler;
- ``README.md``: the calling convention (CasADi's generated API: argument and result pointer
  arrays, work arrays), argument order, units and the state layout.

Files are written atomically and never replace existing files unless ``overwrite`` is true.

Compiling is the slow step (tens of seconds for the model with its Jacobian):
:func:`compile_library` and :func:`compile_functions` can reuse a shared library from the on-disk
cache of :mod:`helisym.model.cache` (``cache=True``), keyed by the exact C source (or, for
:func:`compiled_model`, by the model's fingerprint -- configuration, aircraft data, code version
-- and the functions generated) plus the compiler's identity and flags.
"""
from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import casadi as ca
import numpy as np

from helisym.io import OutputDir
from helisym.model.assembly import generated_form
# the compiler machinery lives in the model layer (analysis.response compiles the model too);
# re-exported here, where it always was
from helisym.model.compiled import (BASENAME, CODEGEN_OPTIONS, CompiledFunctions, _compile, _compile_command,  # noqa: F401
                                    _compiler_identity, _copy_atomic, _find_compiler, _load_cached, _sha256,
                                    _temp_dir, compile_functions, compile_library)

__all__ = ["generate", "CodegenResult", "model_functions", "trim_functions", "compile_library", "compile_functions", "compiled_model",
           "CompiledFunctions", "DEFAULT_FUNCTIONS", "DEFAULT_PREFIX"]


@dataclass(frozen=True)
class CodegenResult:
    """What :func:`generate` wrote."""

    out: Path
    files: tuple[Path, ...]
    c_bytes: int
    functions: tuple[str, ...]


def model_functions(model, which: Sequence[str] = ("f", "jac_f_y", "jac_f_u", "residual", "outputs")):
    """The named CasADi Functions of a model to generate.

    ``f`` and ``residual`` (and the Jacobians through ``f``) are the model's
    :meth:`~helisym.model.assembly.HelicopterModel.generation_functions`: the same names, inputs and
    values as ``model.f`` and ``model.residual``, with the blades expanded to SX, which compiles to
    faster code.

    ``jac_f_y`` and ``jac_f_u`` are ``df/dy`` and ``df/du`` through the model's structured
    Jacobian (the ``custom_jacobian`` of ``f``): ``ca.jacobian`` asks it once per chunk of 64
    directions and ``ca.cse`` merges those identical calls into one, so the generated code
    holds the structured Jacobian once, shared by both.
    """
    out = []
    y = ca.MX.sym("y", model.n_states)
    u = ca.MX.sym("u", 4)
    t = ca.MX.sym("t")
    gen = generated_form(model) if set(which) - {"outputs"} else None
    for name in which:
        if name == "f":
            out.append(gen["f"])
        elif name in ("jac_f_y", "jac_f_u"):
            fy = gen["f"](y, u, t)
            var = y if name == "jac_f_y" else u
            out.append(ca.Function(name, [y, u, t], [ca.cse(ca.jacobian(fy, var))], ["y", "u", "t"], ["jac"]))
        elif name == "residual":
            out.append(gen["residual"])
        elif name == "outputs":
            out.append(model.outputs)
        else:
            raise ValueError(f"unknown function {name!r}; expected f, jac_f_y, jac_f_u, residual, outputs")
    return out


def _prefixed(f: ca.Function, prefix: str) -> ca.Function:
    """``f`` under the name ``prefix + f.name()`` (a wrapper calling it: the generated code keeps
    ``f``'s structure, the exported symbols carry the prefix)."""
    if not prefix:
        return f
    args = f.mx_in()
    return ca.Function(prefix + f.name(), args, f.call(args), f.name_in(), f.name_out())


def _readme(model, functions, y0, u0, prefix: str = "") -> str:
    lines = [
        "# helisym generated model code", "",
        f"Aircraft: {model.aircraft.name}. Configuration: {model.config}.", "",
        "## Functions", "",
        f"Every global symbol starts with `{prefix}` (`generate(..., prefix=...)`, `helisym codegen --prefix`),"
        if prefix else "Symbols are unprefixed (`prefix=\"\"`).",
        "so that models generated with different prefixes link into one program.", "",
        "CasADi's C API (https://web.casadi.org/docs/#syntax-for-generating-code): each function",
        "`NAME` comes with `NAME(const casadi_real** arg, casadi_real** res, casadi_int* iw,",
        "casadi_real* w, int mem)`, `NAME_work(...)` giving the sizes of the work arrays, `NAME_incref`,",
        "`NAME_decref`, `NAME_n_in`, `NAME_n_out`, `NAME_sparsity_in/out`. `casadi_real` is `double`.",
        "Outputs are written in CasADi's column-compressed sparse format; the dense vectors below are",
        "dense. Units are SI.", "",
        "| function | inputs (in order) | outputs |", "|---|---|---|",
    ]
    for f in functions:
        ins = ", ".join(f"{f.name_in(i)}[{f.size1_in(i)}x{f.size2_in(i)}]" for i in range(f.n_in()))
        outs = ", ".join(f"{f.name_out(i)}[{f.size1_out(i)}x{f.size2_out(i)}]" for i in range(f.n_out()))
        lines.append(f"| `{f.name()}` | {ins} | {outs} |")
    lines += [
        "", "- `y`: the state vector, layout in `states.csv` (index, name, unit, group);",
        "- `u`: blade pitch `[theta_0, theta_1s, theta_1c, theta_t]` [rad] (`controls.csv`);",
        "- `t`: time [s]; blade 1 is at azimuth `psi = Omega t`;",
        f"- `p`: `[rho, a_sound]` [kg/m^3, m/s], followed by the design offsets `{list(model.parameter_layout.block('design').names) if model.config.design_names else []}` "
        f"when the model was built with `design=`; the model's default is {list(map(float, model.p0))};",
        "- `y_dot`: time derivative of `y` for the implicit `residual` (zero on the motion).",
        "", "## Build", "", "```sh", "make            # libhelisym_model.so and ./example", "./example", "```",
        "", "`example.c` evaluates `f` and the residual at the state of `example_state.h`",
        "(written by `helisym codegen`; the trimmed state when one was given) and prints their norms.", "",
        "With a trim (`helisym codegen --trim-speed KN`, or `generate(..., trim=...)`) the harmonic-balance",
        "trim residual `trim_residual(z, c)` (seed paper Eqs. 12-22; `z` the trim unknowns, `c` the",
        "condition parameters `[airspeed, turn_rate, flight_path_angle, rho, a_sound, lateral switches]`)",
        "and its Jacobian `trim_jacobian(z, c)` are generated as well; `trim_state.h` holds the trimmed",
        "`Z0`, `C0`, and `make example_trim && ./example_trim` prints the residual there (zero to the",
        "trim tolerance) and the Jacobian's size and norm.", "",
    ]
    return "\n".join(lines)


_EXAMPLE = r'''/* helisym generated example: evaluate f and the residual at the state of example_state.h. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "helisym_model.h"
#include "example_state.h"

typedef int (*eval_t)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

/* Evaluate fn on the n_arg inputs arg into out (n_out values); returns |out|. */
static double run(eval_t fn, work_t work, const casadi_real** arg, int n_arg, casadi_real* out, int n_out) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
  const casadi_real** a = calloc(sz_arg + 1, sizeof(casadi_real*));
  casadi_real** r = calloc(sz_res + 1, sizeof(casadi_real*));
  for (casadi_int i = 0; i < sz_arg && i < n_arg; ++i) a[i] = arg[i];
  r[0] = out;
  if (fn(a, r, iw, w, 0)) { fprintf(stderr, "evaluation failed\n"); exit(1); }
  double s = 0;
  for (int i = 0; i < n_out; ++i) s += out[i] * out[i];
  free(iw); free(w); free(a); free(r);
  return sqrt(s);
}

int main(void) {
  static casadi_real ydot[N_STATES], r[N_STATES];
  const casadi_real* arg_f[3] = {Y0, U0, &T0};
  double nf = run(PFX_f, PFX_f_work, arg_f, 3, ydot, N_STATES);
  const casadi_real* arg_r[5] = {Y0, ydot, U0, &T0, P0};
  double nr = run(PFX_residual, PFX_residual_work, arg_r, 5, r, N_STATES);
  printf("|f(y0, u0, t0)| = %.6e\n|residual(y0, f, u0, t0, p0)| = %.6e\n", nf, nr);
  for (int i = 0; i < 3 && i < N_STATES; ++i) printf("y_dot[%d] = %.12e\n", i, ydot[i]);
  return 0;
}
'''

_MAKEFILE = """CC ?= cc
CFLAGS ?= -O1 -fPIC
all: lib{base}.so example
# the model is compiled once; the library and the examples link its object
{base}.o: {base}.c {base}.h
\t$(CC) $(CFLAGS) -c {base}.c -o $@
lib{base}.so: {base}.o
\t$(CC) $(CFLAGS) -shared {base}.o -o $@ -lm
example: example.c {base}.o example_state.h
\t$(CC) $(CFLAGS) example.c {base}.o -o $@ -lm
clean:
\trm -f {base}.o lib{base}.so example example_trim
"""


_EXAMPLE_TRIM = r'''/* helisym generated example: the harmonic-balance trim residual and its Jacobian at the
   trimmed unknowns of trim_state.h (Z0: unknowns, C0: the flight-condition parameters). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "helisym_model.h"
#include "trim_state.h"

typedef int (*eval_t)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

/* Evaluate fn(Z0, C0) into out; the argument and result arrays must hold sz_arg / sz_res pointers. */
static void eval(eval_t fn, work_t work, casadi_real* out) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real** a = calloc(sz_arg + 2, sizeof(casadi_real*));
  casadi_real** r = calloc(sz_res + 1, sizeof(casadi_real*));
  casadi_int* iw = malloc(sizeof(casadi_int) * (sz_iw + 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sz_w + 1));
  a[0] = Z0; a[1] = C0; r[0] = out;
  if (fn(a, r, iw, w, 0)) { fprintf(stderr, "evaluation failed\n"); exit(1); }
  free(a); free(r); free(iw); free(w);
}

int main(void) {
  static casadi_real res[N_TRIM_EQUATIONS];
  eval(PFX_trim_residual, PFX_trim_residual_work, res);
  double mx = 0; int imax = 0;
  for (int i = 0; i < N_TRIM_EQUATIONS; ++i) if (fabs(res[i]) > mx) { mx = fabs(res[i]); imax = i; }
  printf("max |trim_residual(Z0, C0)| = %.6e (equation %d)\n", mx, imax);
  /* The Jacobian d res / d z, column-compressed (sparsity from trim_jacobian_sparsity_out). */
  const casadi_int* sp = PFX_trim_jacobian_sparsity_out(0);
  casadi_int nnz = sp[2 + sp[1]];
  casadi_real* jac = malloc(sizeof(casadi_real) * (nnz + 1));
  eval(PFX_trim_jacobian, PFX_trim_jacobian_work, jac);
  double fro = 0;
  for (casadi_int k = 0; k < nnz; ++k) fro += jac[k] * jac[k];
  printf("trim_jacobian: %lld x %lld, %lld nonzeros, Frobenius norm %.6e\n", (long long)sp[0], (long long)sp[1],
         (long long)nnz, sqrt(fro));
  free(jac);
  return 0;
}
'''


def trim_functions(trim_result) -> list:
    """The harmonic-balance trim residual ``trim_residual(z, c)`` of a trim's equations
    (:class:`helisym.trim.trim.TrimSystem`, seed paper Eqs. 12-22) and its Jacobian
    ``trim_jacobian(z, c) = d res / d z`` (through the model's structured Jacobian)."""
    F = trim_result.system.residual
    z = ca.MX.sym("z", F.size1_in(0))
    c = ca.MX.sym("c", F.size1_in(1))
    res = ca.Function("trim_residual", [z, c], [F(z, c)], ["z", "c"], ["res"])
    jac = ca.Function("trim_jacobian", [z, c], [ca.cse(ca.jacobian(F(z, c), z))], ["z", "c"], ["jac"])
    return [res, jac]


def _c_array(name, v) -> str:
    vals = ", ".join(f"{float(x):.17g}" for x in np.asarray(v, float).ravel())
    return f"static const casadi_real {name}[] = {{{vals}}};\n"


#: Generated by default. The Jacobians (``jac_f_y``, ``jac_f_u``) are available on request: their
#: C is about 6 times that of ``f`` and takes about 10 times as long to compile (docs/codegen.md).
DEFAULT_FUNCTIONS = ("f", "residual", "outputs")
_UNUSED_PRAGMA = ("#if defined(__GNUC__)\n#pragma GCC diagnostic ignored \"-Wunused-parameter\"\n#endif\n")
#: Prefix of the generated C's global symbols (:func:`generate`).
DEFAULT_PREFIX = "helisym_"


def generate(model, out, *, y0=None, u0=None, t0: float = 0.0, overwrite: bool = False,
             functions: Sequence[str] = DEFAULT_FUNCTIONS, trim=None, prefix: str = DEFAULT_PREFIX) -> CodegenResult:
    """Write self-contained C code of ``model`` to the folder ``out``.

    Parameters
    ----------
    model : HelicopterModel
    out : path
        Output folder (created).
    y0, u0, t0 : optional
        State, controls and time written into ``example_state.h`` for the example program
        (default: zero state with the Peters-He mean state at momentum inflow, mid-travel controls).
    overwrite : bool
        Replace existing files.
    functions : sequence of str
        Which Functions to generate (``f`` and ``residual`` are required by the example).
    trim : TrimResult, optional
        A trim of ``model``: its periodic state at ``t0 = 0`` and its controls become the example
        state (unless ``y0``/``u0`` are given), and the trim residual and its Jacobian
        (:func:`trim_functions`) are generated too, with ``trim_state.h`` (the trimmed unknowns
        ``Z0`` and condition parameters ``C0``) and ``example_trim.c``.
    prefix : str
        Prefix of every global symbol of the generated C (default ``"helisym_"``: ``helisym_f``,
        ``helisym_residual``, ``helisym_f_work``, ..., and CasADi's internal symbols), so that
        models generated with different prefixes link into one program. ``""`` gives the bare
        names (``f``, ``residual``) of the first round.

    Returns
    -------
    CodegenResult
    """
    names = ["README.md", "states.csv", "controls.csv", f"{BASENAME}.c", f"{BASENAME}.h", "example.c",
             "example_state.h", "Makefile"]
    if trim is not None:
        if trim.model is not model:
            raise ValueError("generate: the trim result belongs to another model")
        if trim.free:
            raise ValueError(f"generate: give a trim without free condition parameters (got {sorted(trim.free)})")
        names += ["trim_state.h", "example_trim.c"]
        if y0 is None:
            y0, t0 = trim.periodic_state(0.0), 0.0
        if u0 is None:
            u0 = trim.u
    if not isinstance(prefix, str) or not re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)?", prefix):
        raise ValueError(f"prefix: got {prefix!r}; expected a C identifier prefix (letters, digits, '_', "
                         "not starting with a digit) or ''")
    od = OutputDir(out, overwrite=overwrite)
    od.check_free(names)
    fns = model_functions(model, functions) + (trim_functions(trim) if trim is not None else [])
    fns = [_prefixed(f, prefix) for f in fns]
    if y0 is None:
        y0 = np.zeros(model.n_states)
        if "a_1^0" in model.states.names:
            y0[model.states.index("a_1^0")] = 0.03
    if u0 is None:
        c = model.aircraft.controls
        u0 = 0.5 * (np.asarray(c.pitch_min) + np.asarray(c.pitch_max))
    y0 = np.asarray(y0, float).ravel()
    u0 = np.asarray(u0, float).ravel()
    if y0.size != model.n_states or u0.size != 4:
        raise ValueError(f"y0 must have {model.n_states} values and u0 4, got {y0.size} and {u0.size}")
    with tempfile.TemporaryDirectory() as tmp:
        opts = {"with_header": True, **CODEGEN_OPTIONS}
        if prefix:
            opts["prefix"] = prefix.rstrip("_")          # CasADi's internal symbols: <prefix>_casadi_...
        cg = ca.CodeGenerator(f"{BASENAME}.c", opts)
        for f in fns:
            cg.add(f)
        cg.generate(tmp + os.sep)
        # CasADi's generated functions take (arg, res, iw, w, mem) whatever they use: silence
        # -Wunused-parameter for this file only, so that -Wall -Wextra builds are clean
        c_src = _UNUSED_PRAGMA + (Path(tmp) / f"{BASENAME}.c").read_text()
        h_src = (Path(tmp) / f"{BASENAME}.h").read_text()
    od.text(f"{BASENAME}.c", c_src)
    od.text(f"{BASENAME}.h", h_src)
    lay = model.states
    od.csv("states.csv", ["index", "name", "unit", "group"],
           ([i, n, u, g] for i, (n, u, g) in enumerate(zip(lay.names, lay.units, lay.groups))))
    od.csv("controls.csv", ["index", "name", "unit"], ([i, n, "rad"] for i, n in enumerate(model.controls.names)))
    state_h = ("/* written by helisym codegen */\n#include \"helisym_model.h\"\n"
               f"#define N_STATES {model.n_states}\n" + _c_array("Y0", y0) + _c_array("U0", u0)
               + f"static const casadi_real T0 = {float(t0):.17g};\n" + _c_array("P0", model.p0))
    od.text("example_state.h", state_h)
    od.text("example.c", _EXAMPLE.replace("PFX_", prefix))
    makefile = _MAKEFILE.format(base=BASENAME)
    if trim is not None:
        z0 = np.asarray(trim.x, float).ravel()[:trim.system.unknowns.size]
        c0 = np.asarray(trim.c, float).ravel()
        n_eq = fns[-2].size1_out(0)
        od.text("trim_state.h", "/* written by helisym codegen: a trimmed point */\n#include \"helisym_model.h\"\n"
                f"#define N_TRIM_UNKNOWNS {z0.size}\n#define N_TRIM_EQUATIONS {n_eq}\n"
                + _c_array("Z0", z0) + _c_array("C0", c0))
        od.text("example_trim.c", _EXAMPLE_TRIM.replace("PFX_", prefix))
        makefile = makefile.replace("all: lib", "all: example_trim lib") + (
            f"example_trim: example_trim.c {BASENAME}.o trim_state.h\n"
            f"\t$(CC) $(CFLAGS) example_trim.c {BASENAME}.o -o $@ -lm\n")
    od.text("Makefile", makefile)
    od.text("README.md", _readme(model, fns, y0, u0, prefix))
    return CodegenResult(od.root, tuple(od.written), len(c_src.encode()), tuple(f.name() for f in fns))


def compiled_model(model, functions: Sequence[str] = DEFAULT_FUNCTIONS, *, cc: str | None = None, opt: str = "-O1",
                   timeout: float = 1800.0, cache=True, workdir=None, jobs: int | None = None) -> CompiledFunctions:
    """Compiled Functions of a model (names as in :func:`model_functions`).

    With a cache (default: on) the library is keyed by the model's fingerprint (configuration,
    aircraft data, code version: :attr:`HelicopterModel.fingerprint`), the function names, the
    compiler and the flags; a hit loads it without generating or compiling anything. A model
    without a fingerprint is keyed by its generated C. ``jobs``: compiler processes for the
    large generated file (:func:`helisym.model.compiled.compile_jobs`: by default the cores
    available, or ``$HELISYM_CC_JOBS``).
    """
    fns = model_functions(model, functions)
    fp = getattr(model, "fingerprint", "")
    parts = {"model": fp, "which": list(functions)} if fp else None
    return compile_functions(fns, name=BASENAME + "_fns", key_parts=parts, cc=cc, opt=opt, timeout=timeout,
                             cache=cache, workdir=workdir, jobs=jobs)
