"""Sphinx configuration of the craneopt documentation (``bash scripts/docs.sh`` builds it)."""

from __future__ import annotations

import ast
import os
import re
import sys
from pathlib import Path
from typing import Any

import craneopt

sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))

ROOT = Path(__file__).resolve().parents[1]

project = "craneopt"
author = "the craneopt authors"
copyright = "the craneopt authors, MIT OR Apache-2.0"
release = craneopt.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.doctest",
    "sphinx_gallery.gen_gallery",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "img/README*", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5",
                    "sg_execution_times.rst"]
root_doc = "index"

# Internal references must resolve: -W turns an unresolved one into an error. Names of
# other libraries (numpy, matplotlib, typing) are not linked (no intersphinx: the build
# runs offline), so they are exempt.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(np|numpy|numpy\.typing|npt|matplotlib|mpl|typing|collections|pathlib|os|argparse|threading|concurrent)(\..*)?"),
    (r"py:.*", r"(NDArray|ArrayLike|FloatArray|IntArray|Figure|Axes|Artist|FuncAnimation|Path|PathLike|"
               r"Any|Callable|Iterable|Iterator|Sequence|Mapping|Protocol|ClassVar|Literal|Self|"
               r"float64|int64|optional|callable|array_like|ndarray)"),
    (r"py:.*", r"(float|int|str|bool|None|tuple|list|dict|object|type|bytes|complex|"
               r"Exception|LookupError|ValueError|TypeError|RuntimeError)"),
    # Docstring problems (to fix in the docstrings): an ambiguous short name.
    (r"py:meth", r"window"),
]

# Docstrings write `name` for code (Rust and Google style): show it as code.
default_role = "code"

# -- autodoc / napoleon ------------------------------------------------------------------
autodoc_default_options = {"members": True, "undoc-members": True}
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
napoleon_google_docstring = True
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True

# -- MyST ---------------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

# -- sphinx-gallery -------------------------------------------------------------------------
os.environ.setdefault("MPLBACKEND", "Agg")
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",  # every plot_*.py is executed at build time
    "download_all_examples": False,
    "abort_on_example_error": True,
    "remove_config_comments": True,
    "min_reported_time": 1,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
    "reset_modules": ("matplotlib",),
    # "Examples using ..." under the API entries (the minigallery directives of api/*.rst).
    "backreferences_dir": "gen_modules/backreferences",
    "doc_module": ("craneopt",),
    "image_scrapers": ("figure_scraper.unmanaged_figure_scraper", "matplotlib"),  # by name: cacheable
}

# -- HTML --------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"craneopt {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_static_path: list[str] = []
html_show_sourcelink = False

# -- doctest ------------------------------------------------------------------------------
doctest_global_setup = f"""
from pathlib import Path
import numpy as np
import craneopt
np.set_printoptions(precision=5, suppress=True)
DATA = Path({str(ROOT / "tests" / "data")!r})  # the reference runs of the source tree
"""


# -- the command line's help, generated from its parser -------------------------------------
def _write_cli_help(out: Path) -> None:
    import argparse

    from craneopt.cli import build_parser

    os.environ["COLUMNS"] = "90"  # argparse wraps to the terminal width: fix it
    out.mkdir(exist_ok=True)
    parser = build_parser()
    (out / "craneopt.txt").write_text(parser.format_help())

    def subcommands(p: argparse.ArgumentParser, prefix: str) -> None:
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    (out / f"{prefix}_{name}.txt").write_text(sub.format_help())
                    subcommands(sub, f"{prefix}_{name}")  # craneopt_study_integrators.txt

    subcommands(parser, "craneopt")


_write_cli_help(Path(__file__).resolve().parent / "_generated")


# -- signatures and types from the stubs -----------------------------------------------------
# The compiled module carries docstrings and bare text signatures; the annotated signatures
# live in python/craneopt/_core.pyi (checked against the extension by stubtest). Parse the
# stub once and give autodoc its signatures, so the reference shows the stub's types.
def _stub_signatures(path: Path) -> dict[str, tuple[str, str | None]]:
    tree = ast.parse(path.read_text())
    out: dict[str, tuple[str, str | None]] = {}

    def sig(fn: ast.FunctionDef, drop_first: bool) -> tuple[str, str | None]:
        args = fn.args
        if drop_first:
            args = ast.arguments(
                posonlyargs=args.posonlyargs, args=args.args[1:], vararg=args.vararg,
                kwonlyargs=args.kwonlyargs, kw_defaults=args.kw_defaults, kwarg=args.kwarg,
                defaults=args.defaults,
            )
        ret = ast.unparse(fn.returns) if fn.returns is not None else None
        return f"({ast.unparse(args)})", ret

    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}

    def members(node: ast.ClassDef) -> list[ast.stmt]:
        # A class's own members after those of its bases in the stub (stub-only private
        # bases that hold members several classes share), so its own ones win.
        inherited = [m for b in node.bases if isinstance(b, ast.Name) and b.id in classes
                     for m in members(classes[b.id])]
        return inherited + node.body

    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = sig(node, False)
        elif isinstance(node, ast.ClassDef):
            for item in members(node):
                if isinstance(item, ast.FunctionDef):
                    is_prop = any(isinstance(d, ast.Name) and d.id == "property" for d in item.decorator_list)
                    if item.name == "__new__":
                        out[node.name] = (sig(item, True)[0], None)
                    elif is_prop:
                        out[f"{node.name}.{item.name}"] = ("", ast.unparse(item.returns) if item.returns else None)
                    elif not any(isinstance(d, ast.Attribute) for d in item.decorator_list):  # not setters
                        out[f"{node.name}.{item.name}"] = sig(item, True)
                elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                    out[f"{node.name}.{item.target.id}"] = ("", ast.unparse(item.annotation))
    return out


