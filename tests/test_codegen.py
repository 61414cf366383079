"""Generated C agrees with the CasADi VM; the example program builds and runs."""
from __future__ import annotations

import logging
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

import helisym
from helisym import codegen
from helisym.codegen import compile_functions, compile_library, compiled_model, generate
from helisym.model.cache import Cache

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler")


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    model = helisym.build_model(aero="quasi_steady", n_modes=2, n_aero_stations=4, n_unsteady_stations=2)
    out = tmp_path_factory.mktemp("cg")
    y0 = np.zeros(model.n_states)
    y0[model.states.index("a_1^0")] = 0.03
    y0[model.states.index("u")] = 20.0
    u0 = np.radians([18.0, 1.0, -1.0, 12.0])
    res = generate(model, out, y0=y0, u0=u0, t0=0.01)
    return model, out, res, y0, u0


@pytest.fixture(scope="module")
def compiled(generated, tmp_path_factory):
    """The generated folder compiled through a (fresh, private) library cache: a miss."""
    store = Cache(tmp_path_factory.mktemp("libcache"))
    lib = compile_library(generated[1], cache=store)
    assert store.usage().by_kind == {"library": 1}
    return lib, store


def test_generated_library_matches_vm(generated, compiled):
    model, out, res, y0, u0 = generated
    lib, _ = compiled
    f_c = ca.external("helisym_f", str(lib))
    r_c = ca.external("helisym_residual", str(lib))
    yd_vm = np.array(model.f(y0, u0, 0.01)).ravel()
    yd_c = np.array(f_c(y0, u0, 0.01)).ravel()
    # Same operations in the same order: agreement to round-off (1e-12 of the largest entry).
    assert np.max(np.abs(yd_c - yd_vm)) <= 1e-12 * np.max(np.abs(yd_vm))
    r_vm = np.array(model.residual(y0, yd_vm, u0, 0.01, model.p0)).ravel()
    r_cc = np.array(r_c(y0, yd_vm, u0, 0.01, model.p0)).ravel()
    assert np.max(np.abs(r_cc - r_vm)) <= 1e-9 * max(1.0, np.max(np.abs(r_vm)))
    names = {p.name for p in res.files}
    assert {"README.md", "states.csv", "helisym_model.c", "helisym_model.h", "example.c", "Makefile"} <= names
    assert "theta_0" in (out / "controls.csv").read_text()


def test_example_program_runs(generated):
    model, out, res, y0, u0 = generated
    subprocess.run(["make", "-s", "-C", str(out), "example"], check=True, capture_output=True, timeout=600)
    run = subprocess.run([str(out / "example")], check=True, capture_output=True, text=True)
    norm_f = float(run.stdout.split("|f(y0, u0, t0)| = ")[1].split()[0])
    # printed with 7 significant digits (%.6e)
    assert norm_f == pytest.approx(np.linalg.norm(model.evaluate(y0, u0, 0.01)), rel=1e-6)
    norm_r = float(run.stdout.split("|residual(y0, f, u0, t0, p0)| = ")[1].split()[0])
    assert norm_r < 1e-6 * norm_f


def test_refuses_to_overwrite(generated):
    model, out, *_ = generated
    with pytest.raises(FileExistsError):
        generate(model, out)


def no_compiler(*args, **kwargs):
    raise AssertionError("compiled although the library is cached")


def test_compile_library_cache_hit(generated, compiled, monkeypatch):
    model, out, res, y0, u0 = generated
    lib, store = compiled
    lib.unlink()
    monkeypatch.setattr(codegen, "_compile", no_compiler)
    assert compile_library(out, cache=store) == lib and lib.exists()          # copied from the cache
    yd_c = np.array(ca.external("helisym_f", str(lib))(y0, u0, 0.01))
    yd_vm = np.array(model.f(y0, u0, 0.01))
    assert np.max(np.abs(yd_c - yd_vm)) <= 1e-12 * np.max(np.abs(yd_vm))      # as the freshly compiled one


def tiny(scale=2.0):
    x = ca.MX.sym("x", 3)
    return ca.Function("tiny", [x], [ca.sin(x) * scale], ["x"], ["y"])


