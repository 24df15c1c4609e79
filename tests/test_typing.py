"""The package is typed and documented (issues 20, 23): its public functions and methods
carry annotations and docstrings,
and mypy, configured in pyproject.toml, passes on counterbend.linear and
counterbend.nonlinear as installed (the folders linked under the import names)."""
import importlib.util
import os
import subprocess
import sys

import pytest

from counterbend.validation.typing_coverage import callables, coverage, undocumented

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: share of public functions and methods fully annotated, at least
TARGET = 0.95


def test_the_counter_sees_what_lacks_annotations(tmp_path):
    pkg = tmp_path / "nonlinear"
    pkg.mkdir()
    (pkg / "a.py").write_text("def f(x: int) -> int:\n    return x\n"
                              "def g(x, *, y: int = 0) -> None:\n    pass\n"
                              "def _private(x):\n    pass\n"
                              "class C:\n    def __init__(self, n: int):\n        pass\n"
                              "    def m(self):\n        pass\n"
                              "    @staticmethod\n    def s(v: float) -> float:\n        return v\n")
    (pkg / "_hidden.py").write_text("def h(x):\n    pass\n")
    found = {c.name: c.missing for c in callables(str(tmp_path))}
    assert found == {"f": (), "g": ("x",), "C.__init__": (), "C.m": ("return",), "C.s": ()}
    assert coverage(str(tmp_path)) == (3, 5)


def test_public_functions_and_methods_are_annotated():
    done, total = coverage(ROOT)
    missing = [f"{c.path}:{c.line} {c.name}" for c in callables(ROOT) if not c.annotated]
    assert done / total >= TARGET, (f"{done} of {total} annotated ({100 * done / total:.1f} %); "
                                    f"e.g. {missing[:10]}")


def test_every_public_function_method_and_class_has_a_docstring():
    """help() teaches each one (a method overriding a documented one inherits its text)."""
    assert undocumented(ROOT) == []


def _mypy_tree(tmp_path):
    """counterbend/{linear,nonlinear} linked to the repository's folders."""
    pkg = tmp_path / "counterbend"
    pkg.mkdir()
    for name in ("linear", "nonlinear"):
        os.symlink(os.path.join(ROOT, name), pkg / name)
    return tmp_path


@pytest.mark.slow     # a fresh clone's mypy run has no cache (~20 s of CPU); CI's slow step runs it
@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is not installed")
def test_mypy_passes_on_the_package(tmp_path):
    tree = _mypy_tree(tmp_path)
    cache = os.path.join(os.path.expanduser("~"), ".cache", "counterbend", "mypy",
                         ROOT.strip(os.sep).replace(os.sep, "_"))
    cmd = [sys.executable, "-m", "mypy", "--config-file", os.path.join(ROOT, "pyproject.toml"),
           "--cache-dir", cache, "-p", "counterbend.linear", "-p", "counterbend.nonlinear"]
    out = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, timeout=600)
    errors = [line for line in out.stdout.splitlines() if ": error:" in line]
    ran = out.returncode == 0 or (out.returncode == 1 and "Found" in out.stdout)
    assert ran, out.stdout[-2000:] + out.stderr[-2000:]         # mypy itself ran
    assert out.returncode == 0 and not errors, "\n".join(errors)
