"""How much of the public API is annotated: the share of public functions and methods of
``counterbend.linear`` and ``counterbend.nonlinear`` whose every parameter and return value
carries a type annotation; and which of them (and of the public classes) have no docstring.

Counted from the source (no import): the module-level functions and the methods of the
module-level classes of every non-private module (no path component starting with "_";
the gallery ``nonlinear/examples/`` is scripts, not modules), whose names do not start with
"_".  ``self``/``cls`` need no annotation, nor does ``__init__`` a return.  Properties
count as methods.  Prints the percentage and, with ``--list``, what is missing.

    python validation/typing_coverage.py            # -> "annotated: 612 of 620 (98.7 %)"
    python validation/typing_coverage.py --list     # the functions still missing annotations

Docstrings are looked up on the imported objects (``inspect.getdoc``: a method that
overrides a documented one inherits its docstring, as ``help()`` shows it).

``tests/test_typing.py`` holds the package at >= 95 % (issue 20) and runs mypy.
"""
from __future__ import annotations

import argparse
import ast
import importlib
import inspect
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: the packages counted, as folders of the repository
PACKAGES = ("linear", "nonlinear")
#: folders under them that are not modules of the package
NOT_MODULES = ("examples", "__pycache__")


@dataclass(frozen=True)
class Callable_:
    """One public function or method: where, and which of its parts lack a type."""

    path: str
    line: int
    name: str
    missing: tuple[str, ...]

    @property
    def annotated(self) -> bool:
        return not self.missing


def modules(root: str = ROOT) -> Iterator[str]:
    """The non-private module files of the counted packages, relative to ``root``."""
    for package in PACKAGES:
        for folder, dirs, files in os.walk(os.path.join(root, package)):
            dirs[:] = sorted(d for d in dirs if d not in NOT_MODULES and not d.startswith(("_", ".")))
            for name in sorted(files):
                if name.endswith(".py") and (name == "__init__.py" or not name.startswith("_")):
                    yield os.path.relpath(os.path.join(folder, name), root)


def _missing(fn: ast.FunctionDef | ast.AsyncFunctionDef, method: bool) -> tuple[str, ...]:
    args = fn.args
    params = args.posonlyargs + args.args + args.kwonlyargs
    if method and params and not any(isinstance(d, ast.Name) and d.id == "staticmethod"
                                     for d in fn.decorator_list):
        params = params[1:]                       # self / cls
    out = [a.arg for a in params if a.annotation is None]
    out += [f"*{a.arg}" for a in (args.vararg,) if a is not None and a.annotation is None]
    out += [f"**{a.arg}" for a in (args.kwarg,) if a is not None and a.annotation is None]
    if fn.returns is None and fn.name != "__init__":
        out.append("return")
    return tuple(out)


def _public(name: str) -> bool:
    return not name.startswith("_")


def callables(root: str = ROOT) -> list[Callable_]:
    """Every public function and method of the counted modules."""
    found = []
    for rel in modules(root):
        with open(os.path.join(root, rel), encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), rel)
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _public(node.name):
                found.append(Callable_(rel, node.lineno, node.name, _missing(node, False)))
            elif isinstance(node, ast.ClassDef) and _public(node.name):
                for item in node.body:
                    if (isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef))
                            and (_public(item.name) or item.name == "__init__")):
                        found.append(Callable_(rel, item.lineno, f"{node.name}.{item.name}",
                                               _missing(item, True)))
    return found


def undocumented(root: str = ROOT) -> list[str]:
    """``"path:line name"`` of every public function, method and class of the counted
    modules (of the installed package) without a docstring."""
    out = []
    for rel in modules(root):
        name = "counterbend." + rel[:-3].replace(os.sep, ".").removesuffix(".__init__")
        module = importlib.import_module(name)
        with open(os.path.join(root, rel), encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), rel)
        for node in tree.body:
            if not isinstance(node, (ast.FunctionDef, ast.ClassDef)) or not _public(node.name):
                continue
            obj = getattr(module, node.name, None)
            if obj is not None and not inspect.getdoc(obj):
                out.append(f"{rel}:{node.lineno} {node.name}")
            if isinstance(node, ast.ClassDef) and obj is not None:
                for item in node.body:
                    if isinstance(item, ast.FunctionDef) and _public(item.name):
                        static = inspect.getattr_static(obj, item.name, None)
                        doc = (static.__doc__ if isinstance(static, property) else
                               inspect.getdoc(getattr(obj, item.name, None)))
                        if not doc:
                            out.append(f"{rel}:{item.lineno} {node.name}.{item.name}")
    return out


def coverage(root: str = ROOT) -> tuple[int, int]:
    """(fully annotated, total) public functions and methods."""
    items = callables(root)
    return sum(c.annotated for c in items), len(items)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--list", action="store_true", help="list what lacks annotations")
    parser.add_argument("--docstrings", action="store_true",
                        help="also list the public functions, methods and classes without "
                             "a docstring (imports the package)")
    parser.add_argument("--root", default=ROOT, help="the repository (default: this one)")
    args = parser.parse_args(argv)
    items = callables(args.root)
    done = sum(c.annotated for c in items)
    if args.list:
        for c in items:
            if not c.annotated:
                print(f"{c.path}:{c.line}: {c.name}: {', '.join(c.missing)}")
    print(f"annotated: {done} of {len(items)} ({100.0 * done / max(len(items), 1):.1f} %)")
    if args.docstrings:
        missing = undocumented(args.root)
        for line in missing:
            print(f"{line}: no docstring")
        print(f"without a docstring: {len(missing)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
