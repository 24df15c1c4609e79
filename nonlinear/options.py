"""The options of :func:`~counterbend.nonlinear.simulate`,
:func:`~counterbend.nonlinear.find_periodic` and the batch functions, in four groups.

One spelling, two forms.  Every option is a field of one group:

* :class:`Numerics` -- how to integrate: ``N``, ``rtol``, ``atol``, ``method``,
  ``max_steps``, ``grid``, ``grading``, ``error_estimate``;
* :class:`Recording` -- what to record: ``n_frames``, ``frame_interval``,
  ``observables``, ``output``, ``overwrite``, ``progress``, ``block_size``;
* :class:`Start` -- where to start: ``initial``, ``t_start``, ``restart_of``,
  ``first_frame``;
* :class:`Shooting` -- how to find a periodic orbit (find_periodic only): ``tol``,
  ``maxiter``, ``warmup``, ``solver``.

A call names an option as a keyword argument of exactly its field's name
(``simulate(params, scene, N=40, n_frames=11)``), or passes the group
(``simulate(params, scene, numerics=Numerics(N=40))``) to reuse the same settings in many
calls; a keyword argument overrides its group's field.  The options are keyword-only:
a positional option is a one-line TypeError that shows the call by name
(:func:`keyword_only`).  The keyword arguments' defaults are the groups' defaults
(:func:`default` marks them, so that "not given" differs from "given as None").

This module only holds and merges the options; their range checks are the driver's
(:mod:`.simulation`), whose one-line errors name the field.
"""
from __future__ import annotations

import functools
import os
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, NamedTuple, Optional, ParamSpec, TypeVar, Union, cast

from numpy.typing import ArrayLike

from .fields import OBSERVABLES
from .parameters import brief
from .solvers import DEFAULT_METHOD

__all__ = ["BLOCK_SIZE", "Numerics", "OptionGroups", "PERIODIC_TOLERANCES", "Recording",
           "SIMULATE_TOLERANCES", "Shooting", "Start", "default", "given_options",
           "is_default", "keyword_only", "option_groups"]

#: frames handed to observers at a time (HDF5 appends in blocks: 64 frames 0.5 s,
#: one at a time 25 s for the same 2000 frames of N = 500)
BLOCK_SIZE = 64
#: (rtol, atol) of simulate and simulate_batch when not given
SIMULATE_TOLERANCES = (1e-6, 1e-8)
#: (rtol, atol) of find_periodic and find_periodic_batch when not given: the one-beat map
#: must be computed well below the shooting's residual ``tol`` (default 1e-7 rad)
PERIODIC_TOLERANCES = (1e-9, 1e-11)


@dataclass(frozen=True)
class Numerics:
    """How to integrate.

    Parameters
    ----------
    N : int, default 80
        Number of segments, in [2, 20000] ([2, 2000] for the dense scipy methods).
    rtol, atol : float, optional
        Tolerances of the stiff integrator (there is no time step; atol in rad).  None:
        the function's default, 1e-6 and 1e-8 for simulate and simulate_batch, 1e-9 and
        1e-11 for find_periodic and find_periodic_batch (the one-beat map must be exact
        well below the shooting's residual ``tol``).
    method : str, default "auto"
        "auto" (CompiledBDF for every model it covers, else ChainBDF with a one-line
        notice), "CompiledBDF", "ChainBDF" (the same steps, interpreted), or scipy's
        "LSODA", "BDF", "Radau".
    max_steps : int, default 2000000
        Integrator steps allowed: a run that crawls fails instead of running forever.
    grid : {"auto", "uniform", "graded"}, default "auto"
        The segment grid (:mod:`counterbend.nonlinear.grid`); ``grading`` is the density
        ratio of a graded grid (None: the grid's own choice at the bundle's mu).
    error_estimate : bool, default False
        Rerun at N/2 and N/4 (and N/4 at tenfold tighter tolerances, one batch call) and
        Richardson-extrapolate the scalar results, each with its estimated error
        (:mod:`counterbend.nonlinear.errorbars`).

    Examples
    --------
    >>> from counterbend.nonlinear import Numerics
    >>> fine = Numerics(N=160, rtol=1e-8, atol=1e-10)
    >>> fine.N, fine.method
    (160, 'auto')
    """

    N: int = 80
    rtol: Optional[float] = None
    atol: Optional[float] = None
    method: str = DEFAULT_METHOD
    max_steps: int = 2_000_000
    grid: str = "auto"
    grading: Optional[float] = None
    error_estimate: bool = False

    @property
    def tolerances(self) -> tuple[float, float]:
        """(rtol, atol) of merged options (:func:`option_groups` sets both)."""
        if self.rtol is None or self.atol is None:
            raise ValueError("rtol and atol are the calling function's default until merged")
        return self.rtol, self.atol


