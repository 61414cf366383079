"""Preparing generated C for the compiler (helisym.model.c_source, helisym.model.compiled._compile):
the rewritten and split C computes the same values, bit for bit, as CasADi's VM."""
from __future__ import annotations

import re
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from helisym.model import c_source, compiled

CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")


def _functions():
    """An MX Function calling three SX Functions (never inlined, so each is its own C function),
    one of them with a store-dense body (many outputs of few operations) and two outputs."""
    x = ca.SX.sym("x", 6)
    dense = ca.Function("dense", [x], [ca.vertcat(*[x[i % 6] * (i + 1) for i in range(60)]), ca.sin(x)],
                        {"never_inline": True})
    long = ca.Function("long", [x], [ca.cumsum(ca.vertcat(*[ca.cos(x[i % 6] + 0.1 * i) * x[(i + 1) % 6]
                                                               for i in range(300)]))[-1]], {"never_inline": True})
    third = ca.Function("third", [x], [ca.mtimes(ca.DM(np.arange(36.0).reshape(6, 6)), x)], {"never_inline": True})
    xm = ca.MX.sym("x", 6)
    d0, d1 = dense(xm)
    top = ca.Function("top", [xm], [d0[:6] + long(xm) + third(xm), d1 * third(2 * xm)], ["x"], ["a", "b"])
    # only the first output of `dense` is used here: CasADi calls it without a buffer for the second
    first = ca.Function("first_only", [xm], [dense(xm)[0] * 2.0], ["x"], ["a"])
    return [top, first]


def _source(tmp_path, fns):
    cg = ca.CodeGenerator("gen.c", {"with_header": False})
    for f in fns:
        cg.add(f)
    cg.generate(str(tmp_path) + "/")
    return (tmp_path / "gen.c").read_text()


def _check_library(lib, fns):
    rng = np.random.default_rng(3)
    for _ in range(3):
        x = rng.normal(size=6)
        for f in fns:
            ext = ca.external(f.name(), str(lib))
            got, want = ext.call([x]), f.call([x])
            assert len(got) == f.n_out()
            for a, b in zip(got, want):
                assert np.array_equal(np.array(a), np.array(b)), f.name()


def test_top_level_items_partition_the_file(tmp_path):
    src = _source(tmp_path, _functions())
    items = c_source.top_level_items(src)
    assert "".join(t for _, t in items) == src
    kinds = {k for k, _ in items}
    assert kinds == {"pp", "func", "data"}
    assert c_source.top_level_items(src + "\nint broken(void) {\n") is None           # unterminated brace
    assert c_source.split_units(src + "\nint broken(void) {\n", 3) == [src + "\nint broken(void) {\n"]


def test_unguard_rewrites_only_store_dense_bodies(tmp_path):
    src = _source(tmp_path, _functions())
    guards = src.count("!=0) res[")
    out = c_source.unguard_outputs(src)
    # the 66-output body of `dense` (one store per line or so) is rewritten, the long `long` is not
    assert out.count("!=0) res[") < guards and "hs_sink0[60]" in out and "hs_sink1[6]" in out
    assert c_source.unguard_outputs(src, density=1e9) == src
    everything = c_source.unguard_outputs(src, density=0.0)
    assert everything.count("!=0) res[") == 0
    assert c_source.unguard_outputs(src, density=0.0, max_sink=10).count("hs_sink0[60]") == 0


@needs_cc
@pytest.mark.parametrize("density", [0.0, c_source.UNGUARD_DENSITY])
def test_unguarded_c_has_the_vm_values(tmp_path, density):
    fns = _functions()
    src = c_source.unguard_outputs(_source(tmp_path, fns), density=density)
    (tmp_path / "u.c").write_text(src)
    lib = tmp_path / "libu.so"
    subprocess.run([CC, "-O1", "-fPIC", "-shared", str(tmp_path / "u.c"), "-o", str(lib), "-lm"], check=True)
    _check_library(lib, fns)                 # first_only: `dense` called without its second buffer


