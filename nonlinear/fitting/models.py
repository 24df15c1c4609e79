"""Forward models of the three experiments, as fit problems.

Each problem maps a parameter set to predicted angles at the data's (t, s) points, with
the nonlinear simulator (N segments) or the linear theory.  Parameters are fitted in
transformed coordinates so that the Laplace interval is symmetric where the response
is: ``log(1 + mu)`` (mu >= 0: linear near 0, logarithmic for large mu, where the shapes
depend on the cross-link length 1/sqrt(mu)), ``gamma`` itself in [0, 1] (estimates at
0 or 1 are allowed and reported as at the bound), ``log`` of the time scale and of Sp.

From the simulator's midpoint angles theta_i (s_i = (i - 1/2)/N) to the data's
arclengths: a cubic spline through the base angle at s = 0, the midpoints and the tip at
s = 1 with the free end's theta_s(1) = 0 (tip value theta_N - (theta_{N-1} - theta_N)/8
from the quadratic with zero slope at s = 1).  The spline, like the model, is second-order
accurate, so the data's grid need not match the segments; the remaining discretisation
error is measured by refitting at 2N (:mod:`.estimator`).
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Callable, Optional
import math
import warnings

import numpy as np
from numpy.typing import ArrayLike
from numpy.polynomial import chebyshev as C
from scipy.interpolate import CubicSpline
from threadpoolctl import threadpool_limits

from counterbend.linear import actuation as linear_actuation
from counterbend.linear.checks import number_text

from ..parameters import BundleParameters
from ..scenes.probe import Probe, linear_probe_shape
from ..scenes import Actuation, Relaxation, segment_midpoints
from ..batch import find_periodic_batch, integrate_batch
from ..estimate import simulate
from ..units import ParameterWarning
from .data import ShapeData

__all__ = [
    'quiet_model',
    'Transform',
    'transform',
    'tip_value',
    'midpoint_interpolant',
    'interpolation_matrix',
    'frames_to_data',
    'FitProblem',
    'shape_basis',
    'choose_shape_degree',
    'RelaxationProblem',
    'ProbeProblem',
    'BeatProblem',
]

INF = math.inf


@contextmanager
def quiet_model() -> Iterator[None]:
    """The fit runs coarse N on purpose and measures their error itself, and visits
    parameters on boundaries (gamma = 1e-14): the simulator's ParameterWarnings and scipy
    BDF's inf-difference warning at start say nothing to the user here."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterWarning)
        with np.errstate(invalid="ignore"):
            yield


class Transform:
    """Fit coordinate x of a natural parameter p, with p's allowed range."""

    def __init__(self, kind: str, low: float = -INF, high: float = INF) -> None:
        self.kind, self.low, self.high = kind, low, high

    def to_x(self, p: float) -> float:
        """A natural parameter value as its fit coordinate."""
        if self.kind == "log1p":
            return math.log1p(p)
        if self.kind == "log":
            return math.log(p)
        return float(p)

    def to_p(self, x: float) -> float:
        """A fit coordinate as the natural parameter value."""
        if self.kind == "log1p":
            return math.expm1(x) if x < 700 else INF
        if self.kind == "log":
            return math.exp(x) if x < 700 else INF
        return float(x)

    @property
    def x_bounds(self) -> tuple[float, float]:
        """The bounds of the fit coordinate."""
        lo = self.to_x(self.low) if self.low > -INF and self.kind != "log" else -INF
        hi = self.to_x(self.high) if self.high < INF else INF
        return lo, hi


TRANSFORMS = {
    # a decade below the simulator's MU_MAX (round-off limit): mu is bounded there
    "mu": Transform("log1p", 0.0, 1e10),
    "gamma": Transform("id", 0.0, 1.0),
    "time_scale": Transform("log", 0.0, INF),
    "Sp": Transform("log", 0.0, INF),
}


def transform(name: str) -> Transform:
    """The fit coordinate of a parameter: log1p for mu, identity on [0, 1] for gamma, log for
    time_scale and Sp (:data:`TRANSFORMS`; identity for any other)."""
    return TRANSFORMS.get(name, Transform("id"))


