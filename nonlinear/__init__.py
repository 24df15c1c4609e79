"""Nonlinear discrete-segment simulator of cross-linked filament bundles.

The user API is exported here; the layers below it are modules of their own, each
importing only from the ones before it:

    parameters, terms  ->  _layout (a model packed into p), _assembly (its right-hand
    side and Newton operator, once)  ->  model  ->  _executors (the BDF loop of _ndf,
    compiled or interpreted), solvers, odesolvers  ->  scenes, analysis  ->  observers,
    stops, h5md (trackers and writers)  ->  options (the option groups)  ->  simulation
    (the driver: run_scene, one run; run_periodic, one periodic orbit)  ->  batch
    (simulate_batch, find_periodic_batch: many problems per call)  ->  estimate
    (simulate, find_periodic: the user API of one problem, with error bars whose coarse
    levels are a batch), limit_cycle (find_limit_cycle: an autonomous scene's cycle,
    period unknown), restarting, scenefile, plotting, cli

A new scene is one file in ``scenes/`` (registered by its ``kind``, exported here by
class name); a new physical ingredient one file in ``terms/`` (README: "Adding a
physical ingredient").
"""
# Public names are loaded lazily (PEP 562, :mod:`._lazy`).
import importlib

from ._lazy import lazy_face

_EXPORTS = {
    "BundleParameters": "parameters",
    "Scene": "scenes",
    "Actuation": "scenes",
    "Relaxation": "scenes",
    "Beating": "scenes",
    "MotorParameters": "terms",
    "Probe": "scenes",
    "TransverseDrive": "scenes",
    "segment_midpoints": "scenes",
    "simulate": "estimate",
    "find_periodic": "estimate",
    "simulate_batch": "batch",
    "find_periodic_batch": "batch",
    "find_limit_cycle": "limit_cycle",
    "LimitCycle": "limit_cycle",
    "NoCycleError": "limit_cycle",
    "BatchResult": "batch",
    "Numerics": "options",
    "Recording": "options",
    "Start": "options",
    "Shooting": "options",
    "PeriodicInfo": "result",
    "SimulationFailed": "simulation",
    "SimulationResult": "result",
    "RunStatus": "stops",
    "SignalStop": "stops",
    "load": "h5md",
    "restart": "restarting",
    "repair": "h5md",
    "XDMFWriter": "xdmf",
    "write_xdmf": "xdmf",
    "OutputFailed": "simulation",
    "H5MDWriter": "h5md",
    "load_scene_file": "scenefile",
    "ProgressBar": "observers",
    "Tracker": "observers",
}

__all__ = sorted(_EXPORTS)


def _scene_class(name):
    """A scene added as a new file in scenes/, by its class name."""
    if name[:1].isupper():
        scenes = importlib.import_module(".scenes", __name__)
        for cls in scenes.scene_classes().values():
            if cls.__name__ == name:
                return cls
    return None


__getattr__, __dir__ = lazy_face(__name__, _EXPORTS, _scene_class)