@needs_cc
def test_split_units_link_into_the_same_library(tmp_path):
    fns = _functions()
    src = c_source.unguard_outputs(_source(tmp_path, fns))
    units = c_source.split_units(src, 3)
    assert len(units) == 3
    assert c_source.split_units(src, 1) == [src]
    # each moved body is defined in exactly one unit
    for name in ("casadi_f0", "casadi_f1", "casadi_f2"):
        defs = [len(re.findall(rf"\n(?:HELISYM_INTERNAL )?int {name}\([^;{{]*\) {{\n", u)) for u in units]
        assert sum(defs) == 1, name
    objs = []
    for k, u in enumerate(units):
        (tmp_path / f"u{k}.c").write_text(u)
        objs.append(str(tmp_path / f"u{k}.o"))
        subprocess.run([CC, "-O1", "-fPIC", "-c", str(tmp_path / f"u{k}.c"), "-o", objs[-1]], check=True)
    lib = tmp_path / "libsplit.so"
    subprocess.run([CC, "-shared", *objs, "-o", str(lib), "-lm"], check=True)
    _check_library(lib, fns)
    # the bodies that lost `static` are linked between the units but not exported by the library
    # (another library's symbols of the same name cannot interpose), the entry points are
    nm = shutil.which("nm")
    if nm:
        exported = subprocess.run([nm, "-D", "--defined-only", str(lib)], capture_output=True, text=True).stdout
        assert re.search(r"\bgen_top\b", exported) or re.search(r"\btop\b", exported)
        assert not re.search(r"_f0\b", exported)
    with pytest.raises(ValueError, match="parts must be at least 1"):
        c_source.split_units(src, 0)


@needs_cc
def test_compile_splits_large_files_and_keeps_the_source(tmp_path, monkeypatch):
    fns = _functions()
    src_text = _source(tmp_path, fns)
    src = tmp_path / "gen.c"
    monkeypatch.setattr(compiled, "UNIT_BYTES", 1000)           # this small file counts as large
    lib = tmp_path / "libgen.so"
    assert compiled._compile(CC, "-O1", src, lib, 120.0, jobs=3) == 3
    assert src.read_text() == src_text
    _check_library(lib, fns)
    assert compiled._compile(CC, "-O1", src, tmp_path / "libone.so", 120.0, jobs=1) == 1
    _check_library(tmp_path / "libone.so", fns)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gen.c", "libgen.so", "libone.so"]   # no build debris


@needs_cc
def test_compile_reports_a_failing_unit(tmp_path, monkeypatch):
    src = tmp_path / "gen.c"
    src.write_text(_source(tmp_path, _functions()).replace("casadi_real a", "casadi_real @", 1))
    monkeypatch.setattr(compiled, "UNIT_BYTES", 1000)
    with pytest.raises(RuntimeError, match="compilation failed"):
        compiled._compile(CC, "-O1", src, tmp_path / "lib.so", 120.0, jobs=2)
    assert not (tmp_path / "lib.so").exists()


def test_compile_jobs(monkeypatch):
    from helisym.model.parallel import available_cores

    monkeypatch.delenv("HELISYM_CC_JOBS", raising=False)
    assert compiled.compile_jobs() == available_cores(8) and 1 <= available_cores(1) == 1
    assert available_cores() >= available_cores(2) >= 1
    assert compiled.compile_jobs(3) == 3
    monkeypatch.setenv("HELISYM_CC_JOBS", "5")
    assert compiled.compile_jobs() == 5
    monkeypatch.setenv("HELISYM_CC_JOBS", "many")
    with pytest.raises(ValueError, match="HELISYM_CC_JOBS: got 'many'"):
        compiled.compile_jobs()
    with pytest.raises(ValueError, match="jobs: got 0"):
        compiled.compile_jobs(0)
