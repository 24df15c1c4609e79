"""The compiled-kernel cache works for any user and leaves numba's configuration alone."""
import os
import subprocess
import sys
import textwrap

import pytest

# one small kernel compiled (a whole simulate would compile them all: ~25 s of CPU per
# fresh cache); every kernel is decorated by the same _jit.njit
RUN = textwrap.dedent("""
    import warnings, numba
    import numpy as np
    before = numba.config.CACHE_DIR
    from counterbend.nonlinear.terms import bending as kernels
    assert kernels.bending_energy(np.zeros(8), 0.5, np.full(8, 0.125)) == 0.5 * 0.25 / 0.0625
    assert numba.config.CACHE_DIR == before, numba.config.CACHE_DIR
    cache = kernels.bending_energy._cache
    print("CACHE", getattr(cache, "cache_path", None))
""")


def _run(code, env_update, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(env_update)
    return subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)


def test_unwritable_home_falls_back_to_a_temporary_cache_with_one_warning(tmp_path):
    # /proc refuses new folders even for root: the home of a user with no writable HOME
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    p = _run(RUN, {"HOME": "/proc/counterbend-no-home", "TMPDIR": str(tmp)}, tmp_path)
    assert p.returncode == 0, p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and "CacheWarning" in lines[0] and "not writable" in lines[0], p.stderr
    assert "Traceback" not in p.stderr
    cache = p.stdout.split("CACHE ")[1].strip()
    assert cache.startswith(str(tmp / "counterbend-numba-"))
    assert any(f.endswith(".nbi") for f in os.listdir(cache))


def test_no_writable_folder_compiles_without_cache(tmp_path):
    code = ("import tempfile; tempfile.tempdir = '/proc/counterbend-no-tmp'\n"
            + RUN.replace('print("CACHE", kernels.bending_energy._cache.cache_path)',
                          'print("CACHE", kernels.bending_energy._cache.cache_path)'))
    p = _run(code, {"HOME": "/proc/counterbend-no-home"}, tmp_path)
    assert p.returncode == 0, p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and "compiled afresh" in lines[0], p.stderr
    assert "CACHE None" in p.stdout


def test_users_own_cached_functions_are_not_redirected(tmp_path):
    """Importing counterbend must not move a user's @numba.njit(cache=True) cache."""
    (tmp_path / "usermod.py").write_text(textwrap.dedent("""
        import numba
        @numba.njit(cache=True)
        def twice(x):
            return 2 * x
    """))
    code = textwrap.dedent("""
        import numba
        before = numba.config.CACHE_DIR
        import counterbend.nonlinear.terms.bending
        import usermod
        assert usermod.twice(2) == 4
        assert numba.config.CACHE_DIR == before
        print("USER", usermod.twice._cache.cache_path)
    """)
    p = _run(code, {"PYTHONPATH": str(tmp_path), "XDG_CACHE_HOME": str(tmp_path / "xdg")},
             tmp_path)
    assert p.returncode == 0, p.stderr
    user_cache = p.stdout.split("USER ")[1].strip()
    assert user_cache == str(tmp_path / "__pycache__")
    assert any(f.startswith("usermod.twice") for f in os.listdir(user_cache))
    # ours went where XDG_CACHE_HOME says, the user's did not
    assert not any("usermod" in f for _, _, fs in os.walk(tmp_path / "xdg") for f in fs)


@pytest.mark.skipif(not os.environ.get("NUMBA_CACHE_DIR") is None, reason="NUMBA_CACHE_DIR set")
def test_numba_cache_dir_is_respected(tmp_path):
    p = _run(RUN, {"NUMBA_CACHE_DIR": str(tmp_path / "mine")}, tmp_path)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split("CACHE ")[1].strip().startswith(str(tmp_path / "mine"))


# -- the temporary fallback folder: used only if no one else controls it ----------------
def _fallback(monkeypatch, tmp_path):
    """choose_root() with an unwritable home and tmp_path as the temporary folder; the
    fallback folder's path."""
    import numba
    from counterbend.nonlinear import _jit
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", "/proc/counterbend-no-home")
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    return _jit, tmp_path / f"counterbend-numba-{os.getuid()}"


def test_fallback_folder_is_created_private(monkeypatch, tmp_path):
    _jit, folder = _fallback(monkeypatch, tmp_path)
    os.umask(old := os.umask(0))                     # a permissive umask must not matter
    try:
        root, message = _jit.choose_root()
    finally:
        os.umask(old)
    assert root == str(folder) and "cached in" in message and str(folder) in message
    assert (os.lstat(folder).st_mode & 0o777) == 0o700


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to give a folder to another uid")
def test_fallback_folder_of_another_user_is_not_used(monkeypatch, tmp_path):
    _jit, folder = _fallback(monkeypatch, tmp_path)
    folder.mkdir(mode=0o700)
    os.chown(folder, 4321, 4321)
    root, message = _jit.choose_root()
    assert root is None
    assert f"{folder} belongs to another user (uid 4321)" in message
    assert "compiled afresh" in message and "\n" not in message


@pytest.mark.parametrize("mode", [0o777, 0o775, 0o722])
def test_fallback_folder_writable_by_others_is_not_used(monkeypatch, tmp_path, mode):
    _jit, folder = _fallback(monkeypatch, tmp_path)
    folder.mkdir()
    os.chmod(folder, mode)
    root, message = _jit.choose_root()
    assert root is None
    assert f"{folder} is writable by group or others (mode {mode:o})" in message
    assert os.listdir(folder) == []                  # nothing written into it


