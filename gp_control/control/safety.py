r"""Safety layers that wrap any controller: joint-limit avoidance and torque saturation.

Joint-limit avoidance (the WAM thesis §3.4): near each limit a virtual spring-damper pushes the joint back.
Thresholds sit a fraction ``band`` (5 %) of the joint range inside the hard limits,
q_t,lo = q_min + band (q_max − q_min), q_t,hi = q_max − band (q_max − q_min), and per joint

.. math::
    \tau_i = \tau_{c,i} + \begin{cases}
      -k_{p,i}\,(q_i - q_{t,i}) - k_{d,i}\,\dot q_i & q_i \text{ beyond } q_{t,i} \text{ (lower or upper)}\\
      0 & \text{otherwise}\end{cases}

where τ_c is the wrapped controller's torque. A constant push P toward the limit is stopped after a
penetration of about P / k_p (plus the dynamic overshoot the damper limits), which must stay inside the band.
The thesis' WAM values (thresholds (−2.34, −1.8, −2.52, −0.69) / (2.34, 1.8, 2.52, 3.0), k_p (400, 600, 200,
200) N·m/rad, k_d (3.5, 7.5, 2.5, 1.25) N·m·s/rad) are the WAM sidecar's ``presets.safety`` block, which
:meth:`JointLimitAvoidance.for_robot` uses on any robot whose sidecar has one; without one it chooses k_p = 4 τ_max / band width (the spring alone can exceed the torque
limit fourfold at the hard limit, as on the WAM) and k_d for a damping ratio of 0.3 on the nominal inertia
diagonal at the centre posture.

Approach-speed barrier (our addition). The band alone cannot stop a joint that arrives fast: its spring stores
at most ½ k_p b² and, once the torque saturates, it brakes with at most τ_max − P over the band width b. In the
thesis' §4.1 test on our frictionless plant a 10 N·m push accelerates WAM joint 1 over 2.3 rad to ~10 rad/s
(kinetic energy ≈ 23 J against ≈ 4 J of saturated braking over the band): it crosses the hard limit (the
real robot's friction and drive limits, which slow such a joint, are absent here). So, as in
the velocity bounds derived from position limits of Flacco, De Luca & Khatib (IEEE T-RO 31(3), 2015), the
layer also bounds the speed toward each limit by the speed from which a deceleration a_b still stops the joint
before the limit:

.. math::
    v_{allow,i} = \sqrt{2\,a_{b,i}\,\max(0,\ d_i)},\qquad
    \tau_{b,i} = -k_{b,i}\,\big(\dot q_i - v_{allow,i}\big)\ \text{if } \dot q_i > v_{allow,i}
    \text{ toward the upper limit (mirror for the lower)}

with d_i the distance to the hard limit less half the band (the joint is meant to stop inside the band).
Defaults of :meth:`for_robot`: a_b = ¼ τ_max / m̂_ii (a quarter of the torque budget: the brake is feasible,
a_b ≤ (τ_max − P)/m_ii, for pushes P up to ¾ τ_max at the nominal inertia, or up to ½ τ_max if the true
inertia is twice m̂_ii), k_b = 50 m̂_ii (a 50 rad/s velocity loop, discrete-stable for sampling periods up to
40 ms). At the centre of the WAM's range v_allow ≈ 9 rad/s ≫ v_max, so
the barrier never acts on motions that respect the robot's limits far from the hard stops.

Torque saturation: τ = clip(τ_c, −τ_max, τ_max) componentwise; a non-finite command raises
``FloatingPointError`` instead of reaching the motors.

Source: the WAM robust-exploration thesis §3.4 (spring-damper joint-limit avoidance) and §4.1 (its test).
"""
from __future__ import annotations

import math

import numpy as np

from gp_control.validation import as_vector, check_vector
from gp_control.control.law_parts import joint_gain
from gp_control.control.layer import ControllerLayer
from gp_control.types import JointState, Reference

__all__ = ["JointLimitAvoidance", "TorqueSaturation"]

