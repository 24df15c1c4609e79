"""Results files of the validation scripts: Markdown (plus a JSON twin) stamped with the
command that wrote them, the machine and the date.

A script that measures a table offers ``--write [FILE]`` (:func:`add_write_option`; without
FILE: ``validation/results/<script>.md``) and ends with :func:`write_results`. The Markdown
is what the guides link to; the JSON twin (same name, ``.json``) holds the same numbers for
programs (``tests/test_docs.py`` checks the README's headline figures against it).
"""
import datetime
import json
import os
import platform
import shlex
import subprocess
import sys

__all__ = ["RESULTS_DIR", "add_write_option", "command_line", "machine", "results_path",
           "write_results"]

HERE = os.path.dirname(os.path.abspath(__file__))
#: where ``--write`` without a file name puts a script's results
RESULTS_DIR = os.path.join(HERE, "results")


def _cpu_model():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git(*args):
    try:
        return subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def machine():
    """The machine, the software versions, the commit and the date, as a dict."""
    import numba
    import numpy
    import scipy
    try:
        from importlib.metadata import version
        cb = version("counterbend")
    except Exception:                     # not installed: run from a source tree
        cb = "unknown"
    commit = _git("rev-parse", "HEAD") or None
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no")) if commit else None
    return dict(date=datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
                host=platform.node(), platform=platform.platform(), cpu=_cpu_model(),
                cpu_count=os.cpu_count(), load_average_start=list(os.getloadavg()),
                python=sys.version.split()[0], numpy=numpy.__version__, scipy=scipy.__version__,
                numba=numba.__version__, counterbend=cb, git_commit=commit, git_dirty=dirty)


def command_line(script, argv=None):
    """``python validation/<script>.py ARGS``: the command a reader types to rerun it."""
    args = sys.argv[1:] if argv is None else list(argv)
    return " ".join(["python", f"validation/{os.path.basename(script)}", *map(shlex.quote, args)])


def results_path(name):
    """``validation/results/<name>.md``."""
    return os.path.join(RESULTS_DIR, f"{name}.md")


def add_write_option(parser, name):
    """``--write [FILE]``: also write the results as Markdown (+ JSON) to FILE, by default
    ``validation/results/<name>.md``."""
    default = results_path(name)
    parser.add_argument("--write", nargs="?", const=default, default=None, metavar="FILE",
                        help=f"write the results as Markdown (and a .json twin) to FILE "
                             f"(default: validation/results/{name}.md)")


def stamp(info, command):
    """The results file's second paragraph: command, date, machine, versions."""
    commit = (info["git_commit"] or "unknown")[:10] + (" with local changes" if info["git_dirty"] else "")
    return (f"Written by `{command}` on {info['date'][:10]}.  \n"
            f"Machine: {info['cpu']}, {info['cpu_count']} cores ({info['platform']}); "
            f"Python {info['python']}, numpy {info['numpy']}, scipy {info['scipy']}, "
            f"numba {info['numba']}; counterbend {info['counterbend']} (git {commit}).")


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if hasattr(x, "tolist"):               # numpy scalars and arrays
        return _jsonable(x.tolist())
    if isinstance(x, float) and x != x:
        return None
    return x


def write_results(path, title, body, *, script, argv=None, settings=None, data=None,
                  info=None, command=None):
    """Write ``path`` (Markdown: title, stamp, settings, body) and its JSON twin.

    body : Markdown (tables, lines); settings : one paragraph saying what was run (the
    sizes, tolerances, repeats); data : the numbers behind the table (JSON-able), kept
    with the machine record in ``path`` with the suffix ``.json``. ``info`` and ``command``
    (default: this machine now, the script's command line) keep an earlier run's stamp
    when its JSON twin is rendered again. The files are written to a temporary name and
    renamed, so an interrupted run leaves the old ones whole. Returns the path written.
    """
    info = machine() if info is None else info
    command = command_line(script, argv) if command is None else command
    parts = [f"# {title}", stamp(info, command)]
    if settings:
        parts.append(settings.strip())
    parts.append(body.strip())
    os.makedirs(os.path.dirname(os.path.abspath(path)) or ".", exist_ok=True)
    twin = os.path.splitext(path)[0] + ".json"
    for target, text in ((path, "\n\n".join(parts) + "\n"),
                         (twin, json.dumps(_jsonable(dict(title=title, command=command, machine=info,
                                                          settings=settings, data=data)),
                                           indent=1) + "\n")):
        tmp = f"{target}.tmp{os.getpid()}"
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, target)
    print(f"written {path}")
    return path