def test_fallback_folder_that_is_a_symlink_is_not_followed(monkeypatch, tmp_path):
    _jit, folder = _fallback(monkeypatch, tmp_path)
    target = tmp_path / "elsewhere"
    target.mkdir(mode=0o700)                         # private, ours: still not followed
    folder.symlink_to(target)
    root, message = _jit.choose_root()
    assert root is None and f"{folder} is a symbolic link" in message
    assert os.listdir(target) == []


def test_fallback_path_that_is_a_file_is_not_used(monkeypatch, tmp_path):
    _jit, folder = _fallback(monkeypatch, tmp_path)
    folder.write_text("")
    root, message = _jit.choose_root()
    assert root is None and f"{folder} is not a folder" in message


def test_existing_private_fallback_folder_is_used(monkeypatch, tmp_path):
    _jit, folder = _fallback(monkeypatch, tmp_path)
    folder.mkdir()
    os.chmod(folder, 0o755)                          # others may read, not write
    assert _jit.choose_root()[0] == str(folder)


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to give a folder to another uid")
def test_foreign_fallback_folder_runs_uncached_with_one_warning(tmp_path):
    """End to end: a fresh process whose fallback folder belongs to someone else compiles
    without a cache, says so in one line naming the folder, and loads nothing from it."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    folder = tmp / f"counterbend-numba-{os.getuid()}"
    folder.mkdir(mode=0o777)
    os.chmod(folder, 0o777)
    os.chown(folder, 4321, 4321)
    p = _run(RUN, {"HOME": "/proc/counterbend-no-home", "TMPDIR": str(tmp)}, tmp_path)
    assert p.returncode == 0, p.stderr
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and "CacheWarning" in lines[0], p.stderr
    assert str(folder) in lines[0] and "belongs to another user (uid 4321)" in lines[0]
    assert "CACHE None" in p.stdout
    assert os.listdir(folder) == []


def test_numba_private_api_is_used_only_in_jit():
    """numba.core.caching (not public API) is reached from one module only, so a numba
    release that changes it breaks one place (tested here against the installed numba)."""
    import counterbend.nonlinear as pkg
    root = os.path.dirname(pkg.__file__)
    users = []
    for folder, _, files in os.walk(root):
        for f in files:
            if f.endswith(".py"):
                text = open(os.path.join(folder, f), encoding="utf-8").read()
                if "numba.core" in text or "from numba import core" in text:
                    users.append(os.path.relpath(os.path.join(folder, f), root))
    assert users == ["_jit.py"], users


# -- kernels called through their addresses (_jit.function_at): cached across processes --
POINTER_MODULE = textwrap.dedent('''
    import numpy as np
    from numba import types
    from counterbend.nonlinear._jit import function_at, jit_address, njit

    SIG = types.float64[::1](types.float64, types.float64[::1])
    AT = function_at(SIG)

    @njit(cache=True)
    def scale(t, y):
        if t < 0.0:
            raise ValueError("t must be >= 0")
        return t * y

    @njit(cache=True)
    def shift(t, y):
        return y + t

    @njit(cache=True)
    def caller(m, t, y):      # compiled once for any callee of SIG: it takes addresses
        out = np.zeros(y.shape[0])
        for k in range(m.shape[0]):
            out += AT(m[k])(t, y)
        return out

    def problem(*fns):
        return np.array([jit_address(f, SIG) for f in fns], dtype=np.int64)
''')

POINTER_RUN = textwrap.dedent('''
    from numba.core import event
    compiled = []
    class Compiles(event.Listener):
        def on_start(self, ev):
            f = ev.data["dispatcher"].py_func
            if f.__module__ == "pointers":               # not numba's own overloads
                compiled.append(f.__name__)
        def on_end(self, ev):
            pass
    event.register("numba:compile", Compiles())
    import numpy as np
    import pointers as P
    y = np.arange(3.0)
    a = P.caller(P.problem(P.scale, P.shift), 2.0, y)
    b = P.caller(P.problem(P.shift), 2.0, y)           # another callee: no new compile
    assert np.array_equal(a, 2.0 * y + y + 2.0) and np.array_equal(b, y + 2.0), (a, b)
    try:
        P.caller(P.problem(P.scale), -1.0, y)
    except ValueError as exc:                          # the callee's exception propagates
        assert "t must be >= 0" in str(exc)
    else:
        raise AssertionError("no exception")
    print("COMPILED", sorted(set(compiled)), len(P.caller.signatures))
''')


def test_a_caller_of_function_addresses_is_compiled_once_and_cached(tmp_path):
    """The loop-over-addresses design (_ndf.pointer_loop, the batch's group loop, the
    observables' rows) rests on this: a cache=True function taking int64 addresses of
    kernels it calls as first-class functions is compiled once for any callee of the
    signature, and a second process loads it and the callees from the cache (numba
    refuses to cache a caller bound to dispatchers: "dynamic globals")."""
    (tmp_path / "pointers.py").write_text(POINTER_MODULE)
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(tmp_path)}
    first = _run(POINTER_RUN, env, tmp_path)
    assert first.returncode == 0, first.stderr
    assert "COMPILED ['caller', 'scale', 'shift'] 1" in first.stdout, first.stdout
    second = _run(POINTER_RUN, env, tmp_path)
    assert second.returncode == 0, second.stderr
    assert "COMPILED [] 1" in second.stdout, second.stdout
    assert first.stderr == second.stderr == "", (first.stderr, second.stderr)
