"""The scene contract: what a scene prescribes and how the driver uses it.

A scene is a small declarative object (a frozen dataclass of its inputs) that
subclasses :class:`Scene`. It knows which dimensionless groups it needs
(``needs``), the drag coefficient in its own time unit (``zeta_perp``), the time
span, the initial segment angles and the model (``build_model``: its terms, drag
and base conditions); optionally a final analysis of the run (``analyse``, over
the dense solution of the last ``analysis_window`` of simulated time) and a
static stop threshold (``stop_tolerance``). It knows nothing of solvers or files.
Subclasses that set ``kind`` are registered under it (scene files and trajectory
files name scenes by kind); a module in this package is found without editing
any other file.

A user adds a physical ingredient of their own to any scene with
:meth:`Scene.using` (``Relaxation(...).using(MyTerm, stiffness=50.0)``,
as PyElastica's ``add_forcing_to(rod).using(...)``): a :class:`~..terms.Term` subclass with
numba kernels, defined in their script, runs compiled (``nonlinear/examples/user_term.py``).
"""
from __future__ import annotations

import collections
import dataclasses
import functools
import math
import threading
from typing import TYPE_CHECKING, Any, ClassVar, Mapping, Optional, Protocol, Union

from numpy.typing import ArrayLike

import numpy as np

from ..model import BundleModel, Model
from ..parameters import BundleParameters, brief, scalar
from ..terms import Term

if TYPE_CHECKING:          # results are built above the scenes (they hold one)
    from ..result import SimulationResult

__all__ = ["BaseAngle", "ConstantBase", "CosineBase", "DenseSolution", "Scene", "TermSpecs",
           "frame_sliding", "scene_build", "scene_class", "scene_classes", "scene_initial_state",
           "scene_model",
           "segment_midpoints"]

_REGISTRY: dict = {}


class DenseSolution(Protocol):
    """What :meth:`Scene.analyse` gets: the run's dense solution over the analysis window
    (called at times, in the scene's unit, it gives the states as rows), its start and
    end times, whether a stop rule ended the run, and the state at ``t_end``."""

    t_start: float
    t_end: float
    stopped: bool
    y_end: Optional[np.ndarray]

    def __call__(self, times: ArrayLike) -> np.ndarray: ...


def segment_midpoints(N: int, lengths: Optional[np.ndarray] = None) -> np.ndarray:
    """Where the segment angles live: s_i = (i - 1/2)/N (uniform), or the midpoints
    h_1 + ... + h_{i-1} + h_i/2 of the segment ``lengths``."""
    if lengths is None:
        return (np.arange(N) + 0.5) / N
    h = np.asarray(lengths, float)
    return np.cumsum(h) - 0.5 * h


#: input ranges of the scenes (errors name the field and the range):
#: a clamp/initial direction beyond one full turn each way is the same direction
ANGLE_MAX = 2.0 * math.pi
#: base angle amplitude of Actuation: theta_b = A cos t sweeps at most the full circle
AMPLITUDE_MAX = math.pi
#: initial shapes (arc curvature, mode amplitude, array angles relative to the clamp):
#: at most two full turns of the bundle
SHAPE_ANGLE_MAX = 4.0 * math.pi
#: highest linear relaxation mode offered as an initial shape (the linear theory
#: resolves it; N must still resolve its ~n/2 wavelengths)
MODE_MAX = 50
#: simulated beats: each beat takes ~50-300 integrator steps (measured, N = 40-640),
#: so 1e4 beats already reach the default max_steps = 2e6; find_periodic gives the
#: periodic state in a few beats
PERIODS_MAX = 1e4
#: simulated time in the relaxation unit zeta_perp L^4 / E: the slowest linear mode
#: decays at rate >= 1.875^4 = 12.4 (free filament; cross-links only add stiffness),
#: so t = 1e4 is ~1e5 decay times, far past any shape relaxing to round-off
DURATION_MAX = 1e4


def _positive(name, value, high=None):
    return scalar(name, value, low=0.0, high=high, low_open=True)


def _finite(name, value, bound=None):
    """A finite number, with |value| <= bound when given."""
    if bound is None:
        return scalar(name, value)
    return scalar(name, value, low=-bound, high=bound)


def _choice(name, value, choices):
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {tuple(choices)}, got {brief(value)}")
    return value


