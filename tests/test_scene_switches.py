"""'A new scene is one file': outside ``nonlinear/scenes/`` (and ``nonlinear/fitting/``, whose
experiment kinds are not scenes) the code does not switch on which scene it runs.

The count is taken on the syntax tree, so no formatting hides a switch.  Counted, one each:

* a comparison (``==``, ``!=``, ``in``, ``not in``, ``is``, ``is not``) with an operand that
  is a scene kind's string, a literal tuple/list/set holding one, or a name bound (in the
  module or the enclosing function) to such a literal (``kind in DRIVEN``);
* a comparison with a scene class (``type(scene) is Probe``), and ``isinstance`` /
  ``issubclass`` with a scene class among its classes;
* each scene-kind key of a dict literal (a lookup table keyed by kind is a switch with
  one arm per key);
* each ``case "<kind>"`` of a ``match`` statement.
"""
from __future__ import annotations

import ast
import pathlib

from counterbend.nonlinear.scenes import scene_classes

ROOT = pathlib.Path(__file__).resolve().parents[1] / "nonlinear"
EXEMPT = ("scenes", "fitting")
#: the issue's bound (20: "at most 3")
MAX_SWITCHES = 3


def _kinds() -> set[str]:
    return set(scene_classes())


def _class_names() -> set[str]:
    return {cls.__name__ for cls in scene_classes().values()}


def _holds_kind(node: ast.AST, kinds: set[str]) -> bool:
    if isinstance(node, ast.Constant):
        return isinstance(node.value, str) and node.value in kinds
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return any(_holds_kind(e, kinds) for e in node.elts)
    if isinstance(node, ast.Dict):
        return any(k is not None and _holds_kind(k, kinds) for k in node.keys)
    return False


def _bound_literals(tree: ast.AST, kinds: set[str]) -> set[str]:
    """Names assigned (anywhere in the module) a literal that holds a scene kind."""
    out = set()
    for node in ast.walk(tree):
        targets, value = [], None
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets, value = [node.target], node.value
        if value is not None and _holds_kind(value, kinds):
            out.update(t.id for t in targets if isinstance(t, ast.Name))
    return out


def _names_class(node: ast.AST, classes: set[str]) -> bool:
    if isinstance(node, ast.Name):
        return node.id in classes
    if isinstance(node, ast.Attribute):
        return node.attr in classes
    if isinstance(node, ast.Tuple):
        return any(_names_class(e, classes) for e in node.elts)
    return False


def switches(source: str, kinds: set[str], classes: set[str]) -> list[tuple[int, str]]:
    """(line, what) of every scene switch in ``source`` (module docstring for the rules)."""
    tree = ast.parse(source)
    bound = _bound_literals(tree, kinds)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            for op in [node.left, *node.comparators]:
                if (_holds_kind(op, kinds) or (isinstance(op, ast.Name) and op.id in bound)
                        or _names_class(op, classes)):
                    found.append((node.lineno, "comparison"))
                    break
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id in ("isinstance", "issubclass") and len(node.args) == 2 \
                and _names_class(node.args[1], classes):
            found.append((node.lineno, node.func.id))
        elif isinstance(node, ast.Dict):
            found += [(node.lineno, "kind-keyed table")
                      for k in node.keys if k is not None and _holds_kind(k, kinds)]
        elif isinstance(node, ast.match_case) and isinstance(node.pattern, ast.MatchValue) \
                and _holds_kind(node.pattern.value, kinds):
            found.append((node.pattern.lineno, "match case"))
    return found


def _package_switches() -> list[str]:
    kinds, classes = _kinds(), _class_names()
    out = []
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT)
        if rel.parts[0] in EXEMPT:
            continue
        out += [f"nonlinear/{rel}:{line}: {what}"
                for line, what in switches(path.read_text(), kinds, classes)]
    return out


def test_scene_switches_outside_the_scenes_are_at_most_three():
    found = _package_switches()
    assert len(found) <= MAX_SWITCHES, ("scene-kind switches outside nonlinear/scenes/ "
                                        f"({len(found)} > {MAX_SWITCHES}):\n" + "\n".join(found))


def test_the_count_sees_every_form_of_switch():
    """The counter itself: each form in the rules is found, however it is written, and
    comparisons that do not name a scene are not."""
    kinds, classes = {"probe", "swimmer", "actuation"}, {"Probe", "Swimmer"}
    src = '''
DRIVEN = ("actuation", "transverse")
def f(scene, kind, res):
    if scene.kind == "probe": pass
    if getattr(scene, "kind", None) != (
            "swimmer"): pass
    if kind in ("actuation", "other"): pass
    if kind not in DRIVEN: pass
    if type(scene) is Probe: pass
    if isinstance(scene, (int, Swimmer)): pass
    what = {"actuation": 1, "swimmer": 2, "grid": 3}.get(kind)
    first = ["probe"]
    if kind in first: pass
    match kind:
        case "probe": pass
        case _: pass
    if kind == "grid" or res.dtype.kind in "SU" or f.kind != "zip": pass
'''
    lines = [line for line, _ in switches(src, kinds, classes)]
    assert len(lines) == 10, lines
    assert 17 not in lines                 # "grid", "SU", "zip" are not scene kinds
