"""Dynamic identification: regressor, base parameters, excitation trajectories, physically consistent estimation.

Not implemented yet — this package is reserved by the design card's layout. Available building blocks today:
``robots.NominalModel.regressor`` (τ = Y(q, q̇, q̈) θ, 10 inertial parameters per body + armature),
``robots.NominalModel.parameters`` / ``with_parameters``, ``robots.consistency_violations``, the excitation
trajectories in :mod:`gp_control.trajectories` (cosine classes, Swevers Fourier series with the WAM preset) and
``gp_control.estimation.rts_smooth`` for q̇, q̈ of recorded trials.
"""
__all__: list[str] = []
