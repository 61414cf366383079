"""Generate the API reference ``docs/api.md`` from the docstrings (``make docs``).

Pure Python (importlib, inspect, pkgutil; no Sphinx). Walks the public modules -- ``helisym``,
``helisym.model.*``, ``helisym.trim.*``, ``helisym.analysis.*``, ``helisym.maneuver.*``, ``helisym.codegen``,
``helisym.io`` and ``helisym.study`` (submodules whose name starts with ``_`` are private) -- and
documents every name of each module's ``__all__``:

- a function or class **defined in that module** in full: its signature and its numpydoc
  docstring rendered as markdown (sections ``Parameters``, ``Returns``, ... as definition lists,
  ``::`` literal blocks and ``>>>`` examples as code); a class also with its public methods and
  properties (those defined in the class body, not inherited);
- a name re-exported from another module (e.g. ``helisym.trim.trim`` in ``helisym.trim``) by a
  link to where it is documented;
- a constant by its value (abbreviated) and its ``#:`` doc comment in the source, if any.

Headings carry names only (``### helisym.trim.trim.trim``), never signatures, so that a written
reference can be checked against the sources in names. ``docs/api.md`` is a build product of
``make docs``, not committed.

Usage: ``python docs/gen_api.py [--out docs/api.md] [--check]``; ``--check`` writes nothing and
exits 1 if the file at ``--out`` misses a generated heading (names only).
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import inspect
import pkgutil
import re
import sys
from pathlib import Path
from typing import Any, Iterator

#: Packages whose public submodules are documented (besides the package itself).
PACKAGES = ("helisym.model", "helisym.trim", "helisym.analysis", "helisym.maneuver")
#: Single modules documented.
MODULES = ("helisym", "helisym.codegen", "helisym.correlation", "helisym.io", "helisym.study")
#: numpydoc sections whose entries are ``name : type`` followed by an indented description.
_LIST_SECTIONS = {"Parameters", "Other Parameters", "Returns", "Yields", "Receives", "Raises", "Warns",
                  "Attributes", "Methods"}
_HEADING_RE = re.compile(r"^#{2,4} (\S+)$", re.M)


def public_modules() -> list[str]:
    """Names of the documented modules, in documentation order.

    Returns
    -------
    list of str
        :data:`MODULES` first, then each package of :data:`PACKAGES` and its submodules whose
        names do not start with ``_`` (alphabetical).
    """
    names = [MODULES[0]]
    for pkg in PACKAGES:
        mod = importlib.import_module(pkg)
        names.append(pkg)
        names += sorted(f"{pkg}.{m.name}" for m in pkgutil.iter_modules(mod.__path__) if not m.name.startswith("_"))
    names += list(MODULES[1:])
    return names


def module_all(mod) -> list[str]:
    """The public names of a module: its ``__all__``, or (without one) the functions and classes
    it defines whose names do not start with ``_``."""
    if hasattr(mod, "__all__"):
        return list(mod.__all__)
    return [n for n, v in vars(mod).items() if not n.startswith("_")
            and (inspect.isfunction(v) or inspect.isclass(v)) and getattr(v, "__module__", None) == mod.__name__]


def _defined_in(obj, modname: str) -> bool:
    return getattr(obj, "__module__", None) == modname


def _signature(name: str, obj) -> str:
    try:
        sig = str(inspect.signature(obj))
    except (TypeError, ValueError):
        return f"{name}(...)"
    return f"{name}{sig}"


def _inline(text: str) -> str:
    """reST inline markup to markdown: roles ``:func:`x``` -> ```x```, ````code```` -> ```code```."""
    text = re.sub(r":(?:func|class|meth|mod|attr|data|obj|exc|const|ref|py:\w+):`~?([^`]+)`", r"`\1`", text)
    return re.sub(r"``([^`]+)``", r"`\1`", text)


def _split_sections(doc: str) -> list[tuple[str, list[str]]]:
    """``[(section title or '', lines)]`` of a cleaned numpydoc docstring."""
    lines = doc.splitlines()
    out: list[tuple[str, list[str]]] = [("", [])]
    i = 0
    while i < len(lines):
        line = lines[i]
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and re.fullmatch(r"-{3,}", nxt.strip()) and not line.startswith(" "):
            out.append((line.strip(), []))
            i += 2
            continue
        out[-1][1].append(line)
        i += 1
    return out


def _render_text(lines: list[str]) -> list[str]:
    """Free text: ``::`` literal blocks and ``>>>`` doctest blocks as fenced code."""
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith(">>>"):
            block = []
            while i < len(lines) and lines[i].strip():
                block.append(lines[i].strip() if lines[i].lstrip().startswith(("...", ">>>")) else lines[i].strip())
                i += 1
            out += ["```python", *block, "```"]
            continue
        if line.rstrip().endswith("::"):
            head = line.rstrip()[:-1]
            head = head[:-1] if head.endswith(" :") else head
            if head.strip():
                out.append(_inline(head.rstrip()[:-1] + ":" if head.rstrip().endswith(":") else head))
            i += 1
            block = []
            while i < len(lines) and (not lines[i].strip() or lines[i].startswith((" ", "\t"))):
                block.append(lines[i])
                i += 1
            while block and not block[-1].strip():
                block.pop()
            while block and not block[0].strip():
                block.pop(0)
            ind = min((len(b) - len(b.lstrip()) for b in block if b.strip()), default=0)
            out += ["", "```", *[b[ind:] for b in block], "```", ""]
            continue
        out.append(_inline(line.strip()) if line.strip() else "")
        i += 1
    return out


def _render_list(lines: list[str]) -> list[str]:
    """A numpydoc list section: ``- **name** : type`` with its description below."""
    out: list[str] = []
    item: list[str] | None = None

    def flush():
        if item is not None:
            head, body = item[0], item[1:]
            name, _, typ = head.partition(" : ")
            text = " ".join(b.strip() for b in body if b.strip())
            entry = f"- **{_inline(name.strip())}**" + (f" ({_inline(typ.strip())})" if typ.strip() else "")
            out.append(entry + (f": {_inline(text)}" if text else ""))

    for line in lines:
        if line.strip() and not line.startswith((" ", "\t")):
            flush()
            item = [line.strip()]
        elif item is not None:
            item.append(line)
    flush()
    return out


def render_docstring(doc: str | None) -> list[str]:
    """A numpydoc docstring as markdown lines (empty docstring: a visible marker)."""
    if not doc or not doc.strip():
        return ["*(no docstring)*"]
    out: list[str] = []
    for title, lines in _split_sections(inspect.cleandoc(doc)):
        if title:
            out += ["", f"**{title}**", ""]
            out += _render_list(lines) if title in _LIST_SECTIONS else _render_text(lines)
        else:
            out += _render_text(lines)
    text = "\n".join(out)
    return re.sub(r"\n{3,}", "\n\n", text).strip("\n").splitlines()


def _doc_comments(mod) -> dict[str, str]:
    """``#:`` doc comments of module-level names (on the line before or at the end of the line)."""
    try:
        src = inspect.getsource(mod)
    except (OSError, TypeError):
        return {}
    out: dict[str, str] = {}
    lines = src.splitlines()
    for i, line in enumerate(lines):
        m = re.match(r"^([A-Za-z_]\w*)\s*(?::[^=]+)?=", line)
        if not m:
            continue
        name = m.group(1)
        tail = re.search(r"#:\s*(.*)$", line)
        if tail:
            out[name] = tail.group(1)
            continue
        j, parts = i - 1, []
        while j >= 0 and lines[j].startswith("#:"):
            parts.insert(0, lines[j][2:].strip())
            j -= 1
        if parts:
            out[name] = " ".join(parts)
    return out