def tip_value(theta: np.ndarray) -> np.ndarray:
    """theta(1) from the last two midpoint values with theta_s(1) = 0 (second order)."""
    return theta[..., -1] - (theta[..., -2] - theta[..., -1]) / 8.0


def midpoint_interpolant(theta: ArrayLike, base: ArrayLike) -> CubicSpline:
    """Callable s -> theta(s) for frames of midpoint angles ``theta`` (F, N) and base
    angles ``base`` (F,): spline through s = 0, the midpoints, s = 1, theta_s(1) = 0."""
    theta = np.atleast_2d(theta)
    N = theta.shape[1]
    nodes = np.concatenate([[0.0], segment_midpoints(N), [1.0]])
    vals = np.concatenate([np.asarray(base, float).reshape(-1, 1), theta,
                           tip_value(theta)[:, None]], axis=1)
    return CubicSpline(nodes, vals, axis=1,
                       bc_type=("not-a-knot", (1, np.zeros(theta.shape[0]))))


_MATRICES: dict[tuple[int, bytes], np.ndarray] = {}


def interpolation_matrix(N: int, s: ArrayLike) -> np.ndarray:
    """W (len(s), N + 1) with W @ [theta_b, theta_1..theta_N] = the spline of
    :func:`midpoint_interpolant` at ``s`` (the spline is linear in the values; cached)."""
    s = np.asarray(s, float)
    key = (int(N), s.tobytes())
    W = _MATRICES.get(key)
    if W is None:
        E = np.zeros((N + 2, N + 1))
        E[: N + 1, : N + 1] = np.eye(N + 1)
        E[N + 1, N] = 9.0 / 8.0                   # tip_value: theta_N - (theta_{N-1} - theta_N)/8
        E[N + 1, N - 1] = -1.0 / 8.0
        nodes = np.concatenate([[0.0], segment_midpoints(N), [1.0]])
        spl = CubicSpline(nodes, E, axis=0, bc_type=("not-a-knot", (1, np.zeros(N + 1))))
        W = spl(s)
        if len(_MATRICES) > 256:
            _MATRICES.clear()
        _MATRICES[key] = W
    return W


def frames_to_data(data: ShapeData, frames: np.ndarray, base: np.ndarray,
                   N: int) -> np.ndarray:
    """Model frames (F, N) with base angles (F,) at the data's arclengths (flat)."""
    out = np.empty(data.n)
    for k, idx in enumerate(data.frames):
        out[idx] = interpolation_matrix(N, data.s[idx]) @ np.concatenate([[base[k]], frames[k]])
    return out