class JointLimitAvoidance(ControllerLayer):
    """Joint-limit avoidance τ = τ_c + spring-damper beyond the thresholds (see module docstring).

    Attributes ``active`` / ``braking`` (bool per joint) tell where the band spring-damper / the barrier acted
    in the last compute and ``tau_avoid`` the torque the layer added.

    Parameters
    ----------
    controller : gp_control.types.Controller
        The inner law this layer wraps.
    lower, upper : array_like
        Thresholds q_t per joint [rad] (lower < upper); ±inf disables a side.
    kp : float or array_like
        Spring per joint [N·m/rad], > 0.
    kd : float or array_like
        Damper per joint [N·m·s/rad], >= 0.
    q_min, q_max : array_like, optional
        Hard limits [rad] of the approach-speed barrier.
    a_brake : float or array_like, optional
        Braking deceleration of the barrier [rad/s²], > 0.
    k_brake : float or array_like, optional
        Velocity-loop gain of the barrier [N·m·s/rad], > 0. Give ``q_min``, ``q_max``, ``a_brake`` and
        ``k_brake`` all four or none (none: the thesis band only).
    stop_margin : float or array_like, optional
        Distance before the hard limit at which the barrier aims to stop [rad] (default 0).
    """

    def __init__(self, controller, lower, upper, kp, kd, q_min=None, q_max=None, a_brake=None, k_brake=None,
                 stop_margin=0.0):
        super().__init__(controller)
        n = self.n
        self.tau_avoid = self._add_output("tau_avoid", np.zeros(n))
        self.lower = as_vector("lower", lower, n, finite=False)
        self.upper = as_vector("upper", upper, n, finite=False)
        if np.any(np.isnan(self.lower)) or np.any(np.isnan(self.upper)) or np.any(~(self.lower < self.upper)):
            raise ValueError(f"thresholds must satisfy lower < upper per joint; got lower={self.lower}, "
                             f"upper={self.upper}")
        self.kp = joint_gain("kp", kp, n)
        self.kd = joint_gain("kd", kd, n, strict=False)
        given = [x is not None for x in (q_min, q_max, a_brake, k_brake)]
        if any(given) and not all(given):
            raise ValueError("the approach-speed barrier needs all of q_min, q_max, a_brake, k_brake (or none)")
        self.brake = all(given)
        if self.brake:
            margin = as_vector("stop_margin", stop_margin, n)
            if np.any(margin < 0):
                raise ValueError(f"stop_margin must be >= 0 rad; got {margin}")
            self.q_min = as_vector("q_min", q_min, n, finite=False) + margin
            self.q_max = as_vector("q_max", q_max, n, finite=False) - margin
            if np.any(np.isnan(self.q_min)) or np.any(~(self.q_min < self.q_max)):
                raise ValueError(f"need q_min + stop_margin < q_max - stop_margin; got {self.q_min}, {self.q_max}")
            self.a_brake = joint_gain("a_brake", a_brake, n)
            self.k_brake = joint_gain("k_brake", k_brake, n)
            self._2a = 2.0 * self.a_brake
        self.active = np.zeros(n, dtype=bool)
        self.braking = np.zeros(n, dtype=bool)
        self._lo = np.zeros(n)
        self._hi = np.zeros(n)
        self._va = np.zeros(n)

    @staticmethod
    def thresholds(q_min, q_max, band: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
        """Thresholds q_t: the limits moved inward by ``band`` × range (infinite limits stay infinite).

        Parameters
        ----------
        q_min, q_max : array_like
            Joint limits [rad].
        band : float, optional
            Share of the range, in [0, 0.5).

        Returns
        -------
        lower, upper : numpy.ndarray
            The thresholds [rad].
        """
        if not (math.isfinite(band) and 0.0 < band < 0.5):
            raise ValueError(f"band must be a fraction of the joint range in (0, 0.5); got {band!r}")
        lo, hi = np.asarray(q_min, float), np.asarray(q_max, float)
        width = np.where(np.isfinite(hi - lo), band * (hi - lo), 0.0)
        return lo + width, hi - width

    @classmethod
    def for_robot(cls, controller, robot, model=None, band: float = 0.05, kp=None, kd=None,
                  brake: bool = True):
        """The layer for a robot: its sidecar's ``presets.safety`` block, else the documented rule.

        The preset (``band``, ``lower``, ``upper``, ``kp``, ``kd``: thresholds [rad] and gains per joint) is used
        when ``band`` equals its ``band`` (default 0.05) and neither ``kp`` nor ``kd`` is given; otherwise
        thresholds ``band`` of the range inside the limits, k_p = 4 τ_max / band width and
        k_d = 2 ζ √(k_p m̂_ii), ζ = 0.3. The approach-speed barrier is added unless ``brake=False`` (the thesis law alone).

        Parameters
        ----------
        controller : gp_control.types.Controller
            The inner law this layer wraps.
        robot : robots.Robot
            Gives the limits, torque bounds and centre posture.
        model : robots.NominalModel, optional
            Gives the diagonal m̂_ii of the mass matrix at the centre posture (default: the robot's unperturbed
            model).
        band : float, optional
            Threshold band as a share of each joint's range.
        kp : float or array_like, optional
            Spring per joint (default k_p = 4 τ_max / band width).
        kd : float or array_like, optional
            Damper per joint (default k_d = 2 ζ √(k_p m̂_ii), ζ = 0.3).
        brake : bool, optional
            Whether to add the approach-speed barrier.

        Returns
        -------
        JointLimitAvoidance
            The configured layer.
        """
        if model is None:
            import robots

            model = robots.NominalModel(robot)
        m_ii = np.diag(model.mass_matrix(np.array(robot.q_center, dtype=float)))
        width = np.where(np.isfinite(robot.q_range), band * robot.q_range, 1.0)
        tau_max = np.where(np.isfinite(robot.tau_max) & (robot.tau_max > 0), robot.tau_max, 1.0)
        p = robot.extras.get("presets", {}).get("safety", {})
        if p and band == p.get("band", 0.05) and kp is None and kd is None:
            lower, upper, kp, kd = (as_vector(f"presets.safety.{k}", p[k], robot.n)
                                    for k in ("lower", "upper", "kp", "kd"))
        else:
            lower, upper = cls.thresholds(robot.q_min, robot.q_max, band)
            if kp is None:
                kp = 4.0 * tau_max / width                # k_p = 4 τ_max / band width
            kp = joint_gain("kp", kp, robot.n)
            if kd is None:
                kd = 2.0 * 0.3 * np.sqrt(kp * m_ii)       # k_d = 2 ζ √(k_p m_ii), ζ = 0.3
        if not brake:
            return cls(controller, lower, upper, kp, kd)
        return cls(controller, lower, upper, kp, kd, q_min=robot.q_min, q_max=robot.q_max,
                   a_brake=0.25 * tau_max / m_ii,         # a_b = ¼ τ_max / m̂_ii
                   k_brake=50.0 * m_ii,                   # k_b = 50 m̂_ii
                   stop_margin=0.5 * width)

    def compute(self, t: float, state: JointState, ref: Reference, out: np.ndarray) -> np.ndarray:
        """Write the torque command for time ``t`` into ``out`` and return it (:class:`~gp_control.types.Controller`).

        Parameters
        ----------
        t : float
            Time [s].
        state : JointState
            Estimated joint state (q̂, q̂̇).
        ref : Reference
            Desired q_d, q̇_d, q̈_d at ``t``.
        out : numpy.ndarray
            Output buffer of shape ``(n,)``, written in place.

        Returns
        -------
        numpy.ndarray
            ``out``, the torque command [N·m].
        """
        self.inner.compute(t, state, ref, out)
        check_vector("state.q", state.q, self.n)
        check_vector("state.v", state.v, self.n)
        lo, hi, ta = self._lo, self._hi, self.tau_avoid
        np.subtract(state.q, self.lower, out=lo)
        np.minimum(lo, 0.0, out=lo)                  # q − q_t,lo where below the lower threshold, else 0
        np.subtract(state.q, self.upper, out=hi)
        np.maximum(hi, 0.0, out=hi)                  # q − q_t,hi where above the upper threshold, else 0
        lo += hi
        np.not_equal(lo, 0.0, out=self.active)
        np.multiply(self.kp, lo, out=ta)
        np.negative(ta, out=ta)                      # −k_p (q − q_t)
        np.multiply(self.kd, state.v, out=hi)
        hi *= self.active
        ta -= hi                                     #   − k_d q̇ (inside the band only)
        if self.brake:
            va, v = self._va, state.v
            # toward the upper limit: d = q_max − q, excess = q̇ − √(2 a_b max(d, 0)) where > 0
            np.subtract(self.q_max, state.q, out=lo)
            np.maximum(lo, 0.0, out=lo)
            lo *= self._2a
            np.sqrt(lo, out=va)
            np.subtract(v, va, out=lo)
            np.maximum(lo, 0.0, out=lo)
            # toward the lower limit: d = q − q_min, excess = q̇ + √(2 a_b max(d, 0)) where < 0
            np.subtract(state.q, self.q_min, out=hi)
            np.maximum(hi, 0.0, out=hi)
            hi *= self._2a
            np.sqrt(hi, out=va)
            np.add(v, va, out=hi)
            np.minimum(hi, 0.0, out=hi)
            lo += hi
            np.not_equal(lo, 0.0, out=self.braking)
            lo *= self.k_brake
            ta -= lo                                 #   − k_b (q̇ ∓ v_allow) beyond the allowed speed
        out += ta                                    # τ = τ_c + τ_avoid
        return out


class TorqueSaturation(ControllerLayer):
    """Torque saturation τ = clip(τ_c, −τ_max, τ_max); raises ``FloatingPointError`` on a non-finite command.

    ``saturated`` (bool per joint) tells which entries were clipped in the last compute.

    Parameters
    ----------
    controller : gp_control.types.Controller
        The inner law this layer wraps.
    tau_max : float or array_like
        Bound per joint [N·m], >= 0 (0 for a passive joint, inf for unlimited).
    """

    def __init__(self, controller, tau_max):
        super().__init__(controller)
        tm = as_vector("tau_max", tau_max, self.n, finite=False)
        if np.any(np.isnan(tm)) or np.any(tm < 0):
            raise ValueError(f"tau_max must be >= 0 per joint (inf allowed); got {tm}")
        self.tau_max = tm
        self._lo = -tm
        self.saturated = np.zeros(self.n, dtype=bool)
        self._raw = np.zeros(self.n)

    @classmethod
    def for_robot(cls, controller, robot):
        """The layer with the robot's torque limits (0 on passive joints).

        Parameters
        ----------
        controller : gp_control.types.Controller
            The inner law this layer wraps.
        robot : robots.Robot
            Gives ``tau_max`` and ``actuated``.

        Returns
        -------
        TorqueSaturation
            The configured layer.
        """
        return cls(controller, np.where(robot.actuated, robot.tau_max, 0.0))

    def compute(self, t: float, state: JointState, ref: Reference, out: np.ndarray) -> np.ndarray:
        """Write the torque command for time ``t`` into ``out`` and return it (:class:`~gp_control.types.Controller`).

        Parameters
        ----------
        t : float
            Time [s].
        state : JointState
            Estimated joint state (q̂, q̂̇).
        ref : Reference
            Desired q_d, q̇_d, q̈_d at ``t``.
        out : numpy.ndarray
            Output buffer of shape ``(n,)``, written in place.

        Returns
        -------
        numpy.ndarray
            ``out``, the torque command [N·m].
        """
        self.inner.compute(t, state, ref, self._raw)
        if not math.isfinite(float(np.add.reduce(self._raw))):
            raise FloatingPointError(f"controller {type(self.inner).__name__} produced a non-finite torque "
                                     f"{self._raw}; refusing to send it")
        np.clip(self._raw, self._lo, self.tau_max, out=out)   # τ = sat(τ_c)
        np.not_equal(out, self._raw, out=self.saturated)
        return out
