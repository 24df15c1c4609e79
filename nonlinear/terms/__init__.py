"""Physical ingredients of the discrete bundle, one module each.

Every ingredient states its equation in its docstring and declares, for the
model to assemble (:mod:`counterbend.nonlinear.model`):

* potentials and forces (:class:`Term`): their compiled form on the class
  (:class:`TermKernels`: gradient, stiffness and low-rank Hessian kernels, base force),
  their packed parameters, constant Hessian, base coupling and energies;
* the fluid (:class:`~.drag.RFTDrag`): the resistance R(theta) through its
  O(N) solve, forces, angle derivative and banded (KKT) blocks (the drag protocol);
* the base conditions (:mod:`.base`): driven/clamped or hinged angle, pinned
  or moving base joint; the free base (:class:`~.head.FreeBase`).

Every term and the drag take the segment lengths h_i (``lengths``: uniform 1/N
by default, or a graded grid from :mod:`counterbend.nonlinear.grid`); ``self.h`` is
that (N,) array and every kernel takes it as an array.

The right-hand side, the O(N) Newton operator and the dense Jacobian are derived from
these declarations by the model assembly (:mod:`counterbend.nonlinear._assembly`); no
term is written twice. The term classes are imported here in a fixed order: the order
of their codes in the compiled term table.
"""
from ._core import (BaseState, HessianStructure, Term, TermKernels, registered_kernels,
                    segment_lengths)
from .bending import Bending
from .sliding import Sliding
from .loads import PointLoad
from .body_force import BodyForce
from .active import ActiveMoment, ActiveSliding
from .motors import MotorParameters, Motors
from .base import (AngleCondition, Clamped, DrivenAngle, Hinged, Moving, Pinned,
                   Translation)
from .drag import RFTDrag
from .head import FreeBase, Head

__all__ = ["ActiveMoment", "ActiveSliding", "AngleCondition", "BaseState", "Bending",
           "BodyForce", "Clamped", "DrivenAngle", "FreeBase", "Head", "HessianStructure",
           "Hinged", "MotorParameters", "Motors", "Moving", "Pinned", "PointLoad", "RFTDrag",
           "Sliding", "Term",
           "TermKernels", "Translation", "registered_kernels", "segment_lengths"]
