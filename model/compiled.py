"""Compiling CasADi Functions to a shared library with the system C compiler, cached on disk.

:func:`compile_library` builds a generated folder's ``helisym_model.c`` (``helisym codegen``);
:func:`compile_functions` generates, compiles and loads any Functions. Both reuse a library from
the on-disk cache of :mod:`helisym.model.cache` (``cache=True``), keyed by the exact C source (or
the caller's ``key_parts``) plus the compiler's identity and flags. Used by
:mod:`helisym.codegen` (which re-exports these names) and by the compiled right-hand side of
:mod:`helisym.analysis.response`; kept in the model layer so neither imports upward.
"""
from __future__ import annotations

import atexit
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import casadi as ca

__all__ = ["BASENAME", "CODEGEN_OPTIONS", "PIPELINE", "compile_library", "compile_functions", "compile_jobs", "CompiledFunctions"]

BASENAME = "helisym_model"

#: Temporary folders holding loaded libraries (removed when the process exits).
_TEMP_DIRS: list[str] = []


def _temp_dir(prefix: str) -> Path:
    d = tempfile.mkdtemp(prefix=prefix)
    _TEMP_DIRS.append(d)
    return Path(d)


@atexit.register
def _remove_temp_dirs() -> None:
    for d in _TEMP_DIRS:
        shutil.rmtree(d, ignore_errors=True)


def _find_compiler(cc: str | None) -> str:
    cc = cc or os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise RuntimeError("no C compiler found (set CC)")
    return cc


@functools.lru_cache(maxsize=None)
def _compiler_identity(cc: str) -> dict:
    """Resolved path and ``--version`` banner of a compiler (part of the library cache key)."""
    path = shutil.which(cc) or cc
    try:
        proc = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
        banner = (proc.stdout or proc.stderr).strip().splitlines()[:1]
    except (OSError, subprocess.SubprocessError):
        banner = []
    real = os.path.realpath(path) if os.path.exists(path) else path
    return {"path": real, "version": banner[0] if banner else ""}


def _compile_command(cc: str, opt: str, src: Path, lib: Path) -> list[str]:
    return [cc, opt, "-fPIC", "-shared", str(src), "-o", str(lib), "-lm"]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


#: How the generated C is prepared before compilation (part of the library cache keys):
#: :func:`helisym.model.c_source.unguard_outputs`, then :func:`helisym.model.c_source.split_units`.
PIPELINE = "unguard-split-1"
#: Options of :class:`casadi.CodeGenerator` for every file helisym generates: without CasADi's
#: comment of each MX instruction (``verbose``), which for the full model's Jacobian are 1 MB of
#: its 8 MB (mostly the index lists of nonzero selections, written out a second time).
CODEGEN_OPTIONS = {"verbose": False}
#: Generated C per translation unit, at least [bytes]: smaller files are compiled whole.
UNIT_BYTES = 500_000


def compile_jobs(jobs: int | None = None) -> int:
    """Parallel compiler processes: ``jobs``, else ``$HELISYM_CC_JOBS``, else the cores this
    process may use (at most 8)."""
    if jobs is None:
        env = os.environ.get("HELISYM_CC_JOBS", "").strip()
        if env:
            if not env.isdigit() or int(env) < 1:
                raise ValueError(f"HELISYM_CC_JOBS: got {env!r}; expected a positive integer")
            jobs = int(env)
        else:
            from helisym.model.parallel import available_cores

            jobs = available_cores(8)
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs: got {jobs!r}; expected a positive integer")
    return jobs


def _run_all(commands: list[list[str]], timeout: float) -> None:
    """Run the compiler ``commands`` at once; raise with the first failure's message."""
    import time

    procs = [subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c in commands]
    end = time.monotonic() + timeout
    try:
        for p in procs:
            try:
                _, err = p.communicate(timeout=max(end - time.monotonic(), 0.0))
            except subprocess.TimeoutExpired:
                raise RuntimeError(f"compilation timed out after {timeout:.0f} s") from None
            if p.returncode:
                raise RuntimeError(f"compilation failed: {err.strip()[:2000]}")
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()


