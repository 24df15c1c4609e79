"""numba's ``njit`` for counterbend's kernels, with a cache that works for any user.

``@njit(cache=True)`` from numba writes compiled kernels beside the source file, or
fails outright (``cannot cache function ... no locator available``) where that folder
and the user's home are read-only, as for a non-root user in a container or a batch
job.  Kernels decorated with :func:`njit` from this module are cached instead in, the
first that is writable:

1. ``NUMBA_CACHE_DIR`` when the user set it (their choice is respected);
2. ``$XDG_CACHE_HOME/counterbend/numba`` (default ``~/.cache/counterbend/numba``);
3. ``<tempdir>/counterbend-numba-<uid>``, with one warning, and only if no one else
   controls it: created with mode 700, or already there as a real folder (not a symbolic
   link: checked with ``lstat``) owned by this user and not writable by group or others.
   numba's cache index files are pickles, so whoever can write that folder would choose
   what this process loads;

and are compiled without a cache (one warning naming the folders and why) when none
qualifies.  The cache is
attached to our dispatchers only: numba's global configuration (``numba.config``, its
list of cache locators) is never changed, so a user's own ``@numba.njit(cache=True)``
functions are cached exactly where numba would put them.
"""
from __future__ import annotations

import contextlib
import os
import stat
import tempfile
import threading
import time
import warnings

import numba
from numba import types
from numba.core import caching, cgutils, event
from numba.extending import intrinsic

__all__ = ["njit", "cache_root", "choose_root", "compile_timer", "function_at", "jit_address",
           "CacheWarning", "CompileTimer"]


class CacheWarning(UserWarning):
    """The compiled-kernel cache fell back to a temporary folder, or is off."""


def _writable(path: str):
    """None if ``path`` is (made) a folder we can write in, else why not."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
        return None
    except OSError as exc:
        return f"is not writable ({exc.strerror or exc})"


def _private(path: str):
    """None if ``path`` is a folder only this user controls (created with mode 700 when
    missing), else why not.  Never follows a symbolic link."""
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError as exc:
        return f"cannot be created ({exc.strerror or exc})"
    try:
        st = os.lstat(path)
    except OSError as exc:
        return f"cannot be examined ({exc.strerror or exc})"
    if stat.S_ISLNK(st.st_mode):
        return "is a symbolic link"
    if not stat.S_ISDIR(st.st_mode):
        return "is not a folder"
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        return f"belongs to another user (uid {st.st_uid})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"is writable by group or others (mode {stat.S_IMODE(st.st_mode):o})"
    return _writable(path)


def _candidates():
    """(path, check, note): the folders in order of preference, the check each must pass,
    and the warning its use gives (None: silent)."""
    if numba.config.CACHE_DIR:
        yield numba.config.CACHE_DIR, _writable, None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    yield os.path.join(base, "counterbend", "numba"), _writable, None
    try:
        tmp = tempfile.gettempdir()
    except OSError:                    # no usable temporary folder at all
        return
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    yield (os.path.join(tmp, f"counterbend-numba-{uid}"), _private,
           f"{base} is not writable; compiled kernels are cached in {{path}} for now")


def _warn(message):
    # warn_explicit with no source line: the default formatter prints exactly one line
    warnings.warn_explicit(message, CacheWarning, filename="counterbend", lineno=0,
                           module=__name__)


_ROOT: list = []                       # [path or None], decided once per process


def choose_root():
    """(folder or None, warning or None): where the kernels would be cached, and the one
    warning that choice gives; no state kept (:func:`cache_root` keeps it)."""
    refused = []
    for path, check, note in _candidates():
        why = check(path)
        if why is None:
            return path, (note.format(path=path) if note else None)
        refused.append(f"{path} {why}")
    return None, ("no folder for the compiled-kernel cache (" + "; ".join(refused)
                  + "); kernels are compiled afresh in every process")


def cache_root() -> str | None:
    """The folder our compiled kernels are cached in (None: caching is off)."""
    if not _ROOT:
        path, message = choose_root()
        if message:
            _warn(message)
        _ROOT.append(path)
    return _ROOT[0]


class _Locator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """Cache files of one source file under :func:`cache_root` (layout as numba's own
    NUMBA_CACHE_DIR locator: one sub-folder per source folder)."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = os.path.join(cache_root(), self.get_suitable_cache_subpath(py_file))

    def get_cache_path(self):
        return self._cache_path


