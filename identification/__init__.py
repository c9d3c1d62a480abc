"""Dynamic identification: observation model, base parameters, estimators, excitation design, identified model.

>>> import robots, identification as ident
>>> robot = robots.load("iiwa7")
>>> obs = ident.ObservationModel(robots.NominalModel(robot))      # τ = W θ: inertials, armature, friction
>>> base = ident.BaseParameters(obs)                               # β = K θ (QR), obs.p -> base.rank columns
>>> limits = ident.ExcitationLimits.for_robot(robot, a_max=10.0)
>>> exc = ident.optimize_fourier(obs, base, limits, N=5, omega_f=0.2 * 3.14159)   # min cond, rest-to-rest
>>> # ... drive the plant along exc.series (sliding mode + safety layers), record encoders and torques ...
>>> eq = ident.equations(obs, recording, counts_per_rev=robot.counts_per_rev)     # RTS + parallel filter
>>> est = ident.consistent(obs, base, base.columns(eq.W), eq.y, prior=cad_theta)  # LMI-consistent WLS
>>> model = ident.IdentifiedModel.from_theta(obs, est.theta)                  # drop-in for robots.NominalModel

Modules: :mod:`.regressor` (observation model), :mod:`.base_parameters` (base parameters), :mod:`.estimators` (OLS,
WLS, physically consistent; :mod:`.pseudo_inertia` and :mod:`.conic_solvers` beside it), :mod:`.excitation`
(Fourier-series design; :mod:`.fourier_design` its decision vector), :mod:`.data` (recording -> equations),
:mod:`.model` (identified model). ``gpc run identification`` is the study.
"""
from identification.base_parameters import BaseParameters, preference_order
from identification.data import Equations, Processing, equations, smoothed_states
from identification.conic_solvers import SOLVERS, SolverFailed
from identification.estimators import Estimate, consistent, ols, wls
from identification.excitation import (
    ExcitationFailed,
    ExcitationLimits,
    ExcitationResult,
    FourierDesign,
    condition_numbers,
    optimize_fourier,
    scaled_condition,
)
from identification.model import IdentifiedModel
from identification.pseudo_inertia import lmi_margins, pseudo_inertia
from identification.regressor import INERTIAL_NAMES, ObservationModel

__all__ = [
    "BaseParameters",
    "Equations",
    "Estimate",
    "ExcitationFailed",
    "ExcitationLimits",
    "ExcitationResult",
    "FourierDesign",
    "INERTIAL_NAMES",
    "IdentifiedModel",
    "ObservationModel",
    "Processing",
    "SOLVERS",
    "SolverFailed",
    "condition_numbers",
    "consistent",
    "equations",
    "lmi_margins",
    "ols",
    "optimize_fourier",
    "preference_order",
    "pseudo_inertia",
    "scaled_condition",
    "smoothed_states",
    "wls",
]