def _class_members(cls) -> Iterator[tuple[str, Any, str]]:
    """Public methods and properties defined in the class body: ``(name, object, kind)``."""
    for name, raw in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(raw, property):
            yield name, raw, "property"
        elif isinstance(raw, (classmethod, staticmethod)):
            yield name, raw.__func__, "classmethod" if isinstance(raw, classmethod) else "staticmethod"
        elif inspect.isfunction(raw):
            yield name, raw, "method"


def undocumented() -> list[str]:
    """Public functions, classes, methods and properties without a docstring (qualified names)."""
    bad: list[str] = []
    for modname in public_modules():
        mod = importlib.import_module(modname)
        for name in module_all(mod):
            obj = getattr(mod, name, None)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)) or not _defined_in(obj, modname):
                continue
            if not (obj.__doc__ or "").strip() or (inspect.isclass(obj) and dataclasses.is_dataclass(obj)
                                                   and obj.__doc__.startswith(f"{obj.__name__}(")):
                bad.append(f"{modname}.{name}")
            if inspect.isclass(obj):
                for mname, m, _ in _class_members(obj):
                    if not (getattr(m, "__doc__", None) or "").strip():
                        bad.append(f"{modname}.{name}.{mname}")
    return bad


def _value(obj) -> str:
    # object reprs carry memory addresses, which would change the page on every run
    r = re.sub(r" at 0x[0-9a-f]+", "", repr(obj))
    # and paths carry the checkout's location: shown relative to the repository
    r = r.replace(str(Path(__file__).resolve().parents[1]) + "/", "")
    return r if len(r) <= 100 else r[:97] + "..."


