"""Preparing CasADi's generated C for the compiler: output stores and translation units.

CasADi writes one C file per :class:`casadi.CodeGenerator`. Two of its features make large
files slow to compile with gcc, and this module rewrites both before :mod:`helisym.model.compiled`
compiles them; the functions compute the same values bit for bit (the same statements, in the
same order, on the same data).

- **Guarded output stores.** An SX Function's body stores each output nonzero as
  ``if (res[k]!=0) res[k][i]=a;``, so that a caller may pass no buffer for an output it does not
  want. A body with thousands of such stores among few other statements is thousands of basic
  blocks with long-lived values across them, where gcc -O1's SSA and register passes grow faster
  than linearly: the full model's ``assembly_pre_jacobian`` (2,416 stores in 8,190 lines) took
  18.4 s alone, a third of the whole Jacobian file's time. :func:`unguard_outputs` points each
  output, once, either at the caller's buffer or at a local sink and stores unconditionally
  (3.9 s for that body). Long straight-line bodies with few stores per line are left as they
  are: there the branches split a huge basic block into pieces, which gcc's register allocation
  needs (the blade Jacobian's kernel-input Jacobian, 0.037 stores per line in 49,892 lines: 7.1 s
  guarded, 17.3 s unguarded). :data:`UNGUARD_DENSITY` is the threshold between the two,
  measured on the full model's C (``benchmarks/c_compile_bench.py``, docs/performance.md).
- **One translation unit.** gcc compiles one file on one core. :func:`split_units` distributes
  the file's ``casadi_f<N>`` function definitions over several files, balanced by their lines,
  that compile in parallel into objects linked into one library. The functions lose ``static``
  (their names are already unique: CasADi prefixes every internal symbol with the file's name),
  the constant arrays are defined in the first unit and declared ``extern`` in the others, and
  every unit repeats the preprocessor lines and declares every function.

Both work on the text as CasADi 3.6-3.8 writes it: top-level definitions start at column 0 and
end with ``}`` at column 0. A file that does not parse that way is compiled as it is
(:func:`split_units` returns it whole).
"""
from __future__ import annotations

import re

__all__ = ["UNGUARD_DENSITY", "MAX_SINK", "unguard_outputs", "split_units", "assemble_units", "top_level_items"]

#: Guarded output stores per line of a function body from which :func:`unguard_outputs` rewrites
#: it. Measured on the full model's Jacobian (``benchmarks/c_compile_bench.py``, docs/performance.md):
#: the body with 0.30 compiles 4.7 times faster unguarded; among those with 0.04-0.11 some compile
#: faster and the longest 2.4 times slower, which their density does not tell apart.
UNGUARD_DENSITY = 0.2
#: Largest output (nonzeros) given a local sink; larger outputs keep their guards (the sink
#: lives on the stack: 16,384 doubles are 128 kB).
MAX_SINK = 16384

_SX_BODY = re.compile(r"^((?:static )?int \w+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                      r"casadi_real\* w, int mem\) \{\n)(.*?)(^\}\n)", re.S | re.M)
_STORE = re.compile(r"if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=")
_MOVABLE = re.compile(r"static int casadi_f\d+\(")


def unguard_outputs(source: str, *, density: float = UNGUARD_DENSITY, max_sink: int = MAX_SINK) -> str:
    """``source`` with the guarded output stores of its store-dense function bodies unguarded.

    In a body with at least ``density`` stores ``if (res[k]!=0) res[k][i]=...;`` per line, each
    output ``k`` of at most ``max_sink`` nonzeros gets a pointer, set once to ``res[k]`` or (if
    the caller passed none) to a local array, and the stores go through it unconditionally. The
    values written to the caller's buffers are the same; a missing buffer is still never
    written.

    Parameters
    ----------
    source : str
        C from :class:`casadi.CodeGenerator`.
    density : float
        Stores per line from which a body is rewritten (:data:`UNGUARD_DENSITY`).
    max_sink : int
        Largest output given a sink (:data:`MAX_SINK`).

    Returns
    -------
    str
    """
    def one(m):
        head, body, tail = m.groups()
        stores = _STORE.findall(body)
        if not stores or len(stores) < density * body.count("\n"):
            return m.group(0)
        sizes: dict[str, int] = {}
        for k, i in stores:
            sizes[k] = max(sizes.get(k, 0), int(i) + 1)
        keep = {k for k, n in sizes.items() if n <= max_sink}
        if not keep:
            return m.group(0)
        body = _STORE.sub(lambda s: f"hs_out{s.group(1)}[{s.group(2)}]=" if s.group(1) in keep else s.group(0), body)
        decl = "".join(f"  casadi_real hs_sink{k}[{sizes[k]}], *hs_out{k} = res[{k}] ? res[{k}] : hs_sink{k};\n"
                       for k in sorted(keep, key=int))
        return head + decl + body + tail
    return _SX_BODY.sub(one, source)


def _line_end(text: str, i: int) -> int:
    j = text.find("\n", i)
    return len(text) if j < 0 else j + 1


