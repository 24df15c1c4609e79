"""Material parameters from experiments: fit mu, gamma and the time scale (or Sp).

Python API (the ``counterbend fit`` command calls the same functions)::

    from counterbend.nonlinear.fitting import fit_relaxation, fit_probe, fit_beat
    res = fit_relaxation("relax.csv")                          # mu, gamma, time_scale
    res = fit_probe("probe.csv", force=(0, 2), position=0.5)    # mu, gamma
    res = fit_beat("beat.csv", frequency=30.0)                  # mu, gamma, Sp
    res.value("mu"), res.ci95("mu"), res["gamma"]["identifiable"], res.to_json("out.json")

``data`` is a CSV path (:mod:`.data`) or a :class:`.data.ShapeData`; ``known={"gamma": 0}``
fixes parameters; ``model`` is "auto", "linear" or "nonlinear"; ``N`` the first number of
segments (refined to 2N, 4N, ... up to ``N_max`` until the estimates stop moving);
``method`` the 95 % interval: "profile" (profile likelihood, default), "laplace"
(Jacobian) or "mcmc" (emcee posterior, ``pip install counterbend[mcmc]``, ``mcmc_steps``
steps per walker).
"""
# Public names load lazily (PEP 562): the command line's parser imports the package for
# `counterbend fit`'s arguments, and `counterbend run` must not pay for scipy.optimize.
from .._lazy import lazy_face

_EXPORTS = {
    "fit_relaxation": "fit", "fit_probe": "fit", "fit_beat": "fit",
    "FitResult": "report", "build_result": "report",
    "DataError": "data", "ShapeData": "data", "read_relaxation": "data",
    "read_probe": "data", "read_beat": "data", "shape_data": "data",
    "RelaxationProblem": "models", "ProbeProblem": "models", "BeatProblem": "models",
    "estimate": "estimator",
    "compute_intervals": "profile", "INTERVAL_METHODS": "profile",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