class CosineBase:
    """theta_b(t) = A cos t (picklable callable)."""

    def __init__(self, amplitude: float) -> None:
        self.amplitude = float(amplitude)

    def __call__(self, t: float) -> float:
        return self.amplitude * math.cos(t)

    def harmonics(self) -> tuple[float, float, float]:
        """(a0, a1, b1) of theta_b = a0 + a1 cos t + b1 sin t (the compiled integrator
        evaluates it in compiled code)."""
        return 0.0, self.amplitude, 0.0


class ConstantBase:
    """theta_b(t) = alpha (clamped base)."""

    def __init__(self, angle: float) -> None:
        self.angle = float(angle)

    def __call__(self, t: float) -> float:
        return self.angle

    def harmonics(self) -> tuple[float, float, float]:
        """(a0, a1, b1): see :meth:`CosineBase.harmonics`."""
        return self.angle, 0.0, 0.0


#: a base-angle law theta_b(t)
BaseAngle = Union[CosineBase, ConstantBase]


class Scene:
    """Base class of every scene (the contract the driver relies on).

    Class attributes: ``kind`` (registered name), ``needs`` (groups of
    BundleParameters it uses), ``stop_tolerance`` (None, or the run stops once
    max|thetadot| falls below it), ``analysis_window`` (simulated time before the end
    whose dense solution ``analyse`` needs; 0: only the final state), ``periodic``
    (a periodic drive of period 2 pi: find_periodic applies; such a scene has a
    ``periods`` field), ``compiled_bdf`` (False: method CompiledBDF is refused in one line).

    What a scene means outside the run lives here too, so that a new scene is one file
    (the defaults below say "nothing special"):

    * records: ``frame_observables`` (frame field groups of its own, :mod:`..fields`,
      always recorded, e.g. the swimmer's head), ``output_quantities`` (the physical
      quantity of each dimensioned result), :meth:`dimensional_inputs`;
    * the run's summary (``counterbend run``): :meth:`amplitude_text`,
      :meth:`linear_counterpart`, :meth:`summary_lines`;
    * error bars (``error_estimate``): ``error_estimated`` (the scalars extrapolated;
      empty: not offered), :meth:`error_observables`, :meth:`error_roughness`,
      ``error_frame_observables`` (what the coarse levels must record);
    * sweeps: ``sweep_table``, :meth:`sweep_observables`, :meth:`sweep_values`,
      ``sweep_estimated``;
    * pictures: ``beats`` (time in beats of 2 pi: snapshots over the last period, the
      last period marked), ``waveform`` ("snapshots", or "equilibrium": the static state
      from the scene's results), ``decays`` (log time axes), ``base_marker``,
      ``moving_base`` and :meth:`base_path`, ``snapshot_caption``, ``kymographs`` (more
      fields drawn as kymographs), :meth:`plot_title`,
      :meth:`point_load`, :meth:`head_axes`.
    """

    if TYPE_CHECKING:      # every scene is a frozen dataclass (dataclasses.replace applies)
        __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]

    kind: ClassVar[str] = ""
    needs: ClassVar[tuple] = ()
    stop_tolerance: ClassVar[Optional[float]] = None
    analysis_window: ClassVar[float] = 0.0
    periodic: ClassVar[bool] = False
    #: method "CompiledBDF" covers its model
    compiled_bdf: ClassVar[bool] = True
    #: scene-file tables of its own, {table: dataclass}: the table ``[name]`` of a scene
    #: file is read into the field ``name`` (the motors' ``[motors]``: MotorParameters)
    tables: ClassVar[Mapping[str, type]] = {}

    # -- records --------------------------------------------------------------------
    #: frame field groups of the scene's own (:func:`..fields.frame_group` names), always
    #: recorded
    frame_observables: ClassVar[tuple[str, ...]] = ()
    #: physical quantity (units.py) of each dimensioned scene output, by name
    output_quantities: ClassVar[Mapping[str, str]] = {}

    # -- error bars -----------------------------------------------------------------
    #: the scalar results ``error_estimate`` extrapolates in N (empty: not offered)
    error_estimated: ClassVar[tuple[str, ...]] = ()
    #: frame observables the coarse levels record on the run's schedule (the frames an
    #: error observable is computed from; none: two frames suffice)
    error_frame_observables: ClassVar[tuple[str, ...]] = ()

    # -- sweeps ---------------------------------------------------------------------
    #: {name: description} of the values a sweep of this scene records (its own)
    sweep_table: ClassVar[Mapping[str, str]] = {}
    #: of those (and the route's), the ones a sweep with error_estimate extrapolates
    sweep_estimated: ClassVar[tuple[str, ...]] = ()

    # -- pictures -------------------------------------------------------------------
    #: time runs in beats of 2 pi (time unit 1/omega): snapshots over the last period,
    #: the last period marked in the time series
    beats: ClassVar[bool] = False
    #: the waveform sheet: "snapshots" (the bundle at frames) or "equilibrium" (the static
    #: state of the scene's results, a few frames of the approach dashed)
    waveform: ClassVar[str] = "snapshots"
    #: the run decays (relaxation): kymographs and energies on logarithmic time/energy axes
    decays: ClassVar[bool] = False
    #: marker at the base point: "o" pinned, "s" clamped
    base_marker: ClassVar[str] = "o"
    #: the base joint moves on a prescribed path (:meth:`base_path`), drawn in the pictures
    moving_base: ClassVar[bool] = False
    #: how the waveform's snapshots are chosen, for its title
    snapshot_caption: ClassVar[str] = ""
    #: recorded frame fields per segment drawn as kymographs too (beyond the fields
    #: declared with plot="kymograph"), e.g. the beating bundle's sliding
    kymographs: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("kind"):
            _REGISTRY[cls.kind] = cls

    def zeta_perp(self, params: BundleParameters) -> float:
        """Normal drag coefficient in the scene's time unit."""
        raise NotImplementedError

    @property
    def t_span(self) -> tuple:
        """(t0, t1) of the run, in the scene's time unit."""
        raise NotImplementedError

    def initial_state(self, params: BundleParameters, N: int,
                      lengths: Optional[np.ndarray] = None) -> np.ndarray:
        """Initial angles at the segment midpoints (``lengths``: the segment lengths,
        None for the uniform grid)."""
        raise NotImplementedError

    def build_model(self, params: BundleParameters, N: int,
                    lengths: Optional[np.ndarray] = None) -> Model:
        """The model on N segments of ``lengths`` (None: uniform)."""
        raise NotImplementedError

    def check_resolution(self, params: BundleParameters, N: int) -> None:
        """ValueError (naming N) when N segments cannot resolve the scene (default: any N)."""

    def check_bundle(self, params: BundleParameters) -> None:
        """ValueError when the scene's own fields do not fit the bundle (default: none);
        its message begins with the field, "table.key: " (a scene file's [table] key)."""

    def state_from_frame(self, result: SimulationResult, j: int) -> np.ndarray:
        """The integrated state at frame j of a stored run (restart): its angles (and the
        basal sliding, a coordinate with sliding friction: :func:`frame_sliding`)."""
        return frame_sliding(result, j, np.asarray(result.theta[j], float))

    def layer_points(self) -> tuple:
        """Interior arclengths where the solution has a layer of width mu^(-1/2) (a
        graded grid refines there too, :mod:`..grid`); none by default."""
        return ()

    def analyse(self, params: BundleParameters, model: Model,
                sample: DenseSolution) -> dict[str, Any]:
        """Scene results of a finished run (``sample``: the dense solution)."""
        return {}

    # -- records and physical units -------------------------------------------------
    def dimensional_inputs(self) -> dict[str, tuple[Any, str]]:
        """Inputs of the scene that carry a dimension, {name: (value, quantity)}: added,
        converted, to a result's physical units (a probe's force)."""
        return {}

    # -- the run's summary ------------------------------------------------------------
    def amplitude_text(self) -> str:
        """The drive's amplitude for the summary's "nonlinear, ..., N = " ("" if none)."""
        return ""

    def linear_counterpart(self, result: SimulationResult) -> dict[str, float]:
        """Linear-theory values of the scene's headline numbers at the same parameters."""
        return {}

    def summary_lines(self, result: SimulationResult, units: Optional[str],
                      scales: Optional[dict[str, float]]) -> list[str]:
        """The scene's lines of the run summary (after the run's and the bundle's; with
        ``units`` the dimensioned numbers also in it, ``scales`` its scales)."""
        return []

    # -- error bars -------------------------------------------------------------------
    def error_observables(self, result: SimulationResult) -> dict[str, float]:
        """{name: value} of the scalars extrapolated (``error_estimated``) from ``result``;
        empty when the run has none (e.g. less than one beat)."""
        return {}

    def error_roughness(self, result: SimulationResult,
                        companions: list[SimulationResult]) -> Optional[str]:
        """Why the results are not smooth in h at these levels, or None."""
        return None

    # -- sweeps -----------------------------------------------------------------------
    @classmethod
    def sweep_observables(cls, common: Mapping[str, str]) -> dict[str, str]:
        """{name: description} a sweep of this scene records: the route's ``common`` ones
        and the scene's own (``sweep_table``), in the order stored."""
        return {**common, **cls.sweep_table}

    def sweep_values(self, params: BundleParameters, result: SimulationResult,
                     want: tuple[str, ...]) -> dict[str, float]:
        """The scene's own recorded values of a finished case (``want``: the names asked
        for); RuntimeError when the run cannot give them."""
        return {}

    # -- pictures ---------------------------------------------------------------------
    def base_path(self, t: np.ndarray) -> np.ndarray:
        """Positions (F, 2) of the base joint at times ``t`` (F,), where the scene
        prescribes them (default: pinned at the origin)."""
        return np.zeros((np.size(t), 2))

    def plot_title(self) -> str:
        """The drive or load in a picture's title ("" if nothing to say)."""
        return ""

    def point_load(self) -> Optional[tuple[np.ndarray, float]]:
        """(force (2,), arclength) of a lab-fixed point load, drawn as an arrow, or None."""
        return None

    def head_axes(self) -> tuple[float, float]:
        """Semi-axes (along, across) of a head drawn at the base ((0, 0): no outline)."""
        return 0.0, 0.0

    def pinned_model(self, params: BundleParameters, N: int, base_angle: BaseAngle,
                     lengths: Optional[np.ndarray] = None) -> BundleModel:
        """The bundle with its base point pinned at the origin, driven by ``base_angle``."""
        return BundleModel(N, params.mu, params.gamma, self.zeta_perp(params),
                           params.drag_ratio, base_angle, lengths=lengths,
                           sliding_friction=params.sliding_friction)

    def using(self, term_class: type, **parameters: Any) -> "Scene":
        """This scene with one more physical ingredient in its model:
        ``term_class(N, lengths=..., **parameters)`` (a :class:`~..terms.Term` subclass,
        e.g. defined in the user's script; its kernels numba functions, it then runs
        compiled under method "auto"). Declarative: the result is a scene like this one
        (same fields, same behaviour; ``dataclasses.replace`` keeps the terms), picklable
        when the term class is importable, and chains: ``scene.using(A, ...).using(B)``.
        A trajectory file records it as a scene it cannot restore (the terms are the
        user's code): restart such a run from the script."""
        root = _plain(type(self))
        specs = getattr(self, "extra_terms", TermSpecs()) + TermSpecs(((term_class,
                                                                        parameters),))
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                  if f.init and f.name != "extra_terms"}
        return _with_terms(root)(**fields, extra_terms=specs)


