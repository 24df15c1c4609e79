"""The documents point at files that exist: README links, repo paths, LICENSE."""
import argparse
import contextlib
import glob
import importlib
import importlib.util
import inspect
import io
import os
import re
import shlex
import sys
import tomllib

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TOP_DIRS = ("linear", "nonlinear", "validation", "tests", ".ci")
DOCS = ("README.md", os.path.join("linear", "PHYSICS.md"))

_FENCE = re.compile(r"^```.*?^```", re.M | re.S)
_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_SPAN = re.compile(r"`([^`\n]+)`")
_PATH = re.compile(r"(?<![\w./~-])((?:%s)/[\w./*-]*)" % "|".join(re.escape(d) for d in TOP_DIRS))


def relative_links(text):
    """Targets of markdown links and images that are not URLs or pure anchors."""
    out = []
    for target in _LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("#"):
            continue
        out.append(target.split("#", 1)[0])
    return out


def repo_paths(text):
    """Repository paths (``linear/...``, ``validation/...py``) named in code spans and blocks."""
    blocks = _FENCE.findall(text)
    spans = _SPAN.findall(_FENCE.sub("", text))
    out = []
    for chunk in blocks + spans:
        out += [p.rstrip(".,;:") for p in _PATH.findall(chunk)]
    return out


def missing_targets(doc_path, root=ROOT):
    """Links (relative to the document) and repo paths (relative to root) that do not exist."""
    with open(doc_path, encoding="utf-8") as fh:
        text = fh.read()
    here = os.path.dirname(doc_path)
    missing = [t for t in relative_links(text) if not os.path.exists(os.path.join(here, t))]
    for p in repo_paths(text):
        full = os.path.join(root, p)
        found = glob.glob(full) if "*" in p else os.path.exists(full)
        if not found:
            missing.append(p)
    return missing


@pytest.mark.parametrize("doc", DOCS)
def test_document_points_only_at_existing_files(doc):
    assert missing_targets(os.path.join(ROOT, doc)) == []


def test_checker_finds_broken_links_and_paths(tmp_path):
    (tmp_path / "linear").mkdir()
    (tmp_path / "linear" / "PHYSICS.md").write_text("x")
    doc = tmp_path / "README.md"
    doc.write_text(
        "See [the note](linear/PHYSICS.md#model), [gone](linear/physics.md), "
        "![pic](validation/figures/none.png), [web](https://example.org/x.md), [top](#top).\n"
        "Run `python validation/missing.py`, read `nonlinear/nothing.py` and `linear/`.\n"
        "```sh\ncounterbend run tests/absent_*.py\n```\n")
    assert sorted(missing_targets(str(doc), root=str(tmp_path))) == sorted(
        ["linear/physics.md", "validation/figures/none.png", "validation/missing.py",
         "nonlinear/nothing.py", "tests/absent_*.py"])


def test_physics_note_is_the_one_cited():
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        text = fh.read()
    cited = re.findall(r"[\w/.-]*physics\.md", text, re.I)
    assert cited, "README cites no physics note"
    assert set(cited) == {"linear/PHYSICS.md"}


def test_license_matches_pyproject():
    path = os.path.join(ROOT, "LICENSE")
    assert os.path.isfile(path), "LICENSE missing"
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        project = tomllib.load(fh)["project"]
    declared = project["license"]
    if isinstance(declared, dict):
        declared = declared.get("text") or declared.get("file")
    assert declared == "MIT"
    assert text.splitlines()[0].strip() == "MIT License"
    assert re.search(r"^Copyright \(c\) 2026 the counterbend developers$", text, re.M)
    assert "WITHOUT WARRANTY OF ANY KIND" in text


# --- The README's commands: every one parses, the cheap ones run and print what it says ---
#
# A command is a line of a ```sh block or an inline code span starting with `counterbend` or
# `python` (spans may wrap). Conventions the README keeps so that its commands can be
# checked: `[...]` is optional (checked with its contents), `a|b` are alternatives (the first
# is checked), `...` stands for more options, and the placeholders below stand for values.