class _CacheImpl(caching.CompileResultCacheImpl):
    _locator_classes = [_Locator]


class _FunctionCache(caching.FunctionCache):
    _impl_class = _CacheImpl


def njit(fn=None, *, cache: bool = True, **options):
    """``numba.njit`` whose ``cache=True`` uses :func:`cache_root` (see the module doc).

    Use as ``@njit``, ``@njit(cache=True)`` or ``@njit(cache=False, fastmath=...)``.
    """
    def decorate(func):
        dispatcher = numba.njit(**options)(func)
        if cache and cache_root() is not None:
            try:
                dispatcher._cache = _FunctionCache(func)
            except RuntimeError:       # no source file (e.g. defined in a notebook cell)
                pass
        return dispatcher

    return decorate if fn is None else decorate(fn)


class CompileTimer(event.Listener):
    """The wall seconds this thread spends compiling numba kernels while it listens
    (:func:`compile_timer`): numba's ``numba:compile`` events, outermost only (a compile
    triggers its callees' inside it). Loading a kernel from the cache is no compile."""

    def __init__(self):
        self.seconds = 0.0
        self._thread = threading.get_ident()
        self._depth = 0
        self._t0 = 0.0

    def start(self) -> "CompileTimer":
        """Listen from now on (until :meth:`stop`)."""
        event.register("numba:compile", self)
        return self

    def stop(self) -> float:
        """Stop listening; the seconds counted."""
        event.unregister("numba:compile", self)
        return self.seconds

    def on_start(self, ev):
        if threading.get_ident() == self._thread:
            if self._depth == 0:
                self._t0 = time.perf_counter()
            self._depth += 1

    def on_end(self, ev):
        if threading.get_ident() == self._thread and self._depth > 0:
            self._depth -= 1
            if self._depth == 0:
                self.seconds += time.perf_counter() - self._t0


@contextlib.contextmanager
def compile_timer():
    """``with compile_timer() as timer:`` ... ``timer.seconds``: the time the block spent
    compiling kernels (the listener is numba's, installed for the block only)."""
    timer = CompileTimer()
    with event.install_listener("numba:compile", timer):
        yield timer


# -----------------------------------------------------------------------------------------
# kernels called through their addresses (numba's first-class functions)
# -----------------------------------------------------------------------------------------
def function_at(sig):
    """An intrinsic ``at(address)`` giving the compiled function at ``address`` (an int64,
    :func:`jit_address`) as a first-class function of signature ``sig``
    (``numba.types.FunctionType``): ``at(m[0])(t, y, p)`` calls it with numba's own calling
    convention, so its exceptions propagate as from a direct call.

    Why: numba links a callee's whole code into every caller and optimises it there again,
    and a dispatcher passed as an argument or bound as a global makes its caller uncacheable
    or specialised to it. A caller that takes the addresses as data (an int64 array) is
    compiled once for every callee of that signature, and cached on disk (a cache=True
    caller and its callees reload in another process, ``tests/test_jit.py``). The address
    must be a function compiled for exactly ``sig`` (:func:`jit_address` checks it) and
    kept alive by its dispatcher."""
    fnty = types.FunctionType(sig)

    @intrinsic
    def at(typingctx, address):
        if not isinstance(address, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            fn = cgutils.create_struct_proxy(fnty)(context, builder)
            void = context.get_value_type(types.voidptr)
            fn.jit_addr = builder.inttoptr(args[0], void)
            fn.c_addr = cgutils.get_null_value(void)
            fn.py_addr = cgutils.get_null_value(void)
            return fn._getvalue()

        return fnty(address), codegen

    return at


def jit_address(dispatcher, sig) -> int:
    """The address of ``dispatcher`` compiled for ``sig`` (compiled now if it is not yet,
    or loaded from the cache), in numba's calling convention: what :func:`function_at`
    calls. numba refuses a compiled return type other than ``sig``'s."""
    cres = dispatcher.get_compile_result(sig)
    return cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