@dataclass(frozen=True)
class Recording:
    """What to record.

    Parameters
    ----------
    n_frames : int, default 101
        Frames recorded, uniformly over the run (the start and the end included).
    frame_interval : float, optional
        One frame every this much time (in the scene's time unit) instead; the end is
        always a frame.
    observables : sequence of str, default every one
        Per-frame fields beside theta, a subset of "positions", "sliding", "energies",
        "fluid" (:mod:`counterbend.nonlinear.fields`); a scene adds its own.
    output : str or os.PathLike, optional
        An H5MD trajectory file streamed during the run, with its XDMF sidecar for
        ParaView; ``overwrite`` an existing one.
    progress : bool, default False
        A progress bar on stderr.
    block_size : int, default 64
        Frames handed to the observers (and appended to the file) at a time.

    Examples
    --------
    >>> from counterbend.nonlinear import Recording
    >>> Recording(n_frames=11, observables=("positions",)).n_frames
    11
    """

    n_frames: Optional[int] = 101
    frame_interval: Optional[float] = None
    observables: Sequence[str] = OBSERVABLES
    output: Optional[Union[str, os.PathLike[str]]] = None
    overwrite: bool = False
    progress: bool = False
    block_size: int = BLOCK_SIZE


@dataclass(frozen=True)
class Start:
    """Where to start.

    Parameters
    ----------
    initial : array_like, optional
        The start state: N angles (rad, at the segment midpoints), or the model's whole
        state (a free swimmer: the angles and its head); None: the scene's own.
    t_start : float, optional
        Start time (the scene's time unit); None: the scene's start.
    restart_of : str, optional
        The trajectory file a continuation continues (:func:`~counterbend.nonlinear.restart`
        sets it).
    first_frame : int, default 0
        Index of the continuation's first frame in the run's whole frame schedule.

    Examples
    --------
    >>> import numpy as np
    >>> from counterbend.nonlinear import Start
    >>> Start(initial=np.zeros(40)).t_start is None
    True
    """

    initial: Optional[ArrayLike] = None
    t_start: Optional[float] = None
    restart_of: Optional[str] = None
    first_frame: int = 0


@dataclass(frozen=True)
class Shooting:
    """How find_periodic finds the periodic orbit: shooting on the one-beat map P.

    Parameters
    ----------
    tol : float, default 1e-7
        Residual max |P(theta0) - theta0| of the orbit, rad, in (0, 1].
    maxiter : int, default 50
        Evaluations of P allowed to the nonlinear solver, in [1, 10000].
    warmup : int, optional
        Plain beats before shooting, in [0, 10000]; None: 0 from an explicit
        ``initial`` or ``start="linear"``, 2 from rest.
    solver : {"anderson", "newton_krylov"}, default "anderson"
        Anderson-accelerated fixed-point iteration (P is strongly contracting except for
        the slowest modes: a few evaluations, no finite differences), or Newton-Krylov
        with finite-difference products (more evaluations, sensitive to integrator noise
        at large N).

    Examples
    --------
    >>> from counterbend.nonlinear import Shooting
    >>> Shooting(tol=1e-9).solver
    'anderson'
    """

    tol: float = 1e-7
    maxiter: int = 50
    warmup: Optional[int] = None
    solver: str = "anderson"


#: every option group
GROUPS = (Numerics, Recording, Start, Shooting)
#: each group's field names
FIELDS = {cls: tuple(f.name for f in fields(cls)) for cls in GROUPS}

T = TypeVar("T")
G = TypeVar("G", Numerics, Recording, Start, Shooting)
P = ParamSpec("P")
R = TypeVar("R")


