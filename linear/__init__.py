"""Linear theory of cross-linked filament bundles (Coy & Gadelha 2017).

Exact eigen-solutions of ``zeta_perp theta_t = -E theta_ssss + a^2 k theta_ss`` with the
pinned/clamped base, the basal spring and the free tip; the yardstick the nonlinear
simulator is validated against.  Also: visco-elastic (Kelvin–Voigt) cross-links
(``relaxation_rates(..., sliding_friction=xi)``) and the Hopf onset of the bundle driven by
sliding-controlled dynein motors (``hopf``, ``motor_spectrum``).  All quantities are
dimensionless (see ``linear/PHYSICS.md``).
"""
from ._actuation import PAPER_AMPLITUDE, ActuationSolution, actuation, propulsive_force

__all__ = ["PAPER_AMPLITUDE", "ActuationSolution", "actuation", "propulsive_force"]
from ._relaxation import (RelaxationMode, relaxation_eigenvalues, relaxation_mode, relaxation_rates,
                          relaxation_time)

__all__ += ["RelaxationMode", "relaxation_eigenvalues", "relaxation_mode", "relaxation_rates",
            "relaxation_time"]
from ._landscape import Extremum, SignMap, extremum_sign_map, force_extrema, force_zeros

__all__ += ["Extremum", "SignMap", "extremum_sign_map", "force_extrema", "force_zeros"]
from ._probe import probe_shape
from ._transverse import TransverseSolution

__all__ += ["TransverseSolution", "probe_shape"]
from ._swimmer import SwimmerSolution, head_drag_coefficients, swimming

__all__ += ["SwimmerSolution", "head_drag_coefficients", "swimming"]
from ._motors import (HopfOnset, MotorMode, MotorSpectrum, NoOnsetError, check_motor_rate, hopf,
                      motor_spectrum, motor_stiffness, quiescent_fraction)

__all__ += ["HopfOnset", "MotorMode", "MotorSpectrum", "NoOnsetError", "check_motor_rate", "hopf",
            "motor_spectrum", "motor_stiffness", "quiescent_fraction"]