class TermSpecs:
    """The terms :meth:`Scene.using` adds to a scene's model: (class, parameters) pairs;
    ``specs(N, lengths)`` builds them for a grid. (Callable: a trajectory file records a
    scene field it cannot restore.)"""

    __slots__ = ("specs",)

    def __init__(self, specs: tuple[tuple[type[Term], dict[str, Any]], ...] = ()) -> None:
        out = []
        for cls, params in specs:
            if not (isinstance(cls, type) and issubclass(cls, Term)):
                raise ValueError(f"using: the ingredient must be a Term subclass "
                                 f"(counterbend.nonlinear.terms.Term), got {brief(cls)}")
            items = tuple(sorted(dict(params).items()))
            try:
                hash(items)
            except TypeError:
                raise ValueError(f"using: the parameters of {cls.__name__} must be numbers, "
                                 f"strings or tuples (hashable), got {brief(dict(items))}"
                                 ) from None
            cls(4, **dict(items))        # bad parameters fail here, in one line
            out.append((cls, items))
        self.specs = tuple(out)

    def __add__(self, other: "TermSpecs") -> "TermSpecs":
        new = TermSpecs()
        new.specs = self.specs + other.specs
        return new

    def __call__(self, N: int, lengths) -> list:
        return [cls(int(N), lengths=lengths, **dict(items)) for cls, items in self.specs]

    def __eq__(self, other):
        return isinstance(other, TermSpecs) and self.specs == other.specs

    def __hash__(self):
        return hash(self.specs)

    def __repr__(self):
        def one(cls, items):
            args = ", ".join(f"{k}={v!r}" for k, v in items)
            return f"{cls.__module__}.{cls.__qualname__}({args})"
        return "TermSpecs(" + ", ".join(one(c, i) for c, i in self.specs) + ")"

    def __reduce__(self):
        return (TermSpecs, (tuple((c, dict(i)) for c, i in self.specs),))