STUB = _stub_signatures(ROOT / "python" / "craneopt" / "_core.pyi")


def _stub_key(name: str, obj: Any) -> str | None:
    parts = name.split(".")
    mod = getattr(obj, "__module__", None) or ""
    if parts[0] != "craneopt":
        return None
    key = ".".join(p for p in parts[1:] if p != "_core")
    top = key.split(".")[0]
    core_obj = getattr(craneopt._core, top, None)
    if core_obj is None or (mod and not mod.startswith("craneopt._core") and top not in STUB):
        return None
    return key if key in STUB else None


# numpy.typing.ArrayLike as Sphinx prints it once evaluated (autodoc_type_aliases would
# avoid that but breaks on "ArrayLike | None"): print it by its name.
_ARRAY_LIKE = re.compile(r"[~\w.]*_Buffer \| .*?_NestedSequence\[complex \| bytes \| str\]")


def _short_aliases(signature: str | None, ret: str | None) -> tuple[str | None, str | None] | None:
    if signature is None and ret is None:
        return None
    return tuple(_ARRAY_LIKE.sub("ArrayLike", x) if x else x for x in (signature, ret))  # type: ignore[return-value]


def _process_signature(app: Any, what: str, name: str, obj: Any, options: Any,
                       signature: str | None, return_annotation: str | None) -> tuple[str | None, str | None] | None:
    key = _stub_key(name, obj)
    if key is None:
        return _short_aliases(signature, return_annotation)
    sig, ret = STUB[key]
    if what in ("attribute", "property", "data"):
        return None
    return sig, ret


_NUMPY_SECTIONS = {"Parameters", "Other Parameters", "Attributes", "Returns", "Yields", "Raises"}
_BARS = re.compile(r"(``.*?``|`[^`]*`)")
_ABS = re.compile(r"(?<![\\|\w])\|(?=[^\s|])([^|`]*?[^\s|\\])\|(?![\w|])")


_SPEC = re.compile(r"MODEL_SPEC §(\d)((?:\.\d+)?)")


def _escape_bars(line: str) -> str:
    # Plain-text absolute values (|h|, |dcost|) would be reST substitutions: escape the
    # bars outside code. "MODEL_SPEC §n" becomes a link to that section of the spec page.
    parts = _BARS.split(line)
    return "".join(
        p if i % 2 else _SPEC.sub(r":ref:`MODEL_SPEC §\1\2 <model-spec-\1>`", _ABS.sub(r"\\|\1\\|", p))
        for i, p in enumerate(parts)
    )


def _numpy_trailing_prose(lines: list[str]) -> list[str]:
    # A numpy-style section runs to the next header, so a closing paragraph after
    # "Parameters" would be read as one more parameter: give it a "Notes" header.
    out: list[str] = []
    section = None
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if nxt.strip() and set(nxt.strip()) == {"-"} and line.strip():
            section = line.strip()
        elif (section in _NUMPY_SECTIONS and line and not line[0].isspace()
              and i > 0 and not lines[i - 1].strip() and not nxt[:1].isspace()
              and len(line.split()) >= 3):
            out += ["Notes", "-----"]
            section = "Notes"
        out.append(line)
    return out


def _numpy_returns_prose(lines: list[str]) -> list[str]:
    # "Returns / -------" followed by a sentence (no type line): napoleon would show the
    # sentence as the return type. Make it the description of an entry without a type.
    out = list(lines)
    for i in range(len(lines) - 2):
        if lines[i].strip() == "Returns" and set(lines[i + 1].strip()) == {"-"}:
            first = lines[i + 2]
            if first and not first[0].isspace() and len(first.split()) >= 3 and ":" not in first.split()[0]:
                j = i + 2
                body = []
                while j < len(lines) and lines[j].strip() and not (
                        j + 1 < len(lines) and lines[j + 1].strip() and set(lines[j + 1].strip()) == {"-"}):
                    body.append(lines[j].strip())
                    j += 1
                out[i + 2:j] = [":", *[f"    {b}" for b in body]]  # an entry with no name, no type
                return out
    return out