README = os.path.join(ROOT, "README.md")
_BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
_ANY_SPAN = re.compile(r"`([^`]+)`")
_SEPARATORS = {"|", "&&", "||", ";"}
_REDIRECTS = {">", ">>", "2>", "<"}
_PROGRAMS = ("counterbend", "python")
PLACEHOLDERS = {"DIR": "out_dir", "HZ": "30", "FX,FY": "0,1", "SP": "0.5", "R": "1e-6",
                "K": "5", "COMMAND": "run"}


def _readme():
    with open(README, encoding="utf-8") as fh:
        return fh.read()


def _segments(line):
    """The commands of one shell line: split at pipes and &&, redirections and a leading
    `VAR=value` or `time` dropped; only those that run counterbend or python."""
    try:
        tokens = shlex.split(line, comments=True)
    except ValueError:                  # prose in a span that is no shell line
        return []
    pieces, cur, skip = [], [], False
    for tok in tokens:
        if skip:
            skip = False
        elif tok in _SEPARATORS:
            pieces.append(cur)
            cur = []
        elif tok in _REDIRECTS:
            skip = True
        else:
            cur.append(tok)
    pieces.append(cur)
    out = []
    for seg in pieces:
        while seg and (re.match(r"^[A-Za-z_]\w*=", seg[0]) or seg[0] == "time" or seg[0].endswith(")")):
            seg = seg[1:]
        if seg and seg[0] in _PROGRAMS:
            out.append(seg)
    return out


def readme_commands(text):
    """[(argv, where)] for every command of the document; where is "block" or "prose"."""
    out = []
    for lang, body in _BLOCK.findall(text):
        if lang == "sh":
            out += [(argv, "block") for line in body.splitlines() for argv in _segments(line)]
    for span in _ANY_SPAN.findall(_BLOCK.sub("", text)):
        if "\n\n" in span:
            continue
        span = " ".join(span.split())
        if span.startswith(tuple(p + " " for p in _PROGRAMS)) or re.match(r"^[A-Z_]+=\S+ ", span) \
                or span in _PROGRAMS:
            out += [(argv, "prose") for argv in _segments(span)]
    return out


def _concrete(argv):
    """argv with the README's notation resolved: brackets dropped, first alternative,
    placeholders replaced, `...` removed."""
    out = []
    for tok in argv:
        tok = tok.strip("[]")
        if tok in ("", "...", "…"):
            continue
        if "|" in tok and "://" not in tok:
            tok = tok.split("|")[0]
        out.append(PLACEHOLDERS.get(tok, tok))
    return out


