"""The compiled-kernel cache works for any user and leaves numba's configuration alone."""
import os
import subprocess
import sys
import textwrap

import pytest

RUN = textwrap.dedent("""
    import warnings, numba
    before = numba.config.CACHE_DIR
    from counterbend.nonlinear import simulate, BundleParameters, Relaxation
    from counterbend.nonlinear.terms import bending as kernels
    res = simulate(BundleParameters(mu=10, gamma=0.5), Relaxation(duration=1e-3), N=8, n_frames=3)
    assert res.status == "complete", res.status
    assert numba.config.CACHE_DIR == before, numba.config.CACHE_DIR
    print("CACHE", kernels.bending_energy._cache.cache_path)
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