def _compile(cc: str, opt: str, src: Path, lib: Path, timeout: float, jobs: int | None = None) -> int:
    """Compile ``src`` into ``lib``, atomically (a temporary file in the same folder, then
    ``os.replace``): an interrupted compilation never leaves a truncated library.

    The C is first prepared (:data:`PIPELINE`, :mod:`helisym.model.c_source`): the store-dense
    output guards of CasADi's bodies removed, then, for a file of more than :data:`UNIT_BYTES`,
    split into up to :func:`compile_jobs` units compiled at once and linked. ``src`` itself is
    not changed. Returns the number of units."""
    from helisym.model import c_source

    text = c_source.unguard_outputs(src.read_text())
    parts = max(1, min(compile_jobs(jobs), len(text) // UNIT_BYTES))
    units = c_source.split_units(text, parts)
    fd, tmp = tempfile.mkstemp(prefix=f".{lib.name}.", suffix=".tmp", dir=lib.parent)
    os.close(fd)
    try:
        with tempfile.TemporaryDirectory(prefix=".build-", dir=lib.parent) as build:
            paths = []
            for k, unit in enumerate(units):
                paths.append(Path(build) / f"{src.stem}_{k}.c")
                paths[-1].write_text(unit)
            inc = ["-I", str(src.parent.resolve())]            # includes relative to the source, as before
            if len(paths) == 1:
                cmd = _compile_command(cc, opt, paths[0], Path(tmp))
                _run_all([cmd[:1] + inc + cmd[1:]], timeout)
            else:
                objs = [p.with_suffix(".o") for p in paths]
                _run_all([[cc, opt, *inc, "-fPIC", "-c", str(p), "-o", str(o)] for p, o in zip(paths, objs)], timeout)
                _run_all([[cc, "-shared", *map(str, objs), "-o", tmp, "-lm"]], timeout)
        os.replace(tmp, lib)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return len(units)


def _copy_atomic(src: Path, dst: Path) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=".tmp", dir=dst.parent)
    os.close(fd)
    try:
        shutil.copyfile(src, tmp)
        os.chmod(tmp, 0o755)
        os.replace(tmp, dst)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def compile_library(folder, *, cc: str | None = None, opt: str = "-O1", timeout: float = 600.0,
                    cache=False, jobs: int | None = None) -> Path:
    """Compile ``helisym_model.c`` in ``folder`` into a shared library; returns its path.

    Parameters
    ----------
    folder : path
        Holds ``helisym_model.c`` (and ``.h``), e.g. from :func:`generate`.
    cc : str, optional
        C compiler (default ``$CC``, else ``cc`` or ``gcc`` on the path).
    opt : str
        Optimisation flag.
    timeout : float
        Compiler time limit [s].
    cache : bool, path or helisym.model.cache.Cache
        Reuse a library compiled before from the same source (SHA-256 of the ``.c`` and ``.h``
        files) with the same compiler (resolved path and ``--version``) and flags; ``False``
        (default) always compiles. The library is copied into ``folder`` either way.
    jobs : int, optional
        Compiler processes for a large file (:func:`compile_jobs`; the C is compiled in that
        many pieces at once, :func:`_compile`).

    Raises
    ------
    RuntimeError
        If no C compiler is found or the compilation fails (with the compiler's message).
    """
    from helisym.model import cache as _cache

    folder = Path(folder)
    cc = _find_compiler(cc)
    src = folder / f"{BASENAME}.c"
    hdr = folder / f"{BASENAME}.h"
    lib = folder / f"lib{BASENAME}.so"
    store = _cache.resolve_cache(cache)
    if store is None:
        _compile(cc, opt, src, lib, timeout, jobs)
        return lib
    key = _cache.fingerprint("library", source=_sha256(src), header=_sha256(hdr) if hdr.exists() else None,
                             compiler=_compiler_identity(cc), command=_compile_command("cc", opt, Path("x.c"), Path("x.so")),
                             pipeline=PIPELINE)
    hit = store.load_files("library", key, [lib.name])
    if hit is not None:
        _copy_atomic(hit / lib.name, lib)
        return lib
    _compile(cc, opt, src, lib, timeout, jobs)
    store.store_files("library", key, {lib.name: lib}, meta={"source": str(src)})
    return lib


@dataclass(frozen=True)
class CompiledFunctions:
    """Compiled Functions (``casadi.external``) and where they came from."""

    functions: Mapping[str, ca.Function]
    library: Path            #: the loaded library (a private copy on a cache hit)
    c_bytes: int | None      #: size of the generated C [bytes]; None when loaded from the cache
    cached: bool             #: loaded from the cache (no generation, no compilation)
    generate_time: float     #: [s] C generation (0 on a cache hit)
    compile_time: float      #: [s] compilation (0 on a cache hit)

    def __getitem__(self, name: str) -> ca.Function:
        return self.functions[name]


def _load_cached(store, key: str, lib_name: str, functions) -> tuple[dict, Path] | None:
    """The Functions of a cached library (and the path of the private copy they are loaded from),
    each checked against the signature (names, input and output names and shapes) of the
    Function it was generated from; None on a miss or mismatch (the entry is then discarded)."""
    from helisym.model.cache import signature

    hit = store.load_files("compiled", key, [lib_name])
    if hit is None:
        return None
    # Load a private copy: a loaded library is mapped into the process, and whatever later
    # happens to the cache entry (removal, replacement) must not touch the mapped file.
    private = _temp_dir("helisym-lib-") / lib_name
    shutil.copyfile(hit / lib_name, private)
    out = {}
    for f in functions:
        try:
            ext = ca.external(f.name(), str(private))
        except RuntimeError as exc:
            store.discard("compiled", key, f"cannot load {f.name()!r} ({str(exc).splitlines()[0][:200]})")
            return None
        if signature(ext) != signature(f):
            store.discard("compiled", key, f"{f.name()!r}: compiled signature {signature(ext)} differs from {signature(f)}")
            return None
        out[f.name()] = ext
    return out, private


def compile_functions(functions: Sequence[ca.Function], *, name: str = "helisym_functions", key_parts=None,
                      cc: str | None = None, opt: str = "-O1", timeout: float = 1800.0, cache=False,
                      workdir=None, jobs: int | None = None) -> CompiledFunctions:
    """Generate C for ``functions``, compile it into one shared library and load it.

    Parameters
    ----------
    functions : sequence of casadi.Function
        Generated together (shared dependencies once).
    name : str
        Base name of the C file and the library.
    key_parts : mapping, optional
        With a cache: what identifies the functions without generating them (e.g. a model
        fingerprint and the function names, see :func:`compiled_model`). A hit then skips
        generation and compilation. Without it the key is the SHA-256 of the generated C.
    cc, opt, timeout, jobs
        As :func:`compile_library`.
    cache : bool, path or helisym.model.cache.Cache
        See :func:`compile_library`; default ``False``.
    workdir : path, optional
        Folder for the C and the library when not cached (default: a new temporary folder that
        keeps only the library, removed when the process exits).

    Returns
    -------
    CompiledFunctions
    """
    import time

    from helisym.model import cache as _cache

    cc = _find_compiler(cc)
    store = _cache.resolve_cache(cache)
    lib_name = f"lib{name}.so"
    names = [f.name() for f in functions]
    ident = {"compiler": _compiler_identity(cc), "command": _compile_command("cc", opt, Path("x.c"), Path("x.so")),
             "pipeline": PIPELINE,
             "name": name, "functions": names}
    if store is not None and key_parts is not None:
        key = _cache.fingerprint("compiled", **ident, parts=key_parts)
        got = _load_cached(store, key, lib_name, functions)
        if got is not None:
            return CompiledFunctions(got[0], got[1], None, True, 0.0, 0.0)
    wd = Path(workdir) if workdir is not None else _temp_dir("helisym-cc-")
    wd.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False, **CODEGEN_OPTIONS})
    for f in functions:
        cg.add(f)
    cg.generate(str(wd) + os.sep)
    t_gen = time.perf_counter() - t0
    src = wd / f"{name}.c"
    c_bytes = src.stat().st_size
    if store is not None and key_parts is None:
        key = _cache.fingerprint("compiled", **ident, source=_sha256(src))
        got = _load_cached(store, key, lib_name, functions)
        if got is not None:
            return CompiledFunctions(got[0], got[1], c_bytes, True, t_gen, 0.0)
    lib = wd / lib_name
    t0 = time.perf_counter()
    _compile(cc, opt, src, lib, timeout, jobs)
    t_cc = time.perf_counter() - t0
    if workdir is None:
        src.unlink()                              # keep only the library in the temporary folder
    if store is not None:
        store.store_files("compiled", key, {lib_name: lib}, meta={"functions": names, "parts": key_parts})
    return CompiledFunctions({n: ca.external(n, str(lib)) for n in names}, lib, c_bytes, False, t_gen, t_cc)