def render_module(modname: str) -> list[str]:
    """The markdown section of one module."""
    mod = importlib.import_module(modname)
    out = [f"## {modname}", ""]
    doc = inspect.getdoc(mod)
    if doc:
        summary = doc.split("\n\n")[0]
        out += render_docstring(summary) + [""]
    comments = _doc_comments(mod)
    names = module_all(mod)
    if not names:
        return out + ["*(no public names)*", ""]
    for name in names:
        try:
            obj = getattr(mod, name)
        except AttributeError:
            out += [f"### {modname}.{name}", "", "*(listed in `__all__` but not importable)*", ""]
            continue
        qual = f"{modname}.{name}"
        if callable(obj) and not inspect.isclass(obj) and inspect.isfunction(inspect.unwrap(obj)):
            obj = inspect.unwrap(obj)   # e.g. functools.lru_cache: document the wrapped function
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and not _defined_in(obj, modname):
            home = f"{obj.__module__}.{obj.__name__}"
            out += [f"### {qual}", "", f"Re-exported: see [`{home}`](#{_anchor(home)}).", ""]
            continue
        if inspect.isclass(obj):
            kind = "exception" if issubclass(obj, BaseException) else "class"
            out += [f"### {qual}", "", f"*{kind}*", "", "```python", _signature(name, obj), "```", ""]
            out += render_docstring(obj.__doc__) + [""]
            for mname, m, mkind in _class_members(obj):
                out += [f"#### {qual}.{mname}", ""]
                if mkind == "property":
                    out += ["*property*", ""]
                else:
                    out += ["```python", _signature(mname, m), "```", ""]
                    if mkind != "method":
                        out += [f"*{mkind}*", ""]
                out += render_docstring(m.__doc__) + [""]
        elif callable(obj) and (inspect.isfunction(obj) or inspect.isbuiltin(obj)):
            out += [f"### {qual}", "", "```python", _signature(name, obj), "```", ""]
            out += render_docstring(obj.__doc__) + [""]
        elif inspect.ismodule(obj):
            out += [f"### {qual}", "", f"Module: see [`{obj.__name__}`](#{_anchor(obj.__name__)}).", ""]
        else:
            out += [f"### {qual}", "", f"`{name} = {_value(obj)}`".replace("\n", " "), ""]
            if name in comments:
                out += [_inline(comments[name]), ""]
    return out


def _anchor(name: str) -> str:
    """GitHub's anchor of a heading ``name`` (lower case, dots removed)."""
    return re.sub(r"[^\w\- ]", "", name.lower()).replace(" ", "-")


def generate() -> str:
    """The whole ``docs/api.md`` as a string."""
    mods = public_modules()
    out = ["# API reference", "",
           "Generated from the docstrings by `docs/gen_api.py` (`make docs`); do not edit by hand. "
           "Every name of every public module's `__all__`, with its signature and docstring; classes "
           "with their public methods and properties. Units and equation references are in the "
           "docstrings; the theory is in [theory.md](theory.md).", "", "## Modules", ""]
    out += [f"- [`{m}`](#{_anchor(m)})" for m in mods] + [""]
    for m in mods:
        out += render_module(m)
    return "\n".join(out).rstrip("\n") + "\n"


def headings(text: str) -> list[str]:
    """The ``##``-``####`` heading names of an api.md text."""
    return _HEADING_RE.findall(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).with_name("api.md")))
    ap.add_argument("--check", action="store_true", help="only check that --out is not stale in names")
    args = ap.parse_args(argv)
    text = generate()
    out = Path(args.out)
    if args.check:
        have = set(headings(out.read_text())) if out.exists() else set()
        missing = [h for h in headings(text) if h not in have]
        if missing:
            print(f"{out} is stale: {len(missing)} headings missing, e.g. {missing[:5]}; run `make docs`",
                  file=sys.stderr)
            return 1
        print(f"{out}: up to date in names ({len(headings(text))} headings)")
        return 0
    from helisym.io import atomic_write_text

    atomic_write_text(out, text, overwrite=True)
    bad = undocumented()
    print(f"wrote {out}: {len(public_modules())} modules, {len(headings(text))} headings, "
          f"{len(text.encode()) / 1e3:.0f} kB; {len(bad)} public objects without a docstring")
    for b in bad:
        print(f"  no docstring: {b}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