def _google_raises_prose(lines: list[str]) -> list[str]:
    # "Raises:" followed by prose instead of "ExcType: description" entries.
    out = list(lines)
    for i, line in enumerate(lines):
        if line.strip() == "Raises:" and i + 1 < len(lines):
            body = lines[i + 1]
            if body[:1].isspace() and not re.match(r"\s+[\w.]+\s*:", body):
                j = i + 1
                while j < len(lines) and lines[j][:1].isspace():
                    out[j] = lines[j].strip()
                    j += 1
                out[i] = ".. rubric:: Raises"
                out.insert(i + 1, "")
                break
    return out


def _typ_of(name: str, obj: Any) -> str | None:
    key = _stub_key(name, obj)
    return STUB[key][1] if key is not None else None


def _process_docstring(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    lines[:] = _google_raises_prose(_numpy_returns_prose(_numpy_trailing_prose([_escape_bars(x) for x in lines])))
    if what in ("attribute", "property", "data"):
        # Attribute docstrings here are prose (napoleon would read "words: more" on the
        # first line as "type: description", and it is skipped for them, see setup());
        # a compiled property has no annotation, so its type comes from the stub.
        typ = _typ_of(name, obj)
        if typ:
            lines += ["", f":type: {typ}"]


# Cross-references written in docstrings as the object's home module path
# (craneopt.estimation.process_noise) or as a short name (RHC_DEFAULTS) resolve to the
# documented object when exactly one documented object is that Python object / has that
# name; anything else stays unresolved (and fails the build).
def _lookup(path: str) -> Any:
    import importlib

    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for p in parts[i:]:
            obj = getattr(obj, p)
        return obj
    raise LookupError(path)


def _missing_reference(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    domain = env.get_domain("py")
    objects = domain.objects
    if "." in target:
        try:
            wanted = _lookup(target)
        except Exception:
            return None
        hits = []
        for full in objects:
            if full.rsplit(".", 1)[-1] != target.rsplit(".", 1)[-1]:
                continue
            try:
                if _lookup(full) is wanted:
                    hits.append(full)
            except Exception:
                pass
    else:
        hits = [full for full in objects if full.rsplit(".", 1)[-1] == target and full.startswith("craneopt.")]
    by_object: dict[int, str] = {}
    for h in sorted(hits, key=len):  # an object documented under two names: the public one
        try:
            by_object.setdefault(id(_lookup(h)), h)
        except Exception:
            by_object.setdefault(id(h), h)
    hits = list(by_object.values())
    if len(hits) != 1:
        return None
    from sphinx.util.nodes import make_refnode

    entry = objects[hits[0]]
    return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, hits[0])


# -- every public name is documented --------------------------------------------------------
def _check_public_names(app: Any, exception: Exception | None) -> None:
    # Every name of craneopt.__all__, and of each submodule's __all__ (as craneopt.X or
    # craneopt.module.X), must be in the reference.
    if exception is not None or app.builder.name not in ("html", "dirhtml"):
        return
    import importlib
    import pkgutil

    from sphinx.util import logging

    objects = app.env.get_domain("py").objects
    missing = [f"craneopt.{n}" for n in craneopt.__all__ if f"craneopt.{n}" not in objects]
    for info in pkgutil.iter_modules(craneopt.__path__):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"craneopt.{info.name}")
        for n in getattr(mod, "__all__", []):
            if f"craneopt.{n}" not in objects and f"craneopt.{info.name}.{n}" not in objects:
                missing.append(f"craneopt.{info.name}.{n}")
    if missing:
        logging.getLogger(__name__).warning(
            "public names missing from the API reference: %s", ", ".join(missing)
        )


def _napoleon_not_for_attributes(app: Any) -> None:
    from sphinx.ext import napoleon

    def wrapped(app: Any, what: Any, *args: Any) -> None:
        if what not in ("attribute", "property", "data"):
            napoleon._process_docstring(app, what, *args)

    listeners = app.events.listeners["autodoc-process-docstring"]
    for i, lst in enumerate(listeners):
        if lst.handler is napoleon._process_docstring:
            listeners[i] = lst._replace(handler=wrapped)


def setup(app: Any) -> dict[str, Any]:
    _napoleon_not_for_attributes(app)
    app.connect("autodoc-process-signature", _process_signature)
    app.connect("autodoc-process-docstring", _process_docstring, priority=400)  # before napoleon
    app.connect("missing-reference", _missing_reference)
    app.connect("build-finished", _check_public_names)
    return {"parallel_read_safe": True}
