"""Paper-figure generator (validation/paper_figures.py): files, images, captions, selection."""
import importlib.util
import pathlib
import re
import sys

import numpy as np
import pytest

_PATH = pathlib.Path(__file__).resolve().parents[1] / "validation" / "paper_figures.py"


def _load():
    try:
        from counterbend.validation import paper_figures
        return paper_figures
    except ImportError:                      # not installed as a package: load the file
        spec = importlib.util.spec_from_file_location("paper_figures", _PATH)
        mod = importlib.util.module_from_spec(spec)
        sys.modules["paper_figures"] = mod
        spec.loader.exec_module(mod)
        return mod


pf = _load()
ALL = ("fig2", "fig3", "fig4", "fig5", "fig6")
#: the per-figure checks: fig4 (made in 0.3 s) in the default run, the others in the slow step
EACH = [n if n == "fig4" else pytest.param(n, marks=pytest.mark.slow) for n in ALL]

# parameter statements each caption must make (regex, case-sensitive)
CAPTION_PARAMS = {
    "fig2": [r"Sp = 4\b", r"A = 0\.4362", r"mu = 0\b", r"mu = 100, gamma = 0\b", r"t1\.\.t5"],
    "fig3": [r"Sp = 4\b", r"gamma = 0\b", r"mu = 0\b", r"mu = 100\b", r"\[-0\.5, 0\.5\]"],
    "fig4": [r"A = 0\.4362", r"mu = 100\b", r"gamma = 0, 0\.25, 0\.5, 0\.75, 1\b",
             r"mu = 0\b", r"\(0, 5\]"],
    "fig5": [r"A = 0\.4362", r"mu in \[0, 100\]", r"gamma in \[0, 1\]", r"\d+ x \d+ grid",
             r"separatrix"],
    "fig6": [r"mu0 = 100\b", r"gamma = 0\b", r"mu = 100, gamma = 0\b", r"L\^2", r"L\^3",
             r"1e-4"],
}


@pytest.fixture(scope="module")
def quick_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs")
    paths = pf.make_figures(out, quick=True)
    return out, paths


@pytest.fixture(scope="module")
def figure(tmp_path_factory):
    """figure(name): the folder holding that quick figure, each made once (the default
    run checks one figure; the slow step all five)."""
    out = tmp_path_factory.mktemp("one_by_one")
    made = set()

    def make(name):
        if name not in made:
            pf.make_figures(out, which=[name], quick=True)
            made.add(name)
        return out
    return make


@pytest.mark.slow     # every figure at once (~10 s of CPU); the default run makes fig4
def test_all_files_written(quick_set):
    out, paths = quick_set
    expected = [out / f"{n}.{ext}" for n in ALL for ext in ("png", "txt")]
    assert [pathlib.Path(p) for p in paths] == expected
    for p in expected:
        assert p.is_file() and p.stat().st_size > 0, p
    assert sorted(f.name for f in out.iterdir()) == sorted(p.name for p in expected)


@pytest.mark.parametrize("name", EACH)
def test_png_valid_and_not_blank(figure, name):
    import matplotlib.image as mpimg
    out = figure(name)
    path = out / f"{name}.png"
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(path)
    h, w = img.shape[:2]
    assert img.ndim == 3 and img.shape[2] in (3, 4)
    assert 600 <= w <= 4000 and 400 <= h <= 3000, (w, h)
    rgb = img[..., :3].astype(float)
    assert rgb.std() > 0.05                       # not a blank canvas
    # drawn content: a fair share of non-white pixels, and colour (not only grey)
    nonwhite = (rgb < 0.95).any(axis=2).mean()
    assert nonwhite > 0.03, nonwhite
    chroma = (rgb.max(axis=2) - rgb.min(axis=2))
    assert (chroma > 0.2).mean() > 0.002          # coloured curves/maps are present


@pytest.mark.parametrize("name", EACH)
def test_caption_mentions_parameters(figure, name):
    out = figure(name)
    text = (out / f"{name}.txt").read_text(encoding="utf-8")
    assert text.startswith(f"Fig. {name[3:]}")
    for pattern in CAPTION_PARAMS[name]:
        assert re.search(pattern, text), (name, pattern, text)


def test_fig4_caption_numbers_match_theory(figure):
    """The extrema reported in the caption are the ones force_extrema finds."""
    from counterbend.linear import force_extrema
    out = figure("fig4")
    text = (out / "fig4.txt").read_text(encoding="utf-8")
    ex = force_extrema(100, 0)
    assert len(ex) == 1 and ex[0].kind == "min" and ex[0].upsilon_x < 0
    assert f"min at Sp={ex[0].Sp:.4f}" in text


def test_which_selects_only_that_figure(tmp_path):
    paths = pf.make_figures(tmp_path, which=["fig4"], quick=True)
    assert [p.name for p in paths] == ["fig4.png", "fig4.txt"]
    assert sorted(f.name for f in tmp_path.iterdir()) == ["fig4.png", "fig4.txt"]


def test_which_accepts_string_and_keeps_paper_order(tmp_path):
    paths = pf.make_figures(tmp_path / "sub", which=["fig4", "fig3"], quick=True)
    assert [p.name for p in paths] == ["fig3.png", "fig3.txt", "fig4.png", "fig4.txt"]
    paths = pf.make_figures(tmp_path / "one", which="fig3", quick=True)
    assert [p.name for p in paths] == ["fig3.png", "fig3.txt"]


def test_unknown_name_raises_with_allowed_names(tmp_path):
    with pytest.raises(ValueError) as err:
        pf.make_figures(tmp_path, which=["fig4", "fig9"])
    msg = str(err.value)
    assert "fig9" in msg
    for n in ALL:
        assert n in msg
    assert not any(tmp_path.iterdir())            # nothing written before validation


def test_figure_names_constant():
    assert tuple(pf.FIGURE_NAMES) == ALL


def test_pi_labels():
    assert [pf._pi_label(t) for t in np.linspace(0, np.pi, 5)] == ["0", "π/4", "π/2", "3π/4", "π"]


def test_import_is_cheap():
    """Importing the module must not import matplotlib (the CLI imports it eagerly)."""
    import subprocess
    code = ("import sys, importlib.util as u; s = u.spec_from_file_location('pf', %r); "
            "m = u.module_from_spec(s); s.loader.exec_module(m); "
            "print('matplotlib' in sys.modules)") % str(_PATH)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"


def test_main_cli(tmp_path, capsys):
    assert pf.main(["--out", str(tmp_path), "--quick", "--only", "fig3"]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(tmp_path / "fig3.png"), str(tmp_path / "fig3.txt")]


def test_cli_figures_command(tmp_path, capsys):
    from counterbend.nonlinear.cli import main

    assert main(["figures", "--out", str(tmp_path), "--only", "fig4", "--quick"]) == 0
    assert (tmp_path / "fig4.png").stat().st_size > 10_000
    assert "fig4.png" in capsys.readouterr().out
    assert main(["figures", "--out", str(tmp_path), "--only", "fig9"]) == 2
    assert "allowed: fig2" in capsys.readouterr().err

