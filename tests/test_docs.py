"""The documents guard behaviour, not prose: the README and the guides point only at files
and headings that exist, their commands parse through the real argparse parsers, the cheap
ones run, their Python snippets run as a user pastes them, and the numbers they quote are
what the software returns or what the results files under validation/results/ hold, each to
the precision printed (never a verbatim copy of a benchmark's output)."""
import argparse
import ast
import contextlib
import glob
import importlib
import importlib.util
import inspect
import io
import json
import os
import re
import shlex
import sys
import tomllib

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
README = os.path.join(ROOT, "README.md")
GUIDES = tuple(os.path.join(ROOT, d, "README.md") for d in ("nonlinear", "linear", "validation"))
DOCS = (README, *GUIDES, os.path.join(ROOT, "linear", "PHYSICS.md"))
DOC_IDS = [os.path.relpath(d, ROOT) for d in DOCS]
TOP_DIRS = ("linear", "nonlinear", "validation", "tests", ".ci")
README_MAX_BYTES = 20_000

_FENCE = re.compile(r"^```.*?^```", re.M | re.S)
_BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_SPAN = re.compile(r"`([^`\n]+)`")
_ANY_SPAN = re.compile(r"`([^`]+)`")
_PATH = re.compile(r"(?<![\w./~<-])((?:%s)/[\w./*<>-]*)" % "|".join(re.escape(d) for d in TOP_DIRS))


def _read(path):
    with open(path, encoding="utf-8") as fh:
        return fh.read()


# --- links, anchors, repository paths -------------------------------------------------

