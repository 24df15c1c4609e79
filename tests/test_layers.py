"""The package's layering: module-level imports form no cycle, no module imports another
counterbend module inside a function (the dodge of a cycle), every module declares
__all__, and the package face exports only the user API."""
import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = {"counterbend.linear": ROOT / "linear", "counterbend.nonlinear": ROOT / "nonlinear"}
#: the command line imports its subcommands lazily so that `counterbend --help` and the
#: linear commands start without numba (start-up time, not a cycle)
LAZY_OK = {"counterbend.nonlinear.cli", "counterbend.nonlinear.fitting.cli",
           "counterbend.nonlinear.sweep.cli"}


def _modules():
    out = {}
    for pkg, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder).with_suffix("")
            if rel.parts[0] == "examples":        # the gallery: scripts, not package modules
                continue
            parts = [p for p in rel.parts if p != "__init__"]
            out[".".join([pkg, *parts])] = path
    return out


MODULES = _modules()


def _resolve(module, node):
    """Absolute names a (Import|ImportFrom) node brings in from counterbend."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.startswith("counterbend")]
    base = node.module or ""
    if node.level:
        pkg = module.split(".")
        if not MODULES[module].name == "__init__.py":
            pkg = pkg[:-1]
        pkg = pkg[:len(pkg) - node.level + 1]
        base = ".".join(pkg + ([base] if base else []))
    if not base.startswith("counterbend"):
        return []
    names = []
    for a in node.names:
        full = f"{base}.{a.name}"
        names.append(full if full in MODULES else base)
    return names


def _imports(module):
    tree = ast.parse(MODULES[module].read_text())
    top, inner = set(), []
    for node in tree.body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            top.update(_resolve(module, node))
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for sub in ast.walk(node):
                if isinstance(sub, (ast.Import, ast.ImportFrom)):
                    inner += _resolve(module, sub)
    return {m for m in top if m in MODULES and m != module}, inner


def test_no_import_inside_functions():
    for module in MODULES:
        if module in LAZY_OK:
            continue
        _, inner = _imports(module)
        assert not inner, f"{module} imports {inner} inside a function"


def test_module_imports_form_no_cycle():
    graph = {m: _imports(m)[0] for m in MODULES}
    # a package imports its submodules; a submodule importing its package's __init__
    # is how Python resolves it anyway: drop edges to a parent package
    for m, deps in graph.items():
        graph[m] = {d for d in deps if not m.startswith(d + ".")}
    state = {}

    def visit(m, path):
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                pytest.fail("import cycle: " + " -> ".join(path + [m, d]))
            if d not in state:
                visit(d, path + [m])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])


def test_every_module_declares_all():
    for module, path in MODULES.items():
        if path.name == "__main__.py":
            continue
        tree = ast.parse(path.read_text())
        names = {t.id for n in tree.body if isinstance(n, (ast.Assign, ast.AugAssign))
                 for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
                 if isinstance(t, ast.Name)}
        has_import_all = any(isinstance(n, ast.ImportFrom) and any(a.name == "__all__"
                                                                    for a in n.names)
                             for n in tree.body)
        assert "__all__" in names or has_import_all, f"{module} has no __all__"


def test_package_face_is_the_user_api():
    import counterbend.nonlinear as nl
    internals = {"elastic_hessian", "resistance_matrix_dense", "period_map", "build_model",
                 "StiffIntegrator", "ChainBDF", "METHODS", "first_harmonic", "BundleModel",
                 "kernels"}
    assert not internals & set(nl.__all__)
    for name in nl.__all__:
        assert getattr(nl, name) is not None
    assert (ROOT / "nonlinear" / "py.typed").exists()


@pytest.mark.parametrize("pkg", sorted(PACKAGES))
def test_no_exported_name_is_also_a_submodule(pkg):
    """Importing a submodule binds it as the package's attribute of the same name, so an
    export named like a submodule (the function `restart` in a module `restart`) turns
    into the module once anything imports that submodule."""
    import importlib
    face = importlib.import_module(pkg)
    folder = PACKAGES[pkg]
    submodules = {p.stem for p in folder.glob("*.py")} | {
        p.parent.name for p in folder.glob("*/__init__.py")}
    clashes = sorted(set(face.__all__) & submodules)
    assert not clashes, f"{pkg} exports names that are also its submodules: {clashes}"


#: the simulator's core, bottom up: a module imports only from its own layer or below
#: (the model assembly once, its two executors above it, the scenes above them)
CORE_LAYERS = (
    ("counterbend.nonlinear._jit", "counterbend.nonlinear._ndf",
     "counterbend.nonlinear.parameters", "counterbend.nonlinear.units"),
    ("counterbend.nonlinear.terms",),
    ("counterbend.nonlinear._layout",),
    ("counterbend.nonlinear._assembly",),
    ("counterbend.nonlinear.model",),
    ("counterbend.nonlinear._executors",),
    ("counterbend.nonlinear.solvers", "counterbend.nonlinear.odesolvers"),
    ("counterbend.nonlinear.scenes", "counterbend.nonlinear.analysis"),
    ("counterbend.nonlinear.simulation",),
    ("counterbend.nonlinear._grouploop", "counterbend.nonlinear._lockstep"),
    ("counterbend.nonlinear.batch",),
)


def _layer(module):
    for i, names in enumerate(CORE_LAYERS):
        if any(module == n or module.startswith(n + ".") for n in names):
            return i
    return None


def test_core_layers_import_only_downwards():
    for module in MODULES:
        mine = _layer(module)
        if mine is None:
            continue
        for dep in _imports(module)[0]:
            theirs = _layer(dep)
            assert theirs is None or theirs <= mine, (
                f"{module} (layer {mine}) imports {dep} (layer {theirs})")
    # and the dead weight is gone: one model class, the assembly stated once
    gone = ("_chain_ndf", "newton", "kernels", "probe", "transverse")
    assert not [g for g in gone if (ROOT / "nonlinear" / f"{g}.py").exists()]


def test_one_model_class():
    """The free base is a base condition of the one Model: no parallel swimmer model,
    Newton operator or compiled twin anywhere in the package."""
    for path in (ROOT / "nonlinear").rglob("*.py"):
        text = path.read_text()
        for name in ("SwimmerModel", "FreeBaseNewton", "BandedNewton", "_swim_"):
            assert name not in text, f"{path.relative_to(ROOT)} names {name}"