def _plain(cls):
    """The scene class :meth:`Scene.using` extended (itself for a plain one)."""
    while "extra_terms" in getattr(cls, "__dataclass_fields__", {}) and \
            cls.__dict__.get("_extended", False):
        cls = cls.__bases__[0]
    return cls


def _rebuild(root, fields):
    return _with_terms(root)(**fields)


@functools.cache
def _with_terms(root):
    """The scene class ``root`` with the field ``extra_terms`` (:class:`TermSpecs`) and a
    model that adds them (not registered: its kind is the root's)."""

    def build_model(self, params: BundleParameters, N: int,
                    lengths: Optional[np.ndarray] = None) -> Model:
        model = root.build_model(self, params, N, lengths=lengths)
        return model.with_terms(self.extra_terms(N, model.h))

    def __reduce__(self):
        return (_rebuild, (root, {f.name: getattr(self, f.name)
                                  for f in dataclasses.fields(self) if f.init}))

    cls = dataclasses.make_dataclass(
        root.__name__, [("extra_terms", TermSpecs,
                         dataclasses.field(default=TermSpecs(), kw_only=True))],
        bases=(root,), frozen=True,
        namespace={"build_model": build_model, "__reduce__": __reduce__, "_extended": True,
                   "__doc__": root.__doc__})
    cls.__module__ = root.__module__
    cls.__qualname__ = f"{root.__qualname__}.using"
    return cls