def slug(heading):
    """GitHub's anchor of a heading: lower case, punctuation but - and _ dropped, spaces to -."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors_of(path):
    text = _FENCE.sub("", _read(path))
    return {slug(h) for h in re.findall(r"(?m)^#{1,6} (.+)$", text)}


def link_targets(text):
    """(file part, anchor) of markdown links and images that are not URLs."""
    out = []
    for target in _LINK.findall(_FENCE.sub("", text)):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):
            continue
        file, _, anchor = target.partition("#")
        out.append((file, anchor))
    return out


def repo_paths(text):
    """Repository paths (``linear/...``, ``validation/...py``) in code spans and blocks,
    relative to the repository root; ``<name>`` stands for any file name."""
    blocks = _FENCE.findall(text)
    spans = _SPAN.findall(_FENCE.sub("", text))
    out = []
    for chunk in blocks + spans:
        out += [p.rstrip(".,;:") for p in _PATH.findall(chunk)]
    return out


def broken_references(doc_path, root=ROOT):
    """Links (relative to the document) to missing files or headings, and missing repo paths."""
    text = _read(doc_path)
    here = os.path.dirname(doc_path)
    missing = []
    for file, anchor in link_targets(text):
        target = os.path.normpath(os.path.join(here, file)) if file else doc_path
        if not os.path.exists(target):
            missing.append(file)
        elif anchor and (not target.endswith(".md") or anchor not in anchors_of(target)):
            missing.append(f"{file}#{anchor}")
    for p in repo_paths(text):
        pattern = re.sub(r"<[^>]*>", "*", p)
        full = os.path.join(root, pattern)
        if not (glob.glob(full) if "*" in pattern else os.path.exists(full)):
            missing.append(p)
    return missing


@pytest.mark.parametrize("doc", DOCS, ids=DOC_IDS)
def test_document_points_only_at_existing_files_and_headings(doc):
    assert broken_references(doc) == []


def test_checker_finds_broken_links_anchors_and_paths(tmp_path):
    (tmp_path / "linear").mkdir()
    (tmp_path / "linear" / "PHYSICS.md").write_text("# Model\n## The free tip\n")
    doc = tmp_path / "README.md"
    doc.write_text(
        "# Top\nSee [the note](linear/PHYSICS.md#the-free-tip), [bad](linear/PHYSICS.md#nope), "
        "[gone](linear/physics.md), ![pic](validation/figures/none.png), [web](https://example.org/x.md), "
        "[top](#top), [here](#nowhere).\n"
        "Run `python validation/missing.py`, read `nonlinear/nothing.py`, `linear/<any>.md` and `linear/`.\n"
        "```sh\ncounterbend run tests/absent_*.py\n```\n")
    assert sorted(broken_references(str(doc), root=str(tmp_path))) == sorted(
        ["linear/PHYSICS.md#nope", "linear/physics.md", "validation/figures/none.png", "#nowhere",
         "validation/missing.py", "nonlinear/nothing.py", "tests/absent_*.py"])


def test_slug_is_githubs():
    assert slug("Scene files and `counterbend run`") == "scene-files-and-counterbend-run"
    assert slug("The paper's figures") == "the-papers-figures"
    assert slug("Many problems in one call: batches") == "many-problems-in-one-call-batches"


def test_readme_is_short_and_cites_the_physics_note():
    text = _read(README)
    assert len(text.encode("utf-8")) <= README_MAX_BYTES
    cited = re.findall(r"[\w/.-]*physics\.md", text, re.I)
    assert cited and set(cited) == {"linear/PHYSICS.md"}
    assert not re.search(r"load average|at load \d", text, re.I)   # no lab notebook
    for guide in GUIDES:                                           # it points at every guide
        assert os.path.relpath(guide, ROOT) in text


def test_license_matches_pyproject():
    path = os.path.join(ROOT, "LICENSE")
    text = _read(path)
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        declared = tomllib.load(fh)["project"]["license"]
    if isinstance(declared, dict):
        declared = declared.get("text") or declared.get("file")
    assert declared == "MIT"
    assert text.splitlines()[0].strip() == "MIT License"
    assert re.search(r"^Copyright \(c\) 2026 the counterbend developers$", text, re.M)
    assert "WITHOUT WARRANTY OF ANY KIND" in text


def test_every_validation_script_is_described():
    described = _read(os.path.join(ROOT, "validation", "README.md"))
    scripts = [os.path.basename(p) for p in glob.glob(os.path.join(ROOT, "validation", "*.py"))
               if not os.path.basename(p).startswith("__")]
    assert [s for s in scripts if f"`{s}" not in described] == []


# --- commands: every one parses --------------------------------------------------------
#
# A command is a line of a ```sh block or an inline code span starting with `counterbend`,
# `python` or `pvpython` (spans may wrap). `[...]` is optional (checked with its contents),
# `a|b` are alternatives (the first is checked), `...` stands for more options, and the
# placeholders below stand for values.

_SEPARATORS = {"|", "&&", "||", ";"}
_REDIRECTS = {">", ">>", "2>", "<"}
_PROGRAMS = ("counterbend", "python", "pvpython")
PLACEHOLDERS = {"DIR": "out_dir", "HZ": "30", "FX,FY": "0,1", "SP": "0.5", "R": "1e-6",
                "K": "5", "COMMAND": "run", "NAME": "actuation", "PYTHON": sys.executable,
                "FILE": "out.md", "FILE.png": "out.png"}


def _segments(line):
    """The commands of one shell line: split at pipes and &&, redirections and a leading
    `VAR=value` or `time` dropped; only those that run one of the programs."""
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


def doc_commands(text):
    """[(argv, where)] for every command of a document; where is "block" or "prose"."""
    out = []
    for lang, body in _BLOCK.findall(text):
        if lang == "sh":
            out += [(argv, "block") for line in body.splitlines() for argv in _segments(line)]
    for span in _ANY_SPAN.findall(_BLOCK.sub("", text)):
        if "\n\n" in span:
            continue
        span = " ".join(span.split())
        if span.startswith(tuple(p + " " for p in _PROGRAMS)) or re.match(r"^[A-Z_]+=\S+ ", span) \
                or span == "counterbend":
            out += [(argv, "prose") for argv in _segments(span)]
    return out


def _concrete(argv):
    """argv with the notation resolved: brackets dropped, first alternative, placeholders
    replaced, `...` removed, `<name>` / NAME in a script path -> an existing script."""
    out = []
    for tok in argv:
        tok = tok.strip("[]")
        if tok in ("", "...", "…"):
            continue
        if "|" in tok and "://" not in tok:
            tok = tok.split("|")[0]
        tok = re.sub(r"examples/(?:<[^>]*>|NAME)\.py$", "examples/paper_fig2.py", tok)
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
    if "ArgumentParser" not in _read(module.__file__):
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


def _example_parse_error(path, args):
    """A gallery script parses at import (module-level argparse): its options are checked
    against the ones it declares (running it would run the example)."""
    full = os.path.join(ROOT, path)
    if not os.path.isfile(full):
        return f"no file {path}"
    declared = set(re.findall(r"add_argument\(\s*\"(-[-\w]+)\"", _read(full)))
    unknown = [a for a in args if a.startswith("-") and a.split("=")[0] not in declared]
    return f"unknown options {unknown}" if unknown else None


def command_problems(text, monkeypatch):
    """One line per command of the text that its parser refuses."""
    from counterbend.nonlinear.cli import build_parser
    parser = build_parser()
    problems = []
    for argv, where in doc_commands(text):
        shown = " ".join(argv)
        args = _concrete(argv)[1:]
        if argv[0] == "pvpython":
            scripts = [i for i, a in enumerate(args) if a.endswith(".py")]
            msg = (_example_parse_error(args[scripts[0]], args[scripts[0] + 1:]) if scripts
                   else "pvpython without a script")
        elif argv[0] == "counterbend":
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
            continue                      # snippets are run below, test paths checked above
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
        elif args and re.match(r"^nonlinear/examples/\w+\.py$", args[0]):
            msg = _example_parse_error(args[0], args[1:])
        else:
            msg = "not a command this test knows how to check"
        if msg:
            problems.append(f"{shown}: {msg}")
    return problems


@pytest.mark.parametrize("doc", DOCS[:4], ids=DOC_IDS[:4])
def test_document_commands_parse(doc, monkeypatch):
    """Every command a document gives is accepted by the parser of what it runs."""
    text = _read(doc)
    assert len(doc_commands(text)) >= 8, "the document's commands were not found"
    assert command_problems(text, monkeypatch) == []


def test_documents_cover_every_command():
    names = {" ".join(a[:2]) for doc in DOCS[:4] for a, _ in doc_commands(_read(doc))}
    for expected in ("counterbend run", "counterbend sweep", "counterbend fit", "counterbend export",
                     "counterbend plot", "counterbend animate", "counterbend validate",
                     "counterbend linear", "counterbend scenes", "counterbend repair",
                     "counterbend figures", "python validation/graded_grid.py", "pvpython --force-offscreen-rendering"):
        assert expected in names, expected


def test_command_checker_finds_broken_commands(monkeypatch):
    text = ("Run `counterbend run --no-such-flag` or `counterbend plot x.h5 --units\n"
            "furlongs` and `counterbend repair`.\n"
            "```sh\ncounterbend frobnicate\ncounterbend fit probe d.csv --position 0.5  # no --force\n"
            "counterbend scenes probe | sed 's/a/b/' > p.toml && counterbend run p.toml --grading x\n"
            "python validation/graded_grid.py --no-such-option\npython validation/none.py\n"
            "python nonlinear/examples/paper_fig2.py --slow\npvpython nonlinear/examples/gone.py\n"
            "[ -d x ] || counterbend validate --quick [-o DIR]\n```\n")
    problems = command_problems(text, monkeypatch)
    flagged = [p.split(":")[0] for p in problems]
    assert flagged == ["counterbend frobnicate", "counterbend fit probe d.csv --position 0.5",
                       "counterbend run p.toml --grading x",
                       "python validation/graded_grid.py --no-such-option",
                       "python validation/none.py", "python nonlinear/examples/paper_fig2.py --slow",
                       "pvpython nonlinear/examples/gone.py",
                       "counterbend run --no-such-flag", "counterbend plot x.h5 --units furlongs"], problems


def _block(text, lang, first):
    """The body of the one ```lang block whose first line starts with `first`."""
    found = [b for lng, b in _BLOCK.findall(text) if lng == lang and b.startswith(first)]
    assert len(found) == 1, f"{len(found)} {lang} blocks start with {first!r}"
    return found[0]


def _ci_steps():
    """The test commands .ci/run runs (its lines that start with python)."""
    lines = _read(os.path.join(ROOT, ".ci", "run")).splitlines()
    return [line.strip() for line in lines if line.strip().startswith("python ")]


def test_readme_test_commands_are_what_ci_runs():
    """The README's test block names exactly the steps of .ci/run; a step the README names
    beyond them selects a marker the project declares (the slow step)."""
    readme = [line.strip() for line in _block(_read(README), "sh", "python -m pip install").splitlines()
              if line.strip() and not line.strip().startswith("#")]
    ci = _ci_steps()
    assert ci and readme[0] == ci[0]
    assert [c for c in ci if c not in readme] == []
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as fh:
        markers = {m.split(":")[0] for m in tomllib.load(fh)["tool"]["pytest"]["ini_options"]["markers"]}
    for extra in (r for r in readme if r not in ci):
        marker = re.fullmatch(r"python -m pytest -q -m (\w+)", extra)
        assert marker and marker.group(1) in markers, extra


# --- numbers to the precision printed ----------------------------------------------------

_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def _unit_of_last_digit(token):
    """One unit of the last printed digit of a number as written."""
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    return 10.0 ** (int(exponent or 0) - decimals)


def same_to_printed_precision(written, value):
    """Is ``value`` the number ``written`` (a string) to within one unit of its last digit?"""
    return abs(float(written) - float(value)) <= _unit_of_last_digit(written) * (1 + 1e-9)


def _skeleton(line):
    return _NUMBER.sub("#", line)


def lines_not_printed(expected_block, output):
    """The lines of a document's output block that the command did not print: a line counts
    as printed when an output line reads the same with its numbers equal to the precision
    shown."""
    printed = {}
    for line in output.splitlines():
        printed.setdefault(_skeleton(line), []).append(_NUMBER.findall(line))
    missing = []
    for line in expected_block.splitlines():
        want = _NUMBER.findall(line)
        if not any(len(got) == len(want) and all(same_to_printed_precision(w, g) for w, g in zip(want, got))
                   for got in printed.get(_skeleton(line), [])):
            missing.append(line)
    return missing


def test_number_comparison_is_to_the_printed_digit():
    assert same_to_printed_precision("-0.509764", -0.5097643) and not same_to_printed_precision("-0.509764", -0.509766)
    assert same_to_printed_precision("3.3e-05", 3.27e-5) and not same_to_printed_precision("3.3e-05", 3.5e-5)
    assert lines_not_printed("Upsilon_x = -0.5098 (+3.1 %)\nabsent 1", "x\nUpsilon_x = -0.50976 (+3.11 %)") \
        == ["absent 1"]


_ANNOTATION = re.compile(r"^(?P<expr>\S[^#]*?)\s+# -> (?P<value>.+?)(?:\s{2,}.*)?$")


def _annotations(block):
    """(expression, written value) of the lines ``EXPR  # -> VALUE`` of a Python block."""
    return [(m["expr"], m["value"]) for m in map(_ANNOTATION.match, block.splitlines()) if m]


def check_annotation(expr, written, namespace):
    got = eval(expr, namespace)
    value = ast.literal_eval(written)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return same_to_printed_precision(written, got)
    if isinstance(value, tuple):
        tokens = _NUMBER.findall(written)
        got = np.ravel(np.asarray(got, float))
        return len(tokens) == got.size and all(same_to_printed_precision(t, g) for t, g in zip(tokens, got))
    return got == value


def _cli(*argv):
    from counterbend.nonlinear.cli import main
    return main(list(argv))


#: the cheap commands each guide's Python needs or whose output it shows, run before its
#: blocks (each must be a command the document gives)
SETUP = {
    "README.md": [],
    "nonlinear/README.md": [
        "counterbend scenes sea_urchin --copy .",
        "counterbend run sea_urchin.toml --units um-s-pN",
        "counterbend fit synthesize probe -o probe.csv --mu 30 --gamma 0.5 --force 0,10 --position 0.7 --noise 0.002 --seed 2",
        "counterbend run",
    ],
    "linear/README.md": ["counterbend linear"],
}


@pytest.mark.parametrize("name", sorted(SETUP))
def test_document_python_runs_and_returns_what_it_says(name, tmp_path, monkeypatch, capsys):
    """The document's cheap commands run (exit 0) and print its output blocks; then its
    Python blocks run in order, in one session, as a user pastes them ("# not run" blocks
    only compile), and every ``EXPR  # -> VALUE`` holds to the precision written."""
    text = _read(os.path.join(ROOT, name))
    flat = " ".join(text.split())
    monkeypatch.chdir(tmp_path)
    output = ""
    for command in SETUP[name]:
        assert command in flat, f"{name} no longer gives `{command}`"
        assert _cli(*shlex.split(command)[1:]) == 0, command
        output += capsys.readouterr().out
    for lang, body in _BLOCK.findall(text):
        if lang == "text" and not body.startswith("counterbend: error"):
            assert lines_not_printed(body, output) == [], f"{name}: output block not printed"
    session = {}
    checked = 0
    for lang, body in _BLOCK.findall(text):
        if lang != "python":
            continue
        code = compile(body, name, "exec")
        if body.startswith("# not run"):
            continue
        exec(code, session)
        for expr, written in _annotations(body):
            assert check_annotation(expr, written, session), f"{name}: {expr} is {eval(expr, session)!r}, not {written}"
            checked += 1
    assert name == "README.md" or checked >= 3


def test_documented_error_lines_are_what_the_commands_print(tmp_path, monkeypatch, capsys):
    """The one-line errors the simulator's guide quotes, from the inputs it names."""
    text = _read(GUIDES[0])
    monkeypatch.chdir(tmp_path)
    assert _cli("scenes", "actuation") == 0
    scene = capsys.readouterr().out
    cases = [("act.toml", re.sub(r"(?m)^periods = ", "period = ", scene)),
             ("b.toml", re.sub(r"(?m)^rtol = \S+", "rtol = 2", scene))]
    for name, content in cases:
        (tmp_path / name).write_text(content)
        assert _cli("run", name, "-o", "x.h5") == 2
        assert capsys.readouterr().err.strip() == _block(text, "text", f"counterbend: error: {name}").strip()


def test_guide_sweep_file_loads():
    """The guide's example sweep file is a valid sweep of the shape its comments say."""
    from counterbend.nonlinear.sweep import load_sweep_text
    spec = load_sweep_text(_block(_read(GUIDES[0]), "toml", 'base = "actuation"'), "README.md")
    assert spec.shape == (2, 9, 2, 2, 100) and spec.route == "periodic" and spec.timeout == 600


# --- the headline figures come from the results files -------------------------------------

RESULTS = os.path.join(ROOT, "validation", "results")


def _results(name):
    with open(os.path.join(RESULTS, f"{name}.json"), encoding="utf-8") as fh:
        twin = json.load(fh)
    return twin["data"]


def _bench_ms(d, N):
    return 1e3 * next(r["wall_s_per_beat"] for r in d if r["N"] == N and r["mu"] == 0 and "failed" not in r)


def _swimmer_worst(d):
    return max(abs(r["swimming_speed"]["ext"] / r["swimming_speed"]["ref"] - 1) for r in d["rows"])


#: results file -> (the measured values its README cell quotes, how close a rerun may drift
#: before the README must change: "digits" the printed precision, a factor for timings)
HEADLINES = {
    "accuracy_linear": (lambda d: [d["worst"]], 3.0),
    "graded_grid": (lambda d: [100 * d["summary"]["auto"]["err Υx"][0]], "digits"),
    "error_estimate": (lambda d: [max(r["continuum_ratio"] for r in d["rows"])], "digits"),
    "swimmer_reference": (lambda d: [_swimmer_worst(d)], 3.0),
    "fit_coverage_probe": (lambda d: [100 * d["coverage"]["mu"]], "digits"),
    "bench_nonlinear": (lambda d: [_bench_ms(d, 40), _bench_ms(d, 1000)], 2.0),
    "bench_compiled": (lambda d: [d["cold_start"]["CompiledBDF"][0]], 2.0),
    "bench_linear": (lambda d: [d["grid"]["median_s"]], 2.0),
    "bench_peers": (lambda d: [min(r["ratio_linear"] for r in d["pyelastica"]
                                   if r.get("matched")),
                               min(r["ratio_loop"] for r in d["pyelastica"]
                                   if r.get("matched"))], 2.0),
    "bench_call": (lambda d: [1e3 * d["a"][0]["default_cpu_s"], d["a"][0]["ratio"],
                              d["b"]["default"]["fixed_in_beats"]], 2.0),
}


def test_readme_headline_figures_are_the_results_files():
    section = _read(README).split("## Validation and speed", 1)[1].split("\n## ", 1)[0]
    cells = re.findall(r"\[([^\]]*\d[^\]]*)\]\(validation/results/(\w+)\.md\)", section)
    assert sorted(name for _, name in cells) == sorted(HEADLINES)
    for cell, name in cells:
        values, tolerance = HEADLINES[name][0](_results(name)), HEADLINES[name][1]
        written = _NUMBER.findall(cell)
        assert len(written) == len(values), (cell, values)
        for w, v in zip(written, values):
            if tolerance == "digits":
                assert same_to_printed_precision(w, v), f"{name}: README {w}, file {v}"
            else:
                assert 1 / tolerance <= float(w) / v <= tolerance, f"{name}: README {w}, file {v}"


def test_results_files_are_stamped_and_their_commands_parse(monkeypatch):
    """Every results file says which command wrote it, on what machine and when, has its JSON
    twin, and its command still parses (so rerunning it is one paste)."""
    files = sorted(glob.glob(os.path.join(RESULTS, "*.md")))
    assert len(files) >= 15
    for path in files:
        text = _read(path)
        command = re.search(r"^Written by `([^`]+)` on (\d{4}-\d\d-\d\d)\.", text, re.M)
        assert command, path
        assert re.search(r"^Machine: .+, \d+ cores", text, re.M), path
        with open(path[:-3] + ".json", encoding="utf-8") as fh:
            twin = json.load(fh)
        assert twin["command"] == command.group(1) and twin["machine"]["cpu"] and twin["machine"]["date"]
        assert command_problems(f"`{command.group(1)}`", monkeypatch) == [], path


def test_no_result_without_its_file():
    """Each results file the documents link to exists (the link check) and is linked from
    the validation guide, so none is orphaned."""
    guide = _read(GUIDES[2])
    for path in glob.glob(os.path.join(RESULTS, "*.md")):
        assert f"results/{os.path.basename(path)}" in guide, path


# --- the entry points' docstrings teach the call --------------------------------------------

def _entry_points():
    import counterbend.linear as lin
    import counterbend.nonlinear as nl
    from counterbend.nonlinear import scenefile, simulation
    return [nl.simulate, nl.find_periodic, nl.simulate_batch, nl.find_periodic_batch,
            nl.BundleParameters, nl.BundleParameters.from_dimensional, nl.Actuation,
            nl.Relaxation, nl.Probe, nl.TransverseDrive, nl.Swimmer, nl.Beating,
            nl.MotorParameters, nl.MotorParameters.from_dimensional, nl.load,
            nl.load_scene_file, scenefile.load_scene_text, nl.restart, simulation.run_scene,
            lin.actuation, lin.propulsive_force, lin.relaxation_eigenvalues, lin.relaxation_mode,
            lin.relaxation_rates, lin.relaxation_time, lin.swimming, lin.probe_shape, lin.hopf]


def test_entry_point_docstrings_have_parameters_returns_and_examples():
    """numpy style: what to pass (with units), what comes back, an example to paste."""
    for obj in _entry_points():
        doc = inspect.getdoc(obj) or ""
        name = getattr(obj, "__qualname__", obj)
        assert "Parameters\n----------" in doc or "Returns" in doc, name
        assert "Examples\n--------" in doc or obj.__name__ == "from_dimensional", name


def test_entry_point_examples_run(tmp_path, monkeypatch):
    """Each docstring's example gives what it shows (numbers rounded as printed there)."""
    import doctest
    import warnings
    monkeypatch.chdir(tmp_path)
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    finder = doctest.DocTestFinder(recurse=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for obj in _entry_points():
            for test in finder.find(obj, getattr(obj, "__qualname__", str(obj)), globs={}):
                runner.run(test, out=lambda text: None)
    assert runner.failures == 0 and runner.tries >= 20, runner.summarize(verbose=False)