class FitProblem:
    """Base class: the data, the physical and nuisance parameters, the forward model.

    Subclasses set ``experiment``, ``physical`` (reported parameters) and build
    ``nuisance`` names, and implement ``predict(p, N, model)`` (flat predictions at the
    data points) and ``start()`` (a natural-parameter dict to start from).
    ``linear_uses_N``: whether the linear model is discrete (then it too is converged
    in N).
    """

    experiment = ""
    physical: tuple[str, ...] = ()
    linear_uses_N = False

    def __init__(self, data: ShapeData, drag_ratio: float = 0.5,
                 known: Optional[dict[str, float]] = None) -> None:
        self.data = data
        self.drag_ratio = float(drag_ratio)
        BundleParameters(drag_ratio=self.drag_ratio)      # range check
        self.known = dict(known or {})
        for name, value in self.known.items():
            if name not in self.physical:
                raise ValueError(f"--known {name}: not a parameter of the {self.experiment} fit "
                                 f"(allowed: {', '.join(self.physical)})")
            t = transform(name)
            if not (t.low <= value <= t.high) or not math.isfinite(value) or (
                    t.kind == "log" and value <= 0):
                lo = "(" if t.kind == "log" else "["
                raise ValueError(f"--known {name} must be in {lo}{t.low:g}, {t.high:g}], "
                                 f"got {number_text(value, t.low, t.high)}")
        self.nuisance: tuple[str, ...] = ()

    # -- what each experiment defines ------------------------------------------------
    def predict(self, p: dict[str, float], N: int, model: str) -> np.ndarray:
        """The model's theta at the data's points for natural parameters ``p`` (rad)."""
        raise NotImplementedError

    def start(self) -> dict[str, float]:
        """Natural parameters to start the fit from."""
        raise NotImplementedError

    # -- parameter vector -----------------------------------------------------------
    @property
    def free(self) -> tuple[str, ...]:
        """Names of the fitted coordinates: the physical parameters not known, then the
        nuisance ones."""
        return tuple(n for n in self.physical if n not in self.known) + tuple(self.nuisance)

    def to_x(self, p: dict[str, float]) -> np.ndarray:
        """Natural parameters ``p`` as the vector of fit coordinates."""
        return np.array([transform(n).to_x(p[n]) for n in self.free])

    def to_p(self, x: Sequence[float] | np.ndarray) -> dict[str, float]:
        """Fit coordinates ``x`` as natural parameters (the known ones included)."""
        p = dict(self.known)
        for n, v in zip(self.free, x):
            p[n] = transform(n).to_p(float(v))
        return p

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds of the fit coordinates."""
        b = [transform(n).x_bounds for n in self.free]
        return np.array([v[0] for v in b]), np.array([v[1] for v in b])

    def residuals(self, x: np.ndarray, N: int, model: str) -> np.ndarray:
        """Model minus data (rad) at fit coordinates ``x``, on N segments with ``model``."""
        return self.predict(self.to_p(x), N, model) - self.data.theta

    def residuals_many(self, xs: Sequence[np.ndarray], N: int,
                       model: str) -> list[np.ndarray]:
        """Residuals at many points (a finite-difference Jacobian's columns), through
        :meth:`predict_many`."""
        return [f - self.data.theta for f in self.predict_many([self.to_p(x) for x in xs],
                                                               N, model)]

    def predict_many(self, ps: Sequence[dict[str, float]], N: int,
                     model: str) -> list[np.ndarray]:
        """predict at many parameter sets; subclasses run the simulator on them as one
        batch (:mod:`counterbend.nonlinear.batch`)."""
        return [self.predict(p, N, model) for p in ps]

    def bundle(self, p: dict[str, float], **extra: Any) -> BundleParameters:
        """The BundleParameters of natural parameters ``p`` (mu and gamma clipped to their
        ranges)."""
        return BundleParameters(mu=min(p["mu"], 1e10), gamma=min(max(p["gamma"], 0.0), 1.0),
                                drag_ratio=self.drag_ratio, **extra)

    def grid_start(self, grid: Iterable[dict[str, float]],
                   evaluate: Callable[[dict[str, float]], float]) -> dict[str, float]:
        """Best of a coarse grid (natural dicts) by the sum of squares ``evaluate(p)``."""
        best, best_cost = None, INF
        for p in grid:
            p = {**p, **self.known}
            try:
                cost = evaluate(p)
            except (ValueError, RuntimeError, np.linalg.LinAlgError):
                continue
            if np.isfinite(cost) and cost < best_cost:
                best, best_cost = p, cost
        if best is None:
            raise ValueError(f"{self.data.path}: no starting point of the {self.experiment} "
                             "fit gives a finite model")
        return best


def _mu_grid():
    return (0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0)


# ---------------------------------------------------------------------------
# relaxation
# ---------------------------------------------------------------------------
def shape_basis(s: ArrayLike, K: int) -> np.ndarray:
    """P_k(s) = T_k(2s - 1) - T_k(-1), k = 1..K (Chebyshev, zero at the base): (len(s), K)."""
    x = 2.0 * np.asarray(s, float) - 1.0
    out = np.empty((x.size, K))
    for k in range(1, K + 1):
        c = np.zeros(k + 1)
        c[k] = 1.0
        out[:, k - 1] = C.chebval(x, c) - C.chebval(-1.0, c)
    return out


def choose_shape_degree(s: np.ndarray, theta: np.ndarray,
                        k_max: int = 12) -> tuple[int, float, np.ndarray]:
    """Degree K of the initial-shape basis by BIC on the first frame (theta = alpha +
    sum c_k P_k(s)); returns (K, alpha, c)."""
    n = s.size
    k_max = max(1, min(k_max, n - 2))
    best: Optional[tuple[float, int, np.ndarray]] = None
    for K in range(1, k_max + 1):
        A = np.column_stack([np.ones(n), shape_basis(s, K)])
        coef, *_ = np.linalg.lstsq(A, theta, rcond=None)
        rss = float(np.sum((A @ coef - theta) ** 2))
        bic = n * math.log(max(rss / n, 1e-300)) + (K + 1) * math.log(n)
        if best is None or bic < best[0] - 1e-9:
            best = (bic, K, coef)
    assert best is not None                # k_max >= 1: one degree at least
    _, K, coef = best
    return K, float(coef[0]), coef[1:]


class RelaxationProblem(FitProblem):
    """Clamped base (angle alpha, fitted), free tip, relaxing from the first frame's shape.

    Parameters mu, gamma, time_scale (zeta_perp L^4/E in the data's time unit); nuisance:
    the clamp angle ``alpha`` and the initial shape theta_0(s) = alpha + sum_k c_k P_k(s)
    (:func:`shape_basis`, degree K by BIC on the first frame), fitted with the rest, so
    the noise of the first frame is not frozen into the model's initial condition.
    Model time is (t - t_0)/time_scale.
    """

    experiment = "relaxation"
    physical = ("mu", "gamma", "time_scale")
    linear_uses_N = True

    def __init__(self, data: ShapeData, drag_ratio: float = 0.5,
                 known: Optional[dict[str, float]] = None,
                 shape_degree: Optional[int] = None) -> None:
        super().__init__(data, drag_ratio, known)
        s0, th0 = data.frame(0)
        K, alpha, c = choose_shape_degree(s0, th0)
        if shape_degree is not None:
            K = int(shape_degree)
            A = np.column_stack([np.ones(s0.size), shape_basis(s0, K)])
            coef, *_ = np.linalg.lstsq(A, th0, rcond=None)
            alpha, c = float(coef[0]), coef[1:]
        self.K = K
        self.shape0 = dict(alpha=alpha, **{f"c{k + 1}": float(v) for k, v in enumerate(c)})
        self.nuisance = ("alpha",) + tuple(f"c{k + 1}" for k in range(K))
        self.t0 = float(data.times[0])
        self.span = float(data.times[-1] - data.times[0])
        self._lin_cache: dict[Any, Any] = {}

    def initial_shape(self, p: dict[str, float], N: int) -> np.ndarray:
        """The initial angles at N midpoints from the shape coefficients in ``p`` (rad)."""
        c = np.array([p[f"c{k + 1}"] for k in range(self.K)])
        return shape_basis(segment_midpoints(N), self.K) @ c

    def _frames_to_data(self, frames, alpha, N):
        return frames_to_data(self.data, frames, np.full(frames.shape[0], alpha), N)

    def model_times(self, tau: float) -> np.ndarray:
        """The data's times in the model's unit (time scale ``tau``, the data's unit)."""
        return (self.data.times - self.t0) / tau

    def predict(self, p: dict[str, float], N: int, model: str) -> np.ndarray:
        tau = p["time_scale"]
        alpha = p["alpha"]
        shape = self.initial_shape(p, N)
        tm = self.model_times(tau)
        if model == "linear":
            w, V, Vinv = self._linear_modes(p["mu"], p["gamma"], N)
            a = Vinv @ shape
            frames = (V @ (a[:, None] * np.exp(np.outer(w, tm)))).real.T
            return self._frames_to_data(frames + alpha, alpha, N)
        return self.predict_many([p], N, model)[0]

    def predict_many(self, ps: Sequence[dict[str, float]], N: int,
                     model: str) -> list[np.ndarray]:
        """The simulator's frames for every parameter set in one compiled batch
        (:func:`counterbend.nonlinear.batch.integrate_batch`, CompiledBDF)."""
        if model == "linear":
            return super().predict_many(ps, N, model)
        models, y0s, spans, times = [], [], [], []
        for p in ps:
            tm = self.model_times(p["time_scale"])
            params = self.bundle(p)
            scene = Relaxation(initial=self.initial_shape(p, N), duration=max(tm[-1], 1e-300),
                               clamp_angle=p["alpha"])
            models.append(scene.build_model(params, N))
            y0s.append(scene.initial_state(params, N))
            spans.append((0.0, tm[-1]))
            times.append(tm)
        with quiet_model():
            sols = integrate_batch(models, y0s, spans, times, rtol=1e-9, atol=1e-11)
        out = []
        for p, sol in zip(ps, sols):
            if not sol["success"]:
                raise RuntimeError(f"CompiledBDF integration failed: {sol['message']}")
            out.append(self._frames_to_data(sol["y"].T, p["alpha"], N))
        return out

    def _linear_modes(self, mu, gamma, N):
        """Eigen-decomposition of the simulator linearised about the straight clamp
        (the discrete counterpart of the linear theory's modes: exact in time)."""
        key = (float(mu), float(gamma), int(N))
        if key not in self._lin_cache:
            params = self.bundle({"mu": mu, "gamma": gamma})
            m = Relaxation(initial=np.zeros(N), duration=1.0).build_model(params, N)
            with threadpool_limits(1):
                J = m.jac(0.0, np.zeros(N))
                w, V = np.linalg.eig(J)
                Vinv = np.linalg.inv(V)
            if len(self._lin_cache) > 64:
                self._lin_cache.clear()
            self._lin_cache[key] = (w, V, Vinv)
        return self._lin_cache[key]

    def start(self, N: int = 24) -> dict[str, float]:
        """Grid over (mu, gamma, time_scale) with the linear model, shape fixed from the
        first frame; the best point starts the fit."""
        base = dict(self.shape0)
        span = self.span if self.span > 0 else 1.0
        taus = span * np.logspace(-1.0, 4.0, 26)

        def cost(p):
            r = self.predict({**base, **p}, N, "linear") - self.data.theta
            return float(r @ r)

        grid = [dict(mu=m, gamma=g, time_scale=t) for m in _mu_grid() for g in (0.0, 0.5, 1.0)
                for t in taus]
        return {**base, **self.grid_start(grid, cost)}


# ---------------------------------------------------------------------------
# probe
# ---------------------------------------------------------------------------
class ProbeProblem(FitProblem):
    """Static equilibrium of a clamped bundle under a lab-fixed point force F at s_p
    (force in E/L^2).  Parameters mu, gamma; nuisance: the clamp angle alpha."""

    experiment = "probe"
    physical = ("mu", "gamma")

    def __init__(self, data: ShapeData, force: tuple[float, float], position: float,
                 drag_ratio: float = 0.5, known: Optional[dict[str, float]] = None) -> None:
        super().__init__(data, drag_ratio, known)
        Probe(force=force, position=position)          # range checks
        self.force = (float(force[0]), float(force[1]))
        self.position = float(position)
        if self.force == (0.0, 0.0):
            raise ValueError("--force must not be zero (an unloaded bundle says nothing about "
                             "mu or gamma)")
        self.nuisance = ("alpha",)
        s, th = data.frame(0)
        self.alpha0 = float(th[0] if s[0] < 0.05 else
                            np.polyval(np.polyfit(s[:3], th[:3], 1), 0.0))
        self._warm: dict[int, np.ndarray] = {}

    def predict(self, p: dict[str, float], N: int, model: str) -> np.ndarray:
        alpha = p["alpha"]
        s = self.data.s
        if model == "linear":
            fx, fy = self.force
            f_perp = -fx * math.sin(alpha) + fy * math.cos(alpha)
            return alpha + linear_probe_shape(min(p["mu"], 1e5), p["gamma"], self.position,
                                              f_perp)(s)
        params = self.bundle(p)
        scene = Probe(force=self.force, position=self.position, clamp_angle=alpha)
        warm = self._warm.get(N)
        with quiet_model():
            # uniform grid: interpolation_matrix works on the uniform segment midpoints
            res = simulate(params, scene, N=N, rtol=1e-8, atol=1e-10, n_frames=2,
                           observables=(), initial=None if warm is None else warm + alpha,
                           grid="uniform")
        th = np.asarray(res.scene_output["equilibrium_theta"], float)
        if not res.scene_output.get("converged", True):
            raise RuntimeError("the probe did not reach a static equilibrium")
        self._warm[N] = th - alpha
        return interpolation_matrix(N, s) @ np.concatenate([[alpha], th])

    def start(self) -> dict[str, float]:
        def cost(p):
            r = self.predict({**p, "alpha": self.alpha0}, 0, "linear") - self.data.theta
            return float(r @ r)

        grid = [dict(mu=m, gamma=g) for m in _mu_grid() + (1e4,)
                for g in np.linspace(0, 1, 11)]
        return {**self.grid_start(grid, cost), "alpha": self.alpha0}


# ---------------------------------------------------------------------------
# beat
# ---------------------------------------------------------------------------
class BeatProblem(FitProblem):
    """Periodic beat of a pinned bundle whose base angle is driven,
    theta(0, t) = c0 + A cos(omega t + phi), omega = 2 pi frequency.

    Parameters mu, gamma, Sp; nuisance: the drive's amplitude ``A``, phase ``phi`` and
    offset ``c0`` (started from the first harmonic of the data at the smallest s, then
    fitted with the rest).  The periodic state comes from
    :func:`counterbend.nonlinear.find_periodic`; between its frames (uniform over one
    beat) the model is the exact trigonometric interpolant.  A rigid rotation c0 of the
    whole bundle is a symmetry of the pinned bundle in an isotropic fluid.
    """

    experiment = "beat"
    physical = ("mu", "gamma", "Sp")
    frames_per_beat = 64

    def __init__(self, data: ShapeData, frequency: float, drag_ratio: float = 0.5,
                 known: Optional[dict[str, float]] = None) -> None:
        super().__init__(data, drag_ratio, known)
        if not (math.isfinite(frequency) and frequency > 0):
            raise ValueError(f"--frequency must be in (0, inf) Hz, got {frequency!r}")
        self.omega = 2.0 * math.pi * float(frequency)
        period = 1.0 / float(frequency)
        times = data.times
        span = times[-1] - times[0]
        need = period * (1.0 - 1.0 / times.size) * (1 - 1e-6)
        if span < need:
            raise ValueError(f"{data.path}: beat data span {span:g} in t, less than one period "
                             f"1/frequency = {period:g}: at least one period is needed")
        if times.size > 1 and float(np.max(np.diff(times))) * float(frequency) >= 0.5:
            raise ValueError(f"{data.path}: --frequency {frequency:g}: frames {np.max(np.diff(times)):g} "
                             f"apart sample a period of {period:g} less than twice (Nyquist); "
                             "the beat cannot be resolved")
        self.nuisance = ("A", "phi", "c0")
        # base angle per frame (smallest s, extrapolated to 0 by the two first points)
        base = np.empty(times.size)
        for k in range(times.size):
            s, th = data.frame(k)
            base[k] = th[0] - s[0] * (th[1] - th[0]) / (s[1] - s[0])
        wt = self.omega * times
        M = np.column_stack([np.ones_like(wt), np.cos(wt), np.sin(wt)])
        (c0, a, b), *_ = np.linalg.lstsq(M, base, rcond=None)
        self.drive0 = dict(A=float(max(math.hypot(a, b), 1e-6)), phi=float(math.atan2(-b, a)),
                           c0=float(c0))
        self._warm: dict[int, np.ndarray] = {}
        self._frames: dict[Any, np.ndarray] = {}

    def phase(self, p: dict[str, float]) -> np.ndarray:
        """The drive phase omega t + phi at each observation (rad)."""
        return self.omega * self.data.t + p["phi"]

    def predict(self, p: dict[str, float], N: int, model: str) -> np.ndarray:
        tp = self.phase(p)
        A, c0 = p["A"], p["c0"]
        if model == "linear":
            sol = linear_actuation(p["Sp"], min(p["mu"], 1e6), p["gamma"], A)
            return c0 + np.asarray(sol.theta(self.data.s, tp), float)
        M = self.frames_per_beat
        frames = self.periodic_frames(p["mu"], p["gamma"], p["Sp"], A, N)
        # trigonometric interpolation in time at each data phase
        coef = np.fft.rfft(frames, axis=0) / M
        k = np.arange(coef.shape[0])
        if M % 2 == 0:
            coef[-1] *= 0.5                      # Nyquist term split symmetrically
        tu = np.unique(np.mod(tp, 2 * math.pi), return_inverse=True)
        e = np.exp(1j * np.outer(tu[0], k))
        th_t = 2.0 * (e @ coef).real - coef[0].real
        vals = np.column_stack([A * np.cos(tu[0]), th_t])[tu[1]]   # per data point's phase
        out = np.empty(self.data.n)
        for idx in self.data.frames:
            W = interpolation_matrix(N, self.data.s[idx])
            out[idx] = np.einsum("ij,ij->i", W, vals[idx])
        return c0 + out

    def predict_many(self, ps: Sequence[dict[str, float]], N: int,
                     model: str) -> list[np.ndarray]:
        """predict at many parameter sets, their periodic states found in one batch."""
        if model != "linear":
            self.periodic_states([(p["mu"], p["gamma"], p["Sp"], p["A"]) for p in ps], N)
        return super().predict_many(ps, N, model)

    def periodic_frames(self, mu: float, gamma: float, Sp: float, A: float,
                        N: int) -> np.ndarray:
        """theta at M uniform phases of the periodic state (cached: the phase and offset
        columns of the Jacobian reuse them)."""
        return self.periodic_states([(mu, gamma, Sp, A)], N)[0]

    def periodic_states(self, drives: Sequence[tuple[float, float, float, float]],
                        N: int) -> list[np.ndarray]:
        """periodic_frames for many (mu, gamma, Sp, A): those not cached are found by one
        :func:`counterbend.nonlinear.batch.find_periodic_batch` (CompiledBDF), each from
        the last periodic state found at this N."""
        keys = [(mu, gamma, Sp, A, N) for mu, gamma, Sp, A in drives]
        found = {k: self._frames[k] for k in keys if k in self._frames}
        todo = list(dict.fromkeys(k for k in keys if k not in found))
        if todo:
            M = self.frames_per_beat
            params = [self.bundle({"mu": k[0], "gamma": k[1]}, Sp=k[2]) for k in todo]
            scenes = [Actuation(amplitude=k[3], start="linear") for k in todo]
            # periodicity tolerance relative to the drive: the finite-difference Jacobian
            # divides this error by its step (1e-5); the tolerances as find_periodic's
            # for the smallest drive of the batch; uniform grid: interpolation_matrix works
            # on the uniform segment midpoints
            A = min(max(abs(k[3]), 1e-3) for k in todo)
            tol = 2e-8 * A
            with threadpool_limits(1), quiet_model():
                out = find_periodic_batch(params, scenes, N=N, rtol=1e-9,
                                          atol=1e-11 * min(abs(k[3]) for k in todo), tol=tol,
                                          n_frames=M + 1, observables=(),
                                          initial=[self._warm.get(N)] * len(todo),
                                          grid="uniform")
            for k, res, info in zip(todo, out, out.info or []):
                if info is None:
                    raise RuntimeError(f"no periodic state found ({res.status})")
                if not info.converged and info.residual > 100 * tol:
                    raise RuntimeError(f"no periodic state found (residual "
                                       f"{info.residual:.2g})")
            if len(self._frames) + len(todo) > 32:
                self._frames.clear()
            for k, res in zip(todo, out):
                found[k] = self._frames[k] = res.theta[:M]   # t = 0 .. 2 pi (excl.), uniform
            self._warm[N] = out[len(todo) - 1].theta[0]
        return [found[k] for k in keys]

    def start(self) -> dict[str, float]:
        d = self.drive0

        def cost(p):
            r = self.predict({**p, **d}, 0, "linear") - self.data.theta
            return float(r @ r)

        grid = [dict(mu=m, gamma=g, Sp=sp) for m in _mu_grid() for g in (0.0, 0.5, 1.0)
                for sp in np.logspace(0, math.log10(20), 12)]
        return {**self.grid_start(grid, cost), **d}