class _Uncacheable(Exception):
    """A value the model cache cannot key exactly (a callable, an unknown object)."""


def _exact(v: Any) -> Any:
    """A hashable key equal only for inputs that build the same model bit for bit: types
    kept (1 and 1.0 differ), floats by their bits (0.0 and -0.0 differ, nan keys), arrays
    by dtype, shape and bytes, dataclasses field by field; Term classes by identity (their
    kernels); anything else (a callable, a user object) raises _Uncacheable."""
    t = type(v)
    if v is None or t in (bool, int, str, np.bool_, np.int64, np.int32):
        return (t, v)
    if t in (float, np.float64):
        return (t, float(v).hex())
    if t in (tuple, list):
        return (t, tuple(_exact(x) for x in v))
    if t is dict:
        return (t, tuple(sorted((k, _exact(x)) for k, x in v.items())))
    if t is np.ndarray:
        if v.dtype.hasobject:
            raise _Uncacheable
        return (t, v.dtype.str, v.shape, v.tobytes())
    if t is TermSpecs:
        return (t, _exact(v.specs))
    if isinstance(v, type) and issubclass(v, Term):
        return v
    if dataclasses.is_dataclass(v) and t.__module__.startswith("counterbend."):
        return (t, tuple(_exact(getattr(v, f.name)) for f in dataclasses.fields(v)))
    raise _Uncacheable


#: the models (and initial states) of the last few (scene, parameters, N, lengths), by
#: exact value: a repeated call (a sweep's rerun, a one-beat call in a loop) skips the
#: build and the linear start's evaluation (~0.25 ms each at N = 40); bounded, so it
#: keeps at most MODEL_CACHE_SIZE models (and the Term classes of their keys) alive.
#: Models are not changed after their build (their lazy parts, e.g. the exact-Jacobian
#: parameters, are the same for every user); initial states are handed out as copies.
MODEL_CACHE_SIZE = 8
_BUILDS: "collections.OrderedDict[Any, dict]" = collections.OrderedDict()
_BUILDS_LOCK = threading.Lock()


def _build_key(scene: Scene, params: BundleParameters, N: int,
               lengths: Optional[np.ndarray]) -> Optional[Any]:
    """The cache key of a build (None: not cacheable: a scene or parameters outside
    counterbend's own dataclasses, whose build_model may read more than its fields)."""
    try:
        return (_exact(scene), _exact(params), int(N),
                None if lengths is None else _exact(np.asarray(lengths)))
    except _Uncacheable:
        return None


