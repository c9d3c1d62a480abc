r"""The true plant: a MuJoCo simulation of a :class:`~robots.Robot` that the controller can only read through
quantized encoders.

One control period ``dt`` (default 1 ms) is integrated in ``substeps`` MuJoCo steps (default 4, RK4). The
torque command is zero-order held over the period and saturated at the robot's limits (passive joints get 0).
Friction (:mod:`robots.friction`) is written as a generalized force with known parameters, re-evaluated at every
substep from the current velocity — MuJoCo's ``frictionloss`` constraint is not used: its implicit, solver-made
forces interact badly with exact friction compensation in closed loop and keep the truth hidden from tests.
Explicit friction is stable only while h·k/m (k = b + f_s/v_ε the law's steepest slope, m the joint's apparent
inertia, smallest over home and 64 sampled postures, h the substep) stays inside RK4's stability region; a joint
above :data:`~robots.implicit_friction.STIFFNESS_BOUND` (a light wrist of a vendor URDF with 1 N·m of Coulomb
friction) gets its dissipative friction as a backward-Euler force held over each substep instead
(:mod:`robots.implicit_friction`; ``friction_integration="auto"``). ``friction_stiffness`` and
``friction_implicit`` say which joints and why; on every shipped robot no joint qualifies and the step is the
explicit one, bit for bit.
Reflected rotor inertia enters as MuJoCo ``armature`` (added to the diagonal of M). MuJoCo loads the robot's
cleaned URDF text (``Robot.urdf``, the one the nominal model loads too; see :mod:`robots.urdf`), or an MJCF file.

Encoder model (what :meth:`Plant.read` returns, the only thing the controller side sees):

.. math:: q_{meas} = \Delta\,\mathrm{round}(q / \Delta) + \nu,\qquad \Delta = 2\pi / N_{counts},\quad
          \nu \sim \mathcal N(0, \sigma^2)

Truth accessors (``q_true``, ``v_true``, ``a_true``, ``tau_applied``, ``tau_friction``, :meth:`energy`) exist for
tests and metrics only. ``a_true`` is q̈ at the start of the period under the held torque: the acceleration the
learning targets refer to.

A payload (point mass with a small sphere inertia) can be attached to the end-effector body at any time with
:meth:`set_payload`; the experiment runner calls it at the scheduled time (components never read a clock).
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from gp_control.validation import as_vector, check_vector
from robots.friction import FrictionKernel
from robots.implicit_friction import STIFFNESS_BOUND, ImplicitFriction, friction_stiffness
from robots.mujoco_model import INTEGRATORS, compile_model
from robots.robot import FrictionParams, Robot

__all__ = ["Plant", "INTEGRATORS"]

_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)
_POSTURES = 64   # sampled postures of the friction-stiffness check (besides home)

_INTEGRATORS = INTEGRATORS  # TEMPORARY: robots/elastic.py still imports the private name (its owner switches)


class Plant:
    """MuJoCo plant with friction, armature, torque saturation, quantized encoders and a payload.

    Parameters
    ----------
    robot : Robot
        The robot description.
    dt : float, optional
        Control period [s], in (0, 0.1].
    substeps : int, optional
        MuJoCo steps of ``dt / substeps`` each per control period.
    friction : {"default", None} or FrictionParams, optional
        ``"default"`` (the robot's documented values), ``None`` (frictionless) or a
        :class:`~robots.FrictionParams`.
    armature : "default" or array_like, optional
        ``"default"`` (the robot's), or a per-joint vector [kg·m²].
    counts_per_rev : int, optional
        Encoder resolution (default: the robot's); ``None``/``0`` with ``quantize=False`` reads exact.
    encoder_noise : float, optional
        Standard deviation of additive Gaussian encoder noise [rad].
    quantize : bool, optional
        Whether :meth:`read` rounds to encoder counts.
    integrator : {"RK4", "Euler", "implicitfast"}, optional
        ``"RK4"`` (default), ``"Euler"`` (semi-implicit) or ``"implicitfast"``.
    joint_limits : bool, optional
        Whether MuJoCo enforces the joint position limits.
    seed : int, optional
        Seed of the encoder-noise generator; :meth:`reset` restores it, so runs are reproducible.
    friction_integration : {"auto", "explicit", "implicit"}, optional
        ``"auto"`` (default: implicit on the joints whose h·k/m exceeds
        :data:`~robots.implicit_friction.STIFFNESS_BOUND`, explicit elsewhere), ``"explicit"`` (every joint, the
        earlier plant) or ``"implicit"`` (every joint with friction).
    """

    def __init__(self, robot: Robot, dt: float = 1e-3, substeps: int = 4, *, friction="default",
                 armature="default", counts_per_rev: int | None = None, encoder_noise: float = 0.0,
                 quantize: bool = True, integrator: str = "RK4", joint_limits: bool = True, seed: int = 0,
                 friction_integration: str = "auto"):
        if not isinstance(robot, Robot):
            raise TypeError(f"robot must be a robots.Robot; got {type(robot).__name__}")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0 < dt <= 0.1):
            raise ValueError(f"dt must be a control period in (0, 0.1] s; got {dt!r}")
        if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1; got {substeps!r}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}; got {integrator!r}")
        if friction_integration not in ("auto", "explicit", "implicit"):
            raise ValueError("friction_integration must be 'auto', 'explicit' or 'implicit'; "
                             f"got {friction_integration!r}")
        if not (math.isfinite(encoder_noise) and encoder_noise >= 0):
            raise ValueError(f"encoder_noise must be a standard deviation >= 0 [rad]; got {encoder_noise!r}")
        self.robot = robot
        self.n = n = robot.n
        self.dt = float(dt)
        self.substeps = int(substeps)
        if friction == "default":
            friction = robot.friction
        elif friction is None:
            friction = FrictionParams.zero(n)
        elif not isinstance(friction, FrictionParams):
            raise TypeError(f"friction must be 'default', None or a FrictionParams; got {friction!r}")
        if friction.n != n:
            raise ValueError(f"friction has {friction.n} joints; robot {robot.name} has {n}")
        self.friction = friction
        self.armature = np.array(robot.armature if isinstance(armature, str) and armature == "default"
                                 else as_vector("armature", armature, n))
        if np.any(self.armature < 0):
            raise ValueError(f"armature must be >= 0; got {self.armature}")
        cpr = robot.counts_per_rev if counts_per_rev is None else counts_per_rev
        if quantize and (not isinstance(cpr, (int, np.integer)) or cpr < 2):
            raise ValueError(f"counts_per_rev must be an integer >= 2; got {cpr!r}")
        self.counts_per_rev = int(cpr) if quantize else None
        self.resolution = 2 * math.pi / cpr if quantize else 0.0   # Δ [rad]
        self.encoder_noise = float(encoder_noise)
        self.seed = int(seed)

        self.model, self._payload_body = compile_model(robot, self.armature, self.dt / self.substeps,
                                                     INTEGRATORS[integrator], joint_limits)
        self.data = mujoco.MjData(self.model)
        self._friction = FrictionKernel(friction)
        self._has_friction = not friction.is_zero
        self._tau_cmd = np.zeros(n)        # last valid command (saturated)
        self._tau_f = np.zeros(n)          # friction at the last substep
        self._a = np.zeros(n)              # q̈ at the start of the last period
        self._noise = np.zeros(n)
        self._tau_lo = -np.array(robot.tau_max)
        self._tau_hi = np.array(robot.tau_max)
        self._payload_mass = 0.0
        self._rng = np.random.default_rng(self.seed)
        self._implicit = None
        self.reset()
        self._setup_friction_integration(friction_integration)

    def _setup_friction_integration(self, mode: str) -> None:
        """Pick the joints whose friction is integrated implicitly: h·k/m at its largest over the home posture and
        ``_POSTURES`` postures drawn uniformly inside the limits (fixed seed; ±π where a joint is unbounded) —
        the apparent inertia of a wrist changes several-fold with the arm's configuration."""
        h, f = self.dt / self.substeps, self.friction
        stiff = friction_stiffness(f, self.mass_matrix_true(), h)
        if not f.is_zero:
            d, M = mujoco.MjData(self.model), np.zeros((self.n, self.n))
            lo = np.where(np.isfinite(self.robot.q_min), self.robot.q_min, -math.pi)
            hi = np.where(np.isfinite(self.robot.q_max), self.robot.q_max, math.pi)
            for q in np.random.default_rng(0).uniform(lo, hi, size=(_POSTURES, self.n)):
                d.qpos[:] = q
                mujoco.mj_forward(self.model, d)
                mujoco.mj_fullM(self.model, d, M)
                np.maximum(stiff, friction_stiffness(f, M, h), out=stiff)
        self.friction_stiffness = stiff                    # h·k/m per joint, worst posture
        has = (f.viscous > 0) | (f.static > 0)
        mask = {"explicit": np.zeros(self.n, bool), "implicit": has,
                "auto": has & (self.friction_stiffness > STIFFNESS_BOUND)}[mode]
        self.friction_implicit = mask
        mask.setflags(write=False)
        if not mask.any():
            return
        keep = (~mask).astype(float)
        self._friction = FrictionKernel(FrictionParams.create(self.n, f.viscous * keep, f.coulomb * keep,
                                                              f.static * keep, f.v_stribeck, f.v_smooth))
        self._friction_full = FrictionKernel(f)
        self._implicit = ImplicitFriction(f, mask, h)
        self._tau_fe = np.zeros(self.n)                # explicit part (other joints + Stribeck remainder)
        self._tau_fr = np.zeros(self.n)
        self._tau_fi = np.zeros(self.n)                # implicit part

    # ------------------------------------------------------------------------------------------ lifecycle
    def reset(self, q0=None, v0=None) -> None:
        """Set the state (default: home posture at rest), zero the command, detach the payload, reseed noise.

        Parameters
        ----------
        q0 : array_like, optional
            Initial joint positions [rad] (default: the robot's home posture).
        v0 : array_like, optional
            Initial joint velocities [rad/s] (default: zero).
        """
        q0 = np.array(self.robot.q_home) if q0 is None else as_vector("q0", q0, self.n)
        v0 = np.zeros(self.n) if v0 is None else as_vector("v0", v0, self.n)
        lo, hi = self.robot.q_min, self.robot.q_max
        if np.any(q0 < lo) or np.any(q0 > hi):
            j = int(np.flatnonzero((q0 < lo) | (q0 > hi))[0])
            raise ValueError(f"q0[{j}] = {q0[j]:.4g} rad is outside joint {self.robot.joint_names[j]!r}'s limits "
                             f"[{lo[j]:.4g}, {hi[j]:.4g}]")
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q0
        self.data.qvel[:] = v0
        self._tau_cmd[:] = 0.0
        self.set_payload(0.0)
        self._rng = np.random.default_rng(self.seed)
        mujoco.mj_forward(self.model, self.data)
        self._a[:] = self.data.qacc

    # ------------------------------------------------------------------------------------------ controller side
    def read(self, out: np.ndarray | None = None) -> np.ndarray:
        """Encoder positions: quantized truth plus configured noise. The only measurement the controller gets.

        Parameters
        ----------
        out : numpy.ndarray, optional
            Output buffer of shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            Measured joint positions, shape ``(n,)`` [rad].
        """
        if out is None:
            out = np.empty(self.n)
        q = self.data.qpos
        if self.resolution > 0:
            np.divide(q, self.resolution, out=out)
            np.rint(out, out=out)
            np.multiply(out, self.resolution, out=out)       # Δ round(q / Δ)
        else:
            np.copyto(out, q)
        if self.encoder_noise > 0:
            self._rng.standard_normal(out=self._noise)
            self._noise *= self.encoder_noise
            out += self._noise                               # + ν
        return out

    def write(self, tau: np.ndarray) -> None:
        """Hold ``tau`` for the next period, saturated at ±tau_max.

        NaN/Inf or a wrong shape raise ``ValueError`` and the previous command stays in place (it never reaches
        the simulator).

        Parameters
        ----------
        tau : numpy.ndarray
            Commanded joint torques, shape ``(n,)`` [N·m]; passive joints get 0.
        """
        check_vector("tau", tau, self.n)
        np.minimum(tau, self._tau_hi, out=self._tau_cmd)            # ufuncs, not np.clip's Python wrapper
        np.maximum(self._tau_cmd, self._tau_lo, out=self._tau_cmd)

    def advance(self) -> None:
        """Integrate one control period."""
        if self._implicit is not None:
            self._advance_split()
            return
        m, d = self.model, self.data
        applied = d.qfrc_applied
        if self._has_friction:
            self._friction(d.qvel, self._tau_f)
            np.add(self._tau_cmd, self._tau_f, out=applied)
        else:
            np.copyto(applied, self._tau_cmd)
        mujoco.mj_forward(m, d)
        np.copyto(self._a, d.qacc)
        for i in range(self.substeps):
            if i and self._has_friction:
                self._friction(d.qvel, self._tau_f)
                np.add(self._tau_cmd, self._tau_f, out=applied)
            mujoco.mj_step(m, d)
        self._check_finite()

    def _advance_split(self) -> None:
        """One period with implicit friction on ``friction_implicit`` joints: each substep solves the
        backward-Euler friction τ_I(u) (:meth:`robots.implicit_friction.ImplicitFriction.solve`) and holds it,
        with the command and the explicit friction, over the MuJoCo step. ``a_true`` uses the whole law at the
        period's start, as on the explicit path; ``tau_friction`` is the explicit part plus τ_I(u)."""
        m, d, imp, applied = self.model, self.data, self._implicit, self.data.qfrc_applied
        self._friction_full(d.qvel, self._tau_f)
        np.add(self._tau_cmd, self._tau_f, out=applied)
        mujoco.mj_forward(m, d)
        np.copyto(self._a, d.qacc)
        for _ in range(self.substeps):
            self._friction(d.qvel, self._tau_fe)
            imp.stribeck_remainder(d.qvel, self._tau_fr)
            np.add(self._tau_fe, self._tau_fr, out=self._tau_fe)
            np.add(self._tau_cmd, self._tau_fe, out=applied)
            mujoco.mj_forward(m, d)                       # a₀ and M under every force but the implicit one
            imp.solve(m, d, self._tau_fi)
            np.add(applied, self._tau_fi, out=applied)    # held over the step, as the command is
            mujoco.mj_step(m, d)
            np.add(self._tau_fe, self._tau_fi, out=self._tau_f)
        self._check_finite()

    def _check_finite(self) -> None:
        """Raise ``FloatingPointError`` on a non-finite state, or when MuJoCo met a non-finite or huge q̈ in this
        period (it then resets the state to the model's q0 and goes on as if nothing happened)."""
        d = self.data
        if d.warning[_BADQACC].number:
            raise FloatingPointError(f"simulation diverged: MuJoCo met a non-finite or huge acceleration at dof "
                                     f"{d.warning[_BADQACC].lastinfo} and reset the state; reduce dt or the gains")
        if not (math.isfinite(d.qpos.sum()) and math.isfinite(d.qvel.sum())):
            raise FloatingPointError(f"simulation diverged (q={d.qpos}, v={d.qvel}); reduce dt or the gains")

    # ------------------------------------------------------------------------------------------ payload
    def set_payload(self, mass: float, offset=(0.0, 0.0, 0.0), radius: float = 0.03) -> None:
        """Attach a point-like payload (solid sphere of ``radius``) at ``offset`` from the end effector; 0 detaches.

        Parameters
        ----------
        mass : float
            Payload mass [kg], >= 0.
        offset : array_like, optional
            Position of its centre in the end-effector body frame [m], shape ``(3,)``.
        radius : float, optional
            Radius of the solid sphere that gives its inertia [m].
        """
        if not (math.isfinite(mass) and mass >= 0):
            raise ValueError(f"payload mass must be >= 0 kg; got {mass!r}")
        off = as_vector("payload offset", offset, 3)
        b = self._payload_body
        self.model.body_mass[b] = mass
        self.model.body_ipos[b] = off
        self.model.body_inertia[b] = 0.4 * mass * radius * radius
        self._payload_mass = float(mass)

    @property
    def payload_mass(self) -> float:
        """Mass of the attached payload [kg] (0 when none)."""
        return self._payload_mass

    # ------------------------------------------------------------------------------------------ truth (tests, metrics)
    @property
    def q_true(self) -> np.ndarray:
        """True joint positions [rad] (a copy; tests and metrics only)."""
        return self.data.qpos.copy()

    @property
    def v_true(self) -> np.ndarray:
        """True joint velocities [rad/s] (a copy; tests and metrics only)."""
        return self.data.qvel.copy()

    @property
    def a_true(self) -> np.ndarray:
        """True q̈ at the start of the last integrated period (after :meth:`reset`: at rest under zero torque)."""
        return self._a.copy()

    @property
    def tau_applied(self) -> np.ndarray:
        """The saturated torque command held over the current period."""
        return self._tau_cmd.copy()

    @property
    def tau_friction(self) -> np.ndarray:
        """Friction generalized force at the last substep [N·m] (a copy; tests and metrics only)."""
        return self._tau_f.copy()

    def truth_into(self, q: np.ndarray | None = None, v: np.ndarray | None = None, a: np.ndarray | None = None,
                   tau: np.ndarray | None = None) -> None:
        """Copy truth into caller buffers (the recorder's allocation-free path); ``None`` skips a part.

        Parameters
        ----------
        q : numpy.ndarray, optional
            Buffer ``(n,)`` for the current true positions.
        v : numpy.ndarray, optional
            Buffer ``(n,)`` for the current true velocities.
        a : numpy.ndarray, optional
            Buffer ``(n,)`` for q̈ at the start of the last period (as :attr:`a_true`).
        tau : numpy.ndarray, optional
            Buffer ``(n,)`` for the saturated command held over the current period (as :attr:`tau_applied`).
        """
        if q is not None:
            np.copyto(q, self.data.qpos)
        if v is not None:
            np.copyto(v, self.data.qvel)
        if a is not None:
            np.copyto(a, self._a)
        if tau is not None:
            np.copyto(tau, self._tau_cmd)

    def energy(self) -> tuple[float, float]:
        """Kinetic and potential energy of the plant [J], armature included in the kinetic part.

        Returns
        -------
        tuple of float
            ``(kinetic, potential)`` [J].
        """
        mujoco.mj_forward(self.model, self.data)
        return float(self.data.energy[1]), float(self.data.energy[0])

    def mass_matrix_true(self) -> np.ndarray:
        """MuJoCo's joint-space inertia matrix at the current true state (armature included).

        Returns
        -------
        numpy.ndarray
            M(q), shape ``(n, n)`` [kg·m²].
        """
        M = np.zeros((self.n, self.n))
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_fullM(self.model, self.data, M)
        return M

    def inverse_dynamics_true(self, q, v, a) -> np.ndarray:
        """MuJoCo's inverse dynamics at (q, q̇, q̈) without friction (for cross-engine tests); state is restored.

        Parameters
        ----------
        q : array_like
            Joint positions, shape ``(n,)`` [rad].
        v : array_like
            Joint velocities, shape ``(n,)`` [rad/s].
        a : array_like
            Joint accelerations, shape ``(n,)`` [rad/s²].

        Returns
        -------
        numpy.ndarray
            Joint torques, shape ``(n,)`` [N·m], armature included, friction excluded.
        """
        q = as_vector("q", q, self.n)
        v = as_vector("v", v, self.n)
        a = as_vector("a", a, self.n)
        d = mujoco.MjData(self.model)
        d.qpos[:] = q
        d.qvel[:] = v
        d.qacc[:] = a
        mujoco.mj_inverse(self.model, d)
        return d.qfrc_inverse.copy()

    def __repr__(self) -> str:
        implicit = f", implicit friction on {int(self.friction_implicit.sum())}" if self._implicit else ""
        return (f"Plant({self.robot.name}, dt={self.dt}, substeps={self.substeps}, "
                f"counts_per_rev={self.counts_per_rev}, friction={'off' if self.friction.is_zero else 'on'}{implicit})")