class _Default:
    """The default of a keyword option: "not given" (None is a value, and can be wrong).
    It shows as the value it stands for, so that ``help()`` shows the real default."""

    __slots__ = ("value",)

    def __init__(self, value: object) -> None:
        self.value = value

    def __repr__(self) -> str:
        return repr(self.value)


def default(value: T) -> T:
    """The default of a keyword option standing for ``value`` (the group's default),
    distinguishable from any value a caller passes (:func:`is_default`)."""
    return cast(T, _Default(value))


def is_default(value: object) -> bool:
    """Whether ``value`` is a keyword option's default, i.e. the option was not given."""
    return isinstance(value, _Default)


def given_options(arguments: Mapping[str, object]) -> dict[str, object]:
    """The options a call gave, from its arguments (``locals()`` at its first line): the
    fields of the groups whose value is not the default marker."""
    names = {n for group in FIELDS.values() for n in group}
    return {k: v for k, v in arguments.items() if k in names and not is_default(v)}


class OptionGroups(NamedTuple):
    """A call's options, merged: its groups with the keyword arguments applied."""

    numerics: Numerics
    recording: Recording
    start: Start
    shooting: Shooting


def _group(cls: type[G], value: Optional[G], name: str) -> G:
    if value is None:
        return cls()
    if not isinstance(value, cls):
        raise TypeError(f"{name} must be a counterbend.nonlinear.{cls.__name__} (or None), "
                        f"got {brief(value)}")
    return value


def _applied(group: G, options: Mapping[str, object]) -> G:
    # the values are the caller's, checked by the driver (one-line errors naming the field)
    kw: dict[str, Any] = {k: options[k] for k in FIELDS[type(group)] if k in options}
    return replace(group, **kw) if kw else group


def option_groups(options: Mapping[str, object], numerics: Optional[Numerics] = None,
                  recording: Optional[Recording] = None, start: Optional[Start] = None,
                  shooting: Optional[Shooting] = None,
                  tolerances: tuple[float, float] = SIMULATE_TOLERANCES) -> OptionGroups:
    """The option groups of a call: each group given (or its defaults) with the keyword
    ``options`` (:func:`given_options`) applied on top, rtol and atol not given in either
    set to ``tolerances``.  TypeError (one line) for a group of the wrong type."""
    num = _applied(_group(Numerics, numerics, "numerics"), options)
    if num.rtol is None or num.atol is None:
        num = replace(num, rtol=tolerances[0] if num.rtol is None else num.rtol,
                      atol=tolerances[1] if num.atol is None else num.atol)
    return OptionGroups(num, _applied(_group(Recording, recording, "recording"), options),
                        _applied(_group(Start, start, "start"), options),
                        _applied(_group(Shooting, shooting, "shooting"), options))


def keyword_only(first: tuple[str, ...], old: tuple[str, ...],
                 renamed: Optional[Mapping[str, str]] = None
                 ) -> Callable[[Callable[P, R]], Callable[P, R]]:
    """Decorator: the function takes ``first`` by position and its options by name only.

    A call with more positional arguments raises a one-line TypeError that spells the
    call by name (``old``: the options' former positional order), instead of Python's
    "takes 2 positional arguments but 3 were given".  ``renamed`` maps deprecated keyword
    names to the new ones: such a call works, with a one-line DeprecationWarning."""
    renamed = dict(renamed or {})

    def wrap(fn: Callable[P, R]) -> Callable[P, R]:
        @functools.wraps(fn)
        def call(*args: P.args, **kwargs: P.kwargs) -> R:
            if len(args) > len(first):
                extra = args[len(first):]
                named = ", ".join(f"{k}={brief(v, 24)}" for k, v in zip(old, extra))
                if len(extra) > len(old):
                    named += ", ..."
                raise TypeError(f"{fn.__name__}() takes {' and '.join(first)} by position "
                                f"and its options by name: {fn.__name__}({', '.join(first)}, "
                                f"{named})")
            for was, now in renamed.items():
                if was in kwargs:
                    warnings.warn(f"{fn.__name__}({was}=...) is deprecated; use {now}=...",
                                  DeprecationWarning, stacklevel=2)
                    if now in kwargs:
                        raise TypeError(f"{fn.__name__}() got both {was}= (deprecated) and "
                                        f"{now}=; give {now}= only")
                    kwargs[now] = kwargs.pop(was)
            return fn(*args, **kwargs)
        return call
    return wrap