def _cached(what: str, key: Optional[Any], build: Any) -> Any:
    """The entry ``what`` of the build cache under ``key``, built by ``build()`` once."""
    if key is None:
        return build()
    with _BUILDS_LOCK:
        entry = _BUILDS.get(key)
        if entry is not None:
            _BUILDS.move_to_end(key)
            if what in entry:
                return entry[what]
    value = build()
    with _BUILDS_LOCK:
        _BUILDS.setdefault(key, {})[what] = value
        _BUILDS.move_to_end(key)
        while len(_BUILDS) > MODEL_CACHE_SIZE:
            _BUILDS.popitem(last=False)
    return value


def scene_model(scene: Scene, params: BundleParameters, N: int,
                lengths: Optional[np.ndarray] = None) -> Model:
    """The scene's model on segments of ``lengths`` (None: uniform); a scene whose model
    drops the bundle's sliding friction is refused (never other physics than asked for).
    The same inputs (by exact value) return the same model object (a small cache)."""
    return _model(scene, params, N, lengths, _build_key(scene, params, N, lengths))


def _model(scene, params, N, lengths, key):
    """The model of the build cache's ``key`` (:func:`_build_key` of these inputs)."""
    return _cached("model", key, lambda: _build_model(scene, params, N, lengths))


def _build_model(scene: Scene, params: BundleParameters, N: int,
                 lengths: Optional[np.ndarray]) -> Model:
    model = scene.build_model(params, int(N), lengths=lengths)
    if getattr(params, "sliding_friction", 0.0) > 0.0 and not any(
            t.frictional for t in model.terms):
        raise ValueError(f"sliding_friction: the {scene.kind} scene's model has no "
                         f"cross-link friction (its build_model ignores it); use 0")
    return model


def scene_initial_state(scene: Scene, params: BundleParameters, N: int,
                        lengths: Optional[np.ndarray] = None) -> np.ndarray:
    """The scene's initial state at the midpoints of segments of ``lengths``: its
    mechanical part (angles [, head]), completed by the model's own coordinates and
    states (the basal sliding with sliding friction, a term's internal states:
    :meth:`~..model.Model.complete_state`)."""
    return _initial_state(scene, params, N, lengths, _build_key(scene, params, N, lengths))


def _initial_state(scene, params, N, lengths, key):
    def build():
        y = scene.initial_state(params, int(N), lengths=lengths)
        if getattr(params, "sliding_friction", 0.0) > 0.0 or getattr(scene, "extra_terms",
                                                                      None):
            y = _model(scene, params, N, lengths, key).complete_state(y)
        return np.array(y, dtype=float)
    return _cached("initial", key, build).copy()


def scene_build(scene: Scene, params: BundleParameters, N: int,
                lengths: Optional[np.ndarray] = None, initial: bool = True
                ) -> tuple[Model, Optional[np.ndarray]]:
    """(:func:`scene_model`, :func:`scene_initial_state`) of one run, the cache key made
    once; the state is None unless ``initial``."""
    key = _build_key(scene, params, N, lengths)
    model = _model(scene, params, N, lengths, key)
    return model, (_initial_state(scene, params, N, lengths, key) if initial else None)


def frame_sliding(result: SimulationResult, j: int, state: np.ndarray) -> np.ndarray:
    """``state`` (the mechanical state of frame j of a stored run) with its basal sliding
    appended when the run's model has it as a coordinate (sliding friction, gamma > 0):
    from the frames' ``basal_sliding`` (the "sliding" observable), or a one-line error."""
    params = result.params
    if not (getattr(params, "sliding_friction", 0.0) > 0.0 and params.gamma > 0.0):
        return state
    d0 = getattr(result, "basal_sliding", None)
    if d0 is None:
        raise ValueError("restart of a run with sliding friction needs the basal sliding of "
                         "its frames: record the 'sliding' observable")
    return np.concatenate([state, [float(np.asarray(d0)[j])]])


def scene_classes() -> dict:
    """Every registered scene class by kind."""
    return dict(_REGISTRY)


def scene_class(kind: str) -> type[Scene]:
    """The scene class for a ``kind`` name (as stored in trajectory files and scene files)."""
    if kind not in _REGISTRY:
        raise ValueError(f"scene kind must be one of {sorted(_REGISTRY)}, got {kind!r}")
    return _REGISTRY[kind]