def _parse_error(parser, args):
    """None if `parser` accepts `args`, else argparse's message."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            parser.parse_args(args)
    except SystemExit as exc:
        if exc.code not in (0, None):     # --help and --version exit 0
            return err.getvalue().strip().splitlines()[-1]
    return None


def _options_of(parser, args):
    """The option strings valid after the subcommands named at the start of `args`."""
    for tok in args:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or tok not in subs[0].choices:
            break
        parser = subs[0].choices[tok]
    return {s for a in parser._actions for s in a.option_strings}


class _Parsed(Exception):
    pass


def _script_parse_error(module_name, args, monkeypatch):
    """None if the validation script's own argparse parser accepts `args` (its main() is
    stopped right after parsing), else the message; a script without argparse takes no
    options."""
    module = importlib.import_module(module_name)
    with open(module.__file__, encoding="utf-8") as fh:
        if "ArgumentParser" not in fh.read():
            return None if not args else f"{module_name} takes no options, got {args}"
    original = argparse.ArgumentParser.parse_args

    def parse_then_stop(self, *a, **k):
        original(self, *a, **k)
        raise _Parsed

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse_then_stop)
    monkeypatch.setattr(sys, "argv", [module.__file__, *args])
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            if inspect.signature(module.main).parameters:
                module.main(args)
            else:
                module.main()
    except _Parsed:
        return None
    except SystemExit as exc:
        if exc.code in (0, None):
            return None
        return err.getvalue().strip().splitlines()[-1]
    finally:
        monkeypatch.setattr(argparse.ArgumentParser, "parse_args", original)
    return f"{module_name}.main returned without parsing its arguments"


def command_problems(text, monkeypatch):
    """One line per README command that its parser refuses."""
    from counterbend.nonlinear.cli import build_parser
    parser = build_parser()
    problems = []
    for argv, where in readme_commands(text):
        shown = " ".join(argv)
        args = _concrete(argv)[1:]
        if argv[0] == "counterbend":
            msg = _parse_error(parser, args)
            if msg and where == "prose" and ("arguments are required" in msg or (
                    "expected one argument" in msg and args[-1].startswith("-"))):
                msg = None                # named in passing, without its file or value
            valid = _options_of(parser, args)
            unknown = [a for a in args if a.startswith("-") and a.split("=")[0] not in valid
                       and not re.match(r"^-\d", a)]
            if unknown:
                msg = f"unknown options {unknown}"
        elif args[:1] == ["-c"] or args[:2] in (["-m", "pip"], ["-m", "pytest"]):
            continue                      # snippets are run below; test paths checked above
        elif args[:1] == ["-m"]:
            if importlib.util.find_spec(args[1]) is None:
                msg = f"no module {args[1]}"
            elif args[1].startswith("counterbend.validation."):
                msg = _script_parse_error(args[1], args[2:], monkeypatch)
            else:
                msg = None
        elif args and re.match(r"^validation/\w+\.py$", args[0]):
            if not os.path.isfile(os.path.join(ROOT, args[0])):
                msg = f"no file {args[0]}"
            else:
                name = "counterbend.validation." + os.path.basename(args[0])[:-3]
                msg = _script_parse_error(name, args[1:], monkeypatch)
        else:
            msg = "not a command this test knows how to check"
        if msg:
            problems.append(f"{shown}: {msg}")
    return problems


def test_readme_commands_parse(monkeypatch):
    """Every command the README gives is accepted by the parser of what it runs."""
    cmds = readme_commands(_readme())
    names = {" ".join(a[:2]) for a, _ in cmds}
    assert len(cmds) > 80, "the README's commands were not found"
    for expected in ("counterbend run", "counterbend sweep", "counterbend fit", "counterbend export",
                     "counterbend plot", "counterbend animate", "counterbend validate",
                     "counterbend linear", "counterbend scenes", "counterbend repair",
                     "counterbend figures", "python validation/graded_grid.py"):
        assert expected in names, expected
    assert command_problems(_readme(), monkeypatch) == []


def test_command_checker_finds_broken_commands(monkeypatch):
    text = ("Run `counterbend run --no-such-flag` or `counterbend plot x.h5 --units\n"
            "furlongs` and `counterbend repair`.\n"
            "```sh\ncounterbend frobnicate\ncounterbend fit probe d.csv --position 0.5  # no --force\n"
            "counterbend scenes probe | sed 's/a/b/' > p.toml && counterbend run p.toml --grading x\n"
            "python validation/graded_grid.py --no-such-option\npython validation/none.py\n"
            "[ -d x ] || counterbend validate --quick [-o DIR]\n```\n")
    problems = command_problems(text, monkeypatch)
    flagged = [p.split(":")[0] for p in problems]
    assert flagged == ["counterbend frobnicate", "counterbend fit probe d.csv --position 0.5",
                       "counterbend run p.toml --grading x",
                       "python validation/graded_grid.py --no-such-option",
                       "python validation/none.py", "counterbend run --no-such-flag",
                       "counterbend plot x.h5 --units furlongs"], problems


def _block(text, lang, first):
    """The body of the one ```lang block whose first line starts with `first`."""
    found = [b for l, b in _BLOCK.findall(text) if l == lang and b.startswith(first)]
    assert len(found) == 1, f"{len(found)} {lang} blocks start with {first!r}"
    return found[0]


def _cli(*argv):
    from counterbend.nonlinear.cli import main
    return main(list(argv))


def _lines_in(expected_block, output):
    """The lines of a README output block that the command did not print."""
    printed = set(output.splitlines())
    return [line for line in expected_block.splitlines() if line not in printed]


def test_readme_python_snippets_run(tmp_path, monkeypatch):
    """The README's Python blocks run as a user pastes them, one session each, and the
    values their comments quote are what they return."""
    from counterbend.nonlinear import Actuation
    text = _readme()
    monkeypatch.chdir(tmp_path)
    linear = {}
    exec(_block(text, "python", "import numpy as np\nfrom counterbend.linear import"), linear)
    exec(_block(text, "python", "from counterbend.linear import swimming"), linear)
    session = {}
    exec(_block(text, "python", "from counterbend.nonlinear import BundleParameters, Actuation, "
                                "Relaxation"), session)
    assert session["res"].status == "complete" and os.path.isfile("run.h5")
    assert session["info"]["residual"] < 1e-6
    session["scene"] = Actuation(periods=1)
    exec(_block(text, "python", 'simulate(p, scene, grid="auto")'), session)
    ee = _block(text, "python", "res = simulate(p, Actuation(amplitude=0.4362, periods=5, "
                                'start="linear"), N=80, error_estimate=True)')
    exec(ee, session)
    res = session["res"]
    quoted = re.search(r"# (-?[\d.]+), ([\d.e-]+)\s+\(at N = 80 alone: (-?[\d.]+)\)", ee).groups()
    assert quoted == (f"{res.upsilon_x:.7f}", f"{res.estimated_error['upsilon_x']:.1e}",
                      f"{res.error_estimate.estimates['upsilon_x'].values[-1]:.7f}")
    status, order = re.search(r"# '(\w[\w-]*)', ([\d.]+)", ee).groups()
    assert (res.error_estimate.status, f"{res.error_estimate.estimates['upsilon_x'].order:.2f}") \
        == (status, order)
    batch = {}
    exec(_block(text, "python", "from counterbend.nonlinear import BundleParameters, Actuation, "
                                "find_periodic_batch"), batch)
    assert not batch["out"].failed and len(batch["out"].values("upsilon_x")) == 6
    body = {}
    exec(_block(text, "python", "from dataclasses import dataclass"), body)
    s, w = body["res"].s, 1e-3
    cantilever = -w * (1 - (1 - s) ** 3) / 6
    assert abs(body["res"].theta[-1] - cantilever).max() < 1e-2 * w / 6


def test_readme_swimmer_linear_numbers():
    """The linear swimmer's speeds quoted in the README come from the command beside them."""
    text = " ".join(_readme().split())
    code = re.search(r'`python -c "(import numpy as np; from counterbend\.linear import swimming;.*?)"`',
                     text).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(code, {})
    speeds = {tuple(line.split()[:2]): float(line.split()[2]) for line in out.getvalue().splitlines()}
    quoted = re.search(r"`U = ([\d.e-]+)` \(`μ = 0`\), `([\d.e-]+)` \(`μ = 100, γ = 0`\), "
                       r"`([\d.e-]+)` \(`μ = 100, γ = 1`\)", text).groups()
    assert quoted == tuple(f"{speeds[k]:.3e}" for k in (("0", "0"), ("100", "0"), ("100", "1")))


def test_readme_run_outputs_are_what_the_commands_print(tmp_path, monkeypatch, capsys):
    """`counterbend run` of the default, relaxation and sea-urchin scenes prints the lines the
    README shows; export, repair and restart of the relaxation do what it says."""
    text = _readme()
    monkeypatch.chdir(tmp_path)
    assert _cli("linear") == 0
    quoted = re.search(r"`(Upsilon_x = \S+  \(linear theory at amplitude A = 0\.4362 rad, "
                       r"scales as A\^2;) …\)`", text).group(1)
    assert quoted in capsys.readouterr().out
    assert _cli("run") == 0
    expected = _block(text, "text", "bundle: mu = 100, gamma = 0, Sp = 4, drag_ratio = 0.5")
    assert _lines_in(expected, capsys.readouterr().out) == []
    assert _cli("scenes", "relaxation", "--copy", ".") == 0
    assert _cli("run", "relaxation.toml", "-o", "relax.h5") == 0
    out = capsys.readouterr().out
    rate, lin, rel = re.search(r"shipped `relaxation` scene: `([\d.]+)` against `([\d.]+)`, "
                               r"−([\d.]+) %", text).groups()
    assert f"= {rate} (units" in out and f"lambda_1^4 = {lin};" in out and f"= -{rel} %" in out
    assert _cli("export", "relax.h5", "--vtk", "-o", "vtk/") == 0
    assert os.path.isfile(os.path.join("vtk", "relax.pvd"))
    assert _cli("repair", "relax.h5") == 0
    assert _cli("run", "--restart", "relax.h5") == 2            # complete: nothing to continue
    assert "already complete" in capsys.readouterr().err
    assert _cli("scenes", "sea_urchin", "--copy", ".") == 0
    assert _cli("run", "sea_urchin.toml", "--units", "um-s-pN") == 0
    expected = _block(text, "text", "complete: 201 frames to t = 31.4159 (units of 1/omega) = 0.1429 s")
    assert _lines_in(expected, capsys.readouterr().out) == []
    from counterbend.nonlinear.h5md import load
    tip = float(re.search(r"its tip moves ±([\d.]+) µm", text).group(1))
    y = load("sea_urchin.h5").to_dimensional("um-s-pN").positions[:, -1, 1]
    assert round(float(abs(y).max()), 1) == tip
    if importlib.util.find_spec("xarray") is not None:
        exec(_block(text, "python", 'd = res.to_dimensional("um-s-pN")'), {"res": load("sea_urchin.h5")})


def test_readme_error_and_warning_lines_are_what_the_commands_print(tmp_path, monkeypatch, capsys):
    """The one-line errors and the warning the README quotes, from the inputs it names."""
    text = _readme()
    monkeypatch.chdir(tmp_path)
    assert _cli("scenes", "actuation") == 0
    scene = capsys.readouterr().out
    cases = [("act.toml", re.sub(r"(?m)^periods = ", "period = ", scene), "counterbend: error: act.toml"),
             ("b.toml", re.sub(r"(?m)^rtol = \S+", "rtol = 2", scene), "counterbend: error: b.toml")]
    for name, content, first in cases:
        with open(name, "w", encoding="utf-8") as fh:
            fh.write(content)
        assert _cli("run", name, "-o", "x.h5") == 2
        assert capsys.readouterr().err.strip() == _block(text, "text", first).strip()
    command = re.search(r"`(counterbend scenes sea_urchin \| sed '([^']*)' > weak\.toml && "
                        r"counterbend run weak\.toml)`", " ".join(text.split()))
    old, new = re.fullmatch(r"s/\^(.*)/(.*)/", command.group(2)).groups()
    assert _cli("scenes", "sea_urchin") == 0
    weak = re.sub("(?m)^" + re.escape(old), new, capsys.readouterr().out)
    assert weak.count(new) == 1
    with open("weak.toml", "w", encoding="utf-8") as fh:
        fh.write(weak)
    assert _cli("run", "weak.toml", "-o", "weak.h5") == 0
    warning = _block(text, "text", "counterbend: warning: gamma").strip()
    assert warning in capsys.readouterr().err.splitlines()


def test_readme_sweep_file_loads():
    """The README's example sweep file is a valid sweep of the shape its comments say."""
    from counterbend.nonlinear.sweep import load_sweep_text
    spec = load_sweep_text(_block(_readme(), "toml", 'base = "actuation"'), "README.md")
    assert spec.shape == (2, 9, 2, 2, 100) and spec.route == "periodic" and spec.timeout == 600


def test_readme_test_command_is_what_ci_runs():
    """.ci/run runs the README's test command, then the tests behind the slow marker."""
    with open(os.path.join(ROOT, ".ci", "run"), encoding="utf-8") as fh:
        ci = [line for line in fh.read().splitlines() if line and not line.startswith("#")][-2:]
    assert _block(_readme(), "sh", "python -m pip install").strip() == ci[0]
    assert ci[1] == "python -m pytest -q -m slow"


def _slug(heading):
    """GitHub's anchor of a heading: lower case, punctuation but - and _ dropped, spaces to -."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_readme_anchors_name_headings():
    text = _readme()
    headings = {_slug(h) for h in re.findall(r"(?m)^#{1,6} (.+)$", _BLOCK.sub("", text))}
    anchors = re.findall(r"\]\(#([^)]+)\)", text)
    assert len(anchors) > 10
    assert [a for a in anchors if a not in headings] == []
    assert _slug("Error bars: `error_estimate=True`") == "error-bars-error_estimatetrue"
