"""Published numbers the tests hold the shipped data against (independent of the sidecars that carry them).

The WAM thesis' values: Swevers' optimized excitation for the Barrett WAM 4-DoF (§4, N = 3, ω_f = 2 rad/s), the
sliding-mode switching gain (§3.3) and the joint-limit layer (§3.4). The package keeps them as the WAM sidecar's
``presets`` (robots/descriptions/wam4.json); these copies are the reference that data is checked against.
"""

#: Swevers' optimized coefficients for the WAM 4-DoF (rows l = 1..3, columns joints 1..4).
SWEVERS_WAM = {
    "omega_f": 2.0,
    "a": ((0.163, -0.087, 0.597, -0.244),
          (0.608, 0.120, -0.257, -0.583),
          (-0.004, -0.330, 0.299, 0.014)),
    "b": ((-0.510, -0.112, -0.371, -0.215),
          (0.006, -0.247, -0.531, -0.415),
          (-0.193, 0.181, 0.241, -0.036)),
    "q0": (-0.362, -0.196, -0.663, 0.319),
}


#: Switching gain of the thesis' SMC on the WAM [N·m] (§3.3).
WAM_SMC_GAIN = (15.0, 40.0, 8.0, 15.0)

#: The thesis' joint-limit layer on the WAM (§3.4): thresholds [rad], k_p [N·m/rad], k_d [N·m·s/rad].
WAM_JOINT_LIMIT_PRESET = {
    "lower": (-2.34, -1.8, -2.52, -0.69),
    "upper": (2.34, 1.8, 2.52, 3.0),
    "kp": (400.0, 600.0, 200.0, 200.0),
    "kd": (3.5, 7.5, 2.5, 1.25),
}


def swevers_wam(duration=float("inf")):
    """The published WAM excitation as a FourierSeries."""
    from gp_control.trajectories import FourierSeries

    return FourierSeries.from_coefficients(SWEVERS_WAM, duration)
