"""Scenes: declarative descriptions of a run (see :class:`~.base.Scene`, the contract).

Every module of this package is imported here, so each scene class it defines is
registered under its ``kind``: a new scene is one new file in this folder.
"""
import importlib
import pkgutil

from .actuation import Actuation, linear_actuation
from .beating import Beating
from .base import (ConstantBase, CosineBase, Scene, scene_class, scene_classes,
                   segment_midpoints)
from .probe import Probe
from .relaxation import Relaxation, linear_relaxation_shape
from .swimmer import Swimmer
from .transverse import TransverseDrive

for _info in pkgutil.iter_modules(__path__):
    if not _info.name.startswith("_"):
        importlib.import_module(f"{__name__}.{_info.name}")

__all__ = ["Actuation", "Beating", "ConstantBase", "CosineBase", "Probe", "Relaxation", "Scene",
           "Swimmer", "TransverseDrive", "linear_actuation", "linear_relaxation_shape", "scene_class",
           "scene_classes", "segment_midpoints"]