def top_level_items(source: str) -> list[tuple[str, str]] | None:
    """The top-level items of a generated C file, in order, as ``(kind, text)``: ``"pp"``
    (preprocessor lines, blank lines, comments, the ``extern "C"`` braces and type definitions:
    repeated in every unit), ``"func"`` (a function definition) or ``"data"`` (a declaration,
    with or without an initializer). Their texts joined are ``source``. None if the file does
    not parse (an unterminated comment, string or brace)."""
    items: list[tuple[str, str]] = []
    i, n = 0, len(source)
    while i < n:
        j = _line_end(source, i)
        line = source[i:j]
        s = line.strip()
        if not s or s.startswith("#") or s in ('extern "C" {', '} /* extern "C" */'):
            while line.rstrip("\n").endswith("\\") and j < n:      # continued preprocessor line
                k = _line_end(source, j)
                line, j = line + source[j:k], k
            items.append(("pp", line))
            i = j
            continue
        if s.startswith("/*"):
            k = source.find("*/", i)
            if k < 0:
                return None
            j = _line_end(source, k + 2)
            items.append(("pp", source[i:j]))
            i = j
            continue
        depth, k, kind = 0, i, None
        while True:
            if k >= n:
                return None
            c = source[k]
            if c == "/" and source.startswith("/*", k):
                k = source.find("*/", k)
                if k < 0:
                    return None
                k += 2
                continue
            if c in "\"'":
                k += 1
                while k < n and source[k] != c:
                    k += 2 if source[k] == "\\" else 1
                k += 1
                continue
            if c == "{":
                if depth == 0 and kind is None:
                    head = source[i:k]
                    kind = "func" if ")" in head and "=" not in head else "data"
                depth += 1
            elif c == "}":
                depth -= 1
                if depth < 0:
                    return None
                if depth == 0 and kind == "func":
                    k += 1
                    break
            elif c == ";" and depth == 0:
                k += 1
                kind = kind or "data"
                break
            k += 1
        j = _line_end(source, k)
        text = source[i:j]
        if kind == "data" and re.match(r"\s*(typedef|struct|union|enum)\b", text) and "=" not in text:
            kind = "pp"
        items.append((kind, text))
        i = j
    return items


#: Marks the definitions that lose ``static`` in a split file: linkable between its units, not
#: exported from the library (and not interposable by another library's symbols of the same name).
_INTERNAL = "HELISYM_INTERNAL"
_INTERNAL_DEF = ("#if defined(__GNUC__) || defined(__clang__)\n"
                 f"#define {_INTERNAL} __attribute__((visibility(\"hidden\")))\n"
                 f"#else\n#define {_INTERNAL}\n#endif\n")


def _no_static(text: str) -> str:
    return re.sub(r"^static\s+", _INTERNAL + " ", text)


def split_units(source: str, parts: int) -> list[str]:
    """``source`` as up to ``parts`` translation units that compile separately and link into a
    library with the same functions.

    The ``casadi_f<N>`` definitions (the generated Functions' bodies) are distributed over the
    units, largest first to the unit with the fewest lines; the first unit also keeps everything
    else (CasADi's helper routines, the constant arrays, the exported entry points). Every unit
    repeats the preprocessor lines and declares every function and array it does not define.

    Parameters
    ----------
    source : str
        C from :class:`casadi.CodeGenerator` (after :func:`unguard_outputs` or not).
    parts : int
        Number of units wanted (at least 1).

    Returns
    -------
    list of str
        ``[source]`` when ``parts`` is 1, the file does not parse (:func:`top_level_items`) or
        has no function to move; otherwise the units, the first one holding the entry points.
    """
    if parts < 1:
        raise ValueError(f"split_units: parts must be at least 1, got {parts}")
    items = top_level_items(source) if parts > 1 else None
    if not items:
        return [source]
    movable = [(idx, t.count("\n")) for idx, (kind, t) in enumerate(items) if kind == "func" and _MOVABLE.match(t)]
    if not movable:
        return [source]
    loads = [0] * parts
    loads[0] = sum(t.count("\n") for idx, (kind, t) in enumerate(items) if kind == "func" and not _MOVABLE.match(t))
    home: dict[int, int] = {}
    for idx, lines in sorted(movable, key=lambda m: -m[1]):
        unit = min(range(parts), key=lambda p: loads[p])
        home[idx] = unit
        loads[unit] += lines
    return list(assemble_units(items, home).values())


def assemble_units(items, home: dict[int, int]) -> dict[int, str]:
    """Translation units from :func:`top_level_items` ``items`` and ``home``, the unit of each
    function item to move (index into ``items`` -> unit number; every other function and all
    data stay in unit 0): ``{unit: source}`` in unit order, unit 0 first."""
    used = sorted(set(home.values()) | {0})
    units: dict[int, list[str]] = {p: [_INTERNAL_DEF] for p in used}
    for idx, (kind, text) in enumerate(items):
        if kind == "pp":
            for u in units.values():
                u.append(text)
        elif kind == "func":
            if "inline" in text[:text.index("{")]:      # an inline helper: its definition in every unit
                for u in units.values():
                    u.append(text)
                continue
            body = _no_static(text)
            proto = body[:body.index("{")].rstrip() + ";\n"
            where = home.get(idx, 0)
            for p, u in units.items():
                u.append(body if p == where else proto)
        else:
            body = _no_static(text)
            head = body.split("=")[0].rstrip().rstrip(";").rstrip()
            decl = "extern " + head + ";\n"
            for p, u in units.items():
                u.append(body if p == 0 else decl)
    return {p: "".join(units[p]) for p in used}