def test_compile_functions_cache(tmp_path, caplog):
    store = Cache(tmp_path / "c")
    x = np.array([0.1, 0.2, -0.3])
    first = compile_functions([tiny()], name="tiny", key_parts={"v": 1}, cache=store, workdir=tmp_path / "w1")
    assert not first.cached and first.c_bytes > 0
    again = compile_functions([tiny()], name="tiny", key_parts={"v": 1}, cache=store, workdir=tmp_path / "w2")
    assert again.cached and again.c_bytes is None and not (tmp_path / "w2").exists()  # nothing generated
    assert np.allclose(np.array(again["tiny"](x)).ravel(), 2 * np.sin(x), rtol=1e-15, atol=0)
    # keyed by the generated source when no key parts are given: another scale is another library
    assert not compile_functions([tiny(3.0)], name="tiny", cache=store).cached
    assert compile_functions([tiny(3.0)], name="tiny", cache=store).cached
    # a damaged library in the cache is detected by its checksum and rebuilt, never loaded
    (cached_lib,) = [p for p in (tmp_path / "c" / "compiled").glob("*/libtiny.so")
                     if (p.parent / "manifest.json").read_text().count('"v": 1')]
    entry = cached_lib.parent
    assert again.library != cached_lib                                        # loaded from a private copy
    b = bytearray(cached_lib.read_bytes())
    b[len(b) // 2] ^= 0xFF
    cached_lib.write_bytes(bytes(b))
    with caplog.at_level(logging.WARNING, logger="helisym.cache"):
        rebuilt = compile_functions([tiny()], name="tiny", key_parts={"v": 1}, cache=store)
    assert not rebuilt.cached and "sha256" in caplog.text and entry.exists()  # re-published
    assert np.allclose(np.array(rebuilt["tiny"](x)).ravel(), 2 * np.sin(x), rtol=1e-15, atol=0)
    # compiler flags are part of the key
    assert not compile_functions([tiny()], name="tiny", key_parts={"v": 1}, cache=store, opt="-O0").cached


def test_compiled_model_cache(generated, tmp_path, monkeypatch):
    model = generated[0]
    store = Cache(tmp_path)
    first = compiled_model(model, ("f",), cache=store)
    assert not first.cached
    monkeypatch.setattr(codegen.ca, "CodeGenerator", no_compiler)             # a hit generates nothing
    hit = compiled_model(model, ("f",), cache=store)
    assert hit.cached
    y = np.zeros(model.n_states)
    y[model.states.index("a_1^0")] = 0.03
    u = np.radians([15.0, 0.5, -0.5, 10.0])
    vm = np.array(model.f(y, u, 0.0))
    assert np.max(np.abs(np.array(hit["f"](y, u, 0.0)) - vm)) <= 1e-12 * np.max(np.abs(vm))


def test_jacobian_functions_use_the_structured_jacobian(generated):
    """jac_f_y / jac_f_u are the model's structured Jacobian (one call) of the generation form of f
    (``generation_functions``: the blades expanded to SX), the numbers of model.evaluate_jacobian
    (itself checked against finite differences in tests/model) to 1e-12 of the largest entry: the
    structured Jacobian is evaluated at that f's coupled rates, equal to the model's to round-off."""
    from helisym.codegen import model_functions

    model, out, res, y0, u0 = generated
    jy, ju = model_functions(model, ("jac_f_y", "jac_f_u"))
    a, b = model.evaluate_jacobian(y0, u0, 0.01)
    for got, want in ((np.array(jy(y0, u0, 0.01)), a), (np.array(ju(y0, u0, 0.01)), b)):
        assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


def test_trim_residual_code_at_the_trimmed_state(tmp_path):
    """C of the harmonic-balance trim residual and its Jacobian: same values as the VM, and the
    example program evaluates the residual at the trimmed unknowns (small by construction)."""
    import helisym
    from helisym.codegen import generate, trim_functions
    from helisym.trim import FlightCondition

    model = helisym.build_model(aero="quasi_steady", n_modes=2, n_aero_stations=6)
    tr = helisym.trim(model, FlightCondition(0.0), solver="newton")
    out = tmp_path / "cg_trim"
    res = generate(model, out, trim=tr, functions=("f", "residual"))
    assert {"trim_state.h", "example_trim.c"} <= {p.name for p in res.files}
    subprocess.run(["make", "-s", "-C", str(out), "example_trim", "libhelisym_model.so"], check=True,
                   capture_output=True, timeout=600)
    run = subprocess.run([str(out / "example_trim")], check=True, capture_output=True, text=True)
    max_c = float(run.stdout.split("max |trim_residual(Z0, C0)| = ")[1].split()[0])
    z0 = tr.x[:tr.system.unknowns.size]
    r_vm = np.array(tr.system.residual(z0, tr.c)).ravel()
    assert max_c == pytest.approx(np.abs(r_vm).max(), rel=1e-5, abs=1e-14)   # %.6e print
    assert max_c < 1e-8                                                        # the trim's tolerance
    lib = out / "libhelisym_model.so"
    res_c, jac_c = ca.external("helisym_trim_residual", str(lib)), ca.external("helisym_trim_jacobian", str(lib))
    res_vm, jac_vm = trim_functions(tr)
    zp = z0 + 1e-3 * np.random.default_rng(0).standard_normal(z0.size)
    assert np.abs(np.array(res_c(zp, tr.c)) - np.array(res_vm(zp, tr.c))).max() <= 1e-11
    j_c, j_vm = np.array(jac_c(zp, tr.c)), np.array(jac_vm(zp, tr.c))
    assert np.abs(j_c - j_vm).max() <= 1e-10 * max(1.0, np.abs(j_vm).max())
    assert "Frobenius norm" in run.stdout


SANITIZE = "-O0 -g -fPIC -Wall -Wextra -Werror -fsanitize=address,undefined -fno-omit-frame-pointer"


def _sanitizers_work(tmp_path) -> bool:
    src = tmp_path / "probe.c"
    src.write_text("int main(void) { return 0; }\n")
    r = subprocess.run(["cc", *SANITIZE.split(), str(src), "-o", str(tmp_path / "probe")], capture_output=True)
    return r.returncode == 0 and subprocess.run([str(tmp_path / "probe")]).returncode == 0


def test_examples_are_clean_under_the_sanitizers(tmp_path):
    """The Makefile builds the model once and both examples with ``-Wall -Wextra -Werror`` and
    AddressSanitizer + UndefinedBehaviorSanitizer; they run without a report and the trim example
    reads the trimmed state (residual at the trim's tolerance)."""
    if not _sanitizers_work(tmp_path):
        pytest.skip("the C compiler has no AddressSanitizer/UndefinedBehaviorSanitizer")
    from helisym.trim import FlightCondition

    model = helisym.build_model(aero="quasi_steady", n_modes=2, n_aero_stations=4, n_unsteady_stations=2)
    tr = helisym.trim(model, FlightCondition(0.0), solver="newton")
    out = tmp_path / "cg"
    generate(model, out, trim=tr, functions=("f", "residual"))
    env = {**__import__("os").environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=1",
           "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1"}
    build = subprocess.run(["make", "-C", str(out), f"CFLAGS={SANITIZE}", "example", "example_trim"],
                           capture_output=True, text=True, timeout=600, env=env)
    assert build.returncode == 0, build.stderr[-2000:]
    assert "warning" not in build.stderr
    assert build.stdout.count("helisym_model.c -o helisym_model.o") == 1          # the model compiled once
    for exe in ("example", "example_trim"):
        run = subprocess.run([str(out / exe)], capture_output=True, text=True, env=env, timeout=120)
        assert run.returncode == 0 and "ERROR: AddressSanitizer" not in run.stderr and "runtime error" not in run.stderr, \
            run.stderr[-2000:]
        if exe == "example_trim":
            assert float(run.stdout.split("max |trim_residual(Z0, C0)| = ")[1].split()[0]) < 1e-8


def test_two_prefixed_models_link_into_one_program(tmp_path):
    """Every global symbol carries the prefix (``nm``), so two generated models link together."""
    models = {"helisym_": helisym.build_model(aero="quasi_steady", n_modes=2, n_aero_stations=4),
              "uh60b_": helisym.build_model(aero="quasi_steady", n_modes=3, n_aero_stations=4)}
    objs = []
    for prefix, m in models.items():
        out = tmp_path / prefix
        generate(m, out, functions=("f",), prefix=prefix)
        obj = out / "helisym_model.o"
        subprocess.run(["cc", "-O0", "-c", str(out / "helisym_model.c"), "-o", str(obj)], check=True,
                       capture_output=True, timeout=600)
        if shutil.which("nm"):
            syms = subprocess.run(["nm", "-g", "--defined-only", str(obj)], capture_output=True, text=True).stdout
            names = [ln.split()[-1] for ln in syms.splitlines() if ln.strip()]
            assert names and all(n.startswith(prefix) for n in names), [n for n in names if not n.startswith(prefix)]
        objs.append(obj)
    main = tmp_path / "main.c"
    main.write_text('#include <stdio.h>\n#include "helisym_/helisym_model.h"\n#include "uh60b_/helisym_model.h"\n'
                    'int main(void) {\n  printf("%lld %lld\\n", (long long)helisym_f_sparsity_in(0)[0],\n'
                    '         (long long)uh60b_f_sparsity_in(0)[0]);\n  return 0;\n}\n')
    exe = tmp_path / "two"
    subprocess.run(["cc", "-Wall", "-Wextra", "-Werror", "-I", str(tmp_path), str(main), *map(str, objs), "-o", str(exe),
                    "-lm"], check=True, capture_output=True, timeout=600)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    assert [int(v) for v in out] == [m.n_states for m in models.values()]
    with pytest.raises(ValueError, match="prefix"):
        generate(models["helisym_"], tmp_path / "bad", prefix="9x")
