"""The numpy lower bound in pyproject.toml covers what the code calls: no name numpy
added after that release is used by the package, the validation scripts or the tests
(they all run on every numpy pyproject allows)."""
import pathlib
import re
import tomllib

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: names numpy added to its namespace (and numpy.linalg) since 1.24, with the release
#: that added them (numpy 2.0-2.2 release notes)
ADDED = {
    **dict.fromkeys(["trapezoid", "concat", "permute_dims", "pow", "acos", "acosh", "asin",
                     "asinh", "atan", "atanh", "atan2", "bitwise_left_shift",
                     "bitwise_right_shift", "bitwise_invert", "isdtype", "astype",
                     "matrix_transpose", "vecdot", "unique_all", "unique_counts",
                     "unique_inverse", "unique_values", "bitwise_count", "long", "ulong",
                     "strings", "linalg.matrix_norm", "linalg.vector_norm", "linalg.vecdot",
                     "linalg.matrix_transpose", "linalg.svdvals", "linalg.outer",
                     "linalg.diagonal", "linalg.trace"], (2, 0)),
    **dict.fromkeys(["cumulative_sum", "cumulative_prod", "unstack"], (2, 1)),
    **dict.fromkeys(["matvec", "vecmat"], (2, 2)),
}


def numpy_floor():
    with open(ROOT / "pyproject.toml", "rb") as fh:
        deps = tomllib.load(fh)["project"]["dependencies"]
    spec, = [d for d in deps if re.match(r"numpy\b", d)]
    return tuple(int(x) for x in re.search(r">=\s*([\d.]+)", spec).group(1).split("."))[:2]


def _numpy_names(text):
    """(name or 'linalg.name', line) of every ``np.name``, ``numpy.name``, ``np.linalg.name``
    in a source text, whatever numpy is imported as (a scan of the text: parsing every
    module would take seconds)."""
    aliases = {"numpy"} | set(re.findall(r"^\s*import numpy as (\w+)", text, re.M))
    pattern = re.compile(rf"\b(?:{'|'.join(map(re.escape, aliases))})\.((?:linalg\.)?\w+)")
    for m in pattern.finditer(text):
        if "#" not in text[text.rfind("\n", 0, m.start()) + 1:m.start()]:   # not a comment
            yield m.group(1), text.count("\n", 0, m.start()) + 1


def test_no_numpy_name_newer_than_the_floor_is_called():
    floor = numpy_floor()
    late = []
    for folder in ("linear", "nonlinear", "validation", "tests"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for name, line in _numpy_names(path.read_text()):
                if ADDED.get(name, (0, 0)) > floor:
                    late.append(f"{path.relative_to(ROOT)}:{line}: numpy.{name} needs numpy >= "
                                f"{'.'.join(map(str, ADDED[name]))}")
    assert not late, (f"pyproject allows numpy >= {'.'.join(map(str, floor))}; raise it or "
                      "use a name older numpy has (e.g. scipy.integrate.trapezoid):\n"
                      + "\n".join(late))


def test_the_scan_sees_numpy_names_however_numpy_is_imported():
    text = ("import numpy as xp\nimport numpy\nxp.trapezoid(1)\nnumpy.linalg.vecdot(1)\n"
            "x = 1  # np.concat in a comment\n")
    assert set(_numpy_names(text)) == {("linalg.vecdot", 4), ("trapezoid", 3)}
