"""Where gcc's time goes on the full model's generated Jacobian, and what helisym's preparation of
the C (:mod:`helisym.model.c_source`) does to it (issue #13).

Usage::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/c_compile_bench.py [--top 8] [--jobs 2]

Generates the C of df/dy of the default 218-state model (``ca.jacobian`` of f, the form
``model_core_bench.py --compile`` compiles, through the model's structured Jacobian) as helisym
writes it (``helisym.model.compiled.CODEGEN_OPTIONS``) and reports, in one run:

- gcc -O1 of the whole file as CasADi writes it, of the file with the store-dense output guards
  removed (:func:`~helisym.model.c_source.unguard_outputs`), and as helisym compiles it (also
  split into units compiled at once, ``--jobs``); the libraries' outputs against the CasADi VM;
- the ``--top`` largest generated function bodies, each compiled alone (the others declared)
  with its guards and without: lines, guarded stores per line, and both gcc times -- the
  measurements behind :data:`~helisym.model.c_source.UNGUARD_DENSITY`.

The figures go to docs/performance.md.
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from helisym.model import c_source  # noqa: E402
from helisym.model import compiled as _compiled  # noqa: E402
from helisym.model.assembly import build_model  # noqa: E402

U0 = np.radians([12.0, 1.0, -1.0, 10.0])


def _gcc(src: Path, out: Path, *, shared: bool = True) -> float:
    cmd = ["gcc", "-O1", "-fPIC"] + (["-shared"] if shared else ["-c"]) + [str(src), "-o", str(out)] + (
        ["-lm"] if shared else [])
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    return time.perf_counter() - t0


def _alone(items, idx: int) -> str:
    """The unit holding only item ``idx``'s body (every other function and array declared)."""
    return c_source.assemble_units(items, {idx: 1})[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=8, help="largest function bodies compiled alone")
    ap.add_argument("--jobs", type=int, default=None, help="compiler processes (default: helisym's)")
    args = ap.parse_args(argv)
    print(f"load average at start: {' '.join(open('/proc/loadavg').read().split()[:3])} (2 cores)")
    model = build_model()
    y = ca.MX.sym("y", model.n_states)
    jac = ca.Function("jac_helisym", [y], [ca.cse(ca.jacobian(model.f(y, U0, 0.013), y))])
    rng = np.random.default_rng(0)
    y0 = np.zeros(model.n_states)
    y0[0] = 40.0
    y0 += 0.01 * rng.normal(size=y0.size)
    ref = np.array(jac(y0))
    with tempfile.TemporaryDirectory(prefix="helisym-c-bench-") as wd:
        cg = ca.CodeGenerator("jac_helisym.c", {"with_header": False, **_compiled.CODEGEN_OPTIONS})
        cg.add(jac)
        src = Path(cg.generate(wd + os.sep))
        text = src.read_text()
        unguarded = c_source.unguard_outputs(text)
        (Path(wd) / "unguarded.c").write_text(unguarded)
        print(f"C of df/dy: {len(text) / 1e6:.2f} MB; {text.count('!=0) res[')} guarded output stores, "
              f"{unguarded.count('!=0) res[')} after unguard_outputs (density {c_source.UNGUARD_DENSITY})")
        times = {"whole, as CasADi writes it": _gcc(src, Path(wd) / "whole.so"),
                 "whole, unguarded": _gcc(Path(wd) / "unguarded.c", Path(wd) / "unguarded.so")}
        t0 = time.perf_counter()
        units = _compiled._compile("gcc", "-O1", src, Path(wd) / "prepared.so", 1800.0, args.jobs)
        times[f"as helisym compiles it ({units} units, {_compiled.compile_jobs(args.jobs)} jobs)"] = time.perf_counter() - t0
        for (k, t), lib in zip(times.items(), ("whole.so", "unguarded.so", "prepared.so")):
            got = np.array(ca.external("jac_helisym", str(Path(wd) / lib))(y0))
            print(f"   gcc -O1 {k:44s} {t:6.1f} s  (max |C - VM| {np.max(np.abs(got - ref)):.1e})")
        base = times["whole, as CasADi writes it"]
        short = ("unguarded", "as helisym compiles it")
        print("   ratios to the whole file: " + ", ".join(f"{s} {t / base:.2f}" for s, t in zip(short, list(times.values())[1:])))
        items = c_source.top_level_items(text)
        funcs = sorted(((j, t) for j, (kind, t) in enumerate(items) if kind == "func"), key=lambda f: -len(f[1]))
        print(f"the {args.top} largest function bodies, each compiled alone (gcc -O1 -c):")
        print(f"   {'function':14s} {'kB':>6s} {'lines':>7s} {'stores/line':>11s} {'guarded s':>10s} {'unguarded s':>12s}")
        for j, body in funcs[:args.top]:
            name = re.match(r"(?:static )?\w+ (\w+)\(", body).group(1)
            stores = body.count("!=0) res[")
            lines = body.count("\n")
            t_g, t_u = [], []
            for variant, acc in ((text, t_g), (None, t_u)):
                one = _alone(items, j)
                if variant is None:
                    one = c_source.unguard_outputs(one, density=0.0)
                (Path(wd) / "one.c").write_text(one)
                acc.append(_gcc(Path(wd) / "one.c", Path(wd) / "one.o", shared=False))
            print(f"   {name:14s} {len(body) / 1e3:6.0f} {lines:7d} {stores / max(lines, 1):11.3f} {t_g[0]:10.1f} {t_u[0]:12.1f}")
    print(f"load average at the end: {' '.join(open('/proc/loadavg').read().split()[:3])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
