r"""Actuator faults of the plant, by composition: a control delay and additive torque noise.

Each fault is a wrapper around a plant (a :class:`~robots.Plant` or another wrapper) that forwards, explicitly,
every method and attribute the runner and the estimators use (``reset``, ``read``, ``write``, ``advance``,
``truth_into``, ``set_payload``, ``robot``, ``n``, ``dt``, ``counts_per_rev``, ``encoder_noise``, …) and changes
only what happens to the torque command on its way to the motors. They stack:
``ControlDelay(TorqueNoise(plant, σ), d)`` delays the command by ``d`` periods and then adds the noise at the
moment it is applied (the order used by ``gpc sim``).

Control delay of ``d`` steps: the command written at step k is applied over period k + d,

.. math:: \tau_{applied,k} = \mathrm{sat}(\tau_{k-d}),\qquad \tau_{k-d} = 0 \text{ for } k < d

(before the first command reaches the motors they apply no torque, as the plant does after ``reset``).

Torque noise: a zero-mean Gaussian disturbance is added to every command before the plant's saturation,

.. math:: \tau_{applied,k} = \mathrm{sat}(\tau_k + \sigma\,\nu_k),\qquad \nu_k \sim \mathcal N(0, I)

so the motors never exceed their limits and passive joints still get 0. The generator is seeded and
:meth:`TorqueNoise.reset` restores it (a run is reproducible from its seed, like the encoder noise).

These are the actuator-side robustness tests of the double_pendulum benchmark (Wiebe et al., "Open Source
Dual-Purpose Acrobot and Pendubot Platform", IEEE Robotics & Automation Magazine: torque noise, time delay); the
measurement-side ones (encoder resolution and noise) are options of :class:`~robots.Plant` itself.
"""
from __future__ import annotations

import numpy as np

from gp_control.validation import check_vector

__all__ = ["PlantWrapper", "ControlDelay", "TorqueNoise"]


class PlantWrapper:
    """Forwards the plant interface to ``inner``.

    Explicitly: no ``__getattr__``, so what a wrapper offers is written here. Subclasses change :meth:`write`
    (and :meth:`reset` if they hold state).

    Parameters
    ----------
    plant : robots.Plant or PlantWrapper
        The plant (or wrapper) that receives the commands.
    """

    def __init__(self, plant):
        for name in ("reset", "read", "write", "advance", "truth_into"):
            if not callable(getattr(plant, name, None)):
                raise TypeError(f"plant must implement reset/read/write/advance/truth_into; "
                                f"{type(plant).__name__} has no {name}()")
        self.inner = plant

    # ------------------------------------------------------------------ description (read-only)
    @property
    def robot(self):
        """The inner plant's robot."""
        return self.inner.robot

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.inner.n

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.inner.dt

    @property
    def counts_per_rev(self):
        """Encoder resolution of the inner plant."""
        return self.inner.counts_per_rev

    @property
    def resolution(self) -> float:
        """Encoder quantum Δ [rad] of the inner plant."""
        return self.inner.resolution

    @property
    def encoder_noise(self) -> float:
        """Encoder noise standard deviation [rad] of the inner plant."""
        return self.inner.encoder_noise

    @property
    def friction(self):
        """The inner plant's friction parameters."""
        return self.inner.friction

    # ------------------------------------------------------------------ lifecycle and controller side
    def reset(self, q0=None, v0=None) -> None:
        """Reset the inner plant.

        Parameters
        ----------
        q0 : array_like, optional
            Initial joint positions [rad] (default: the home posture).
        v0 : array_like, optional
            Initial joint velocities [rad/s] (default: zero).
        """
        self.inner.reset(q0, v0)

    def read(self, out=None):
        """Encoder positions of the inner plant.

        Parameters
        ----------
        out : numpy.ndarray, optional
            Output buffer of shape ``(n,)``.

        Returns
        -------
        numpy.ndarray
            Measured joint positions [rad].
        """
        return self.inner.read(out)

    def write(self, tau) -> None:
        """Pass the command to the inner plant.

        Parameters
        ----------
        tau : numpy.ndarray
            Commanded joint torques, shape ``(n,)`` [N·m].
        """
        self.inner.write(tau)

    def advance(self) -> None:
        """Integrate one control period of the inner plant."""
        self.inner.advance()

    def set_payload(self, mass: float, offset=(0.0, 0.0, 0.0), radius: float = 0.03) -> None:
        """Attach a payload to the inner plant (see :meth:`robots.Plant.set_payload`).

        Parameters
        ----------
        mass : float
            Payload mass [kg], >= 0.
        offset : array_like, optional
            Position in the end-effector frame [m].
        radius : float, optional
            Radius of the solid sphere that gives its inertia [m].
        """
        self.inner.set_payload(mass, offset, radius)

    @property
    def payload_mass(self) -> float:
        """Mass of the attached payload [kg]."""
        return self.inner.payload_mass

    # ------------------------------------------------------------------ truth (tests, metrics)
    def truth_into(self, q=None, v=None, a=None, tau=None) -> None:
        """Copy the inner plant's truth into caller buffers (see :meth:`robots.Plant.truth_into`).

        Parameters
        ----------
        q : numpy.ndarray, optional
            Buffer for the true positions.
        v : numpy.ndarray, optional
            Buffer for the true velocities.
        a : numpy.ndarray, optional
            Buffer for the true accelerations.
        tau : numpy.ndarray, optional
            Buffer for the held torque.
        """
        self.inner.truth_into(q=q, v=v, a=a, tau=tau)

    @property
    def q_true(self):
        """True joint positions [rad] (tests and metrics only)."""
        return self.inner.q_true

    @property
    def v_true(self):
        """True joint velocities [rad/s] (tests and metrics only)."""
        return self.inner.v_true

    @property
    def a_true(self):
        """True q̈ at the start of the last period [rad/s²] (tests and metrics only)."""
        return self.inner.a_true

    @property
    def tau_applied(self):
        """The saturated torque the inner plant holds over the current period [N·m]."""
        return self.inner.tau_applied

    def energy(self):
        """Kinetic and potential energy of the inner plant [J].

        Returns
        -------
        tuple of float
            ``(kinetic, potential)`` [J].
        """
        return self.inner.energy()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.inner!r})"


class ControlDelay(PlantWrapper):
    """The command reaches the motors ``steps`` control periods after it is written (a FIFO of commands).

    Parameters
    ----------
    plant : robots.Plant or PlantWrapper
        The plant (or wrapper) that receives the commands.
    steps : int
        Delay d >= 0 in control periods (0: pass-through).
    hold_first : bool, optional
        What the motors get before the first command arrives: zero torque (default; a robustness fault), or
        the first command written after :meth:`reset`, as a drive that held it before the start (an unmodeled
        latency of a trial that starts at rest, e.g. the ILC experiment).
    """

    def __init__(self, plant, steps: int, hold_first: bool = False):
        super().__init__(plant)
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
            raise ValueError(f"delay steps must be an integer >= 0; got {steps!r}")
        self.steps = int(steps)
        self.hold_first = bool(hold_first)
        self._fifo = np.zeros((max(self.steps, 1), plant.n))   # row i: the command written d writes ago
        self._head = 0
        self._primed = False
        self._out = np.zeros(plant.n)

    @property
    def delay(self) -> float:
        """The delay d · dt [s]."""
        return self.steps * self.dt

    def reset(self, q0=None, v0=None) -> None:
        """Reset the plant and empty the FIFO.

        Parameters
        ----------
        q0 : array_like, optional
            Initial joint positions [rad] (default: the home posture).
        v0 : array_like, optional
            Initial joint velocities [rad/s] (default: zero).
        """
        self.inner.reset(q0, v0)
        self._fifo[:] = 0.0
        self._head = 0
        self._primed = False

    def write(self, tau) -> None:
        """Queue ``tau`` (checked now: NaN/Inf never enter the queue) and send the command of d periods ago.

        Parameters
        ----------
        tau : numpy.ndarray
            Commanded joint torques, shape ``(n,)`` [N·m].
        """
        check_vector("tau", tau, self.n)
        if self.steps == 0:
            self.inner.write(tau)
            return
        if self.hold_first and not self._primed:
            self._fifo[:] = tau
        self._primed = True
        row = self._fifo[self._head]
        np.copyto(self._out, row)            # τ_{k−d}
        np.copyto(row, tau)                  # τ_k waits d periods
        self._head = (self._head + 1) % self.steps
        self.inner.write(self._out)

    def __repr__(self) -> str:
        return f"ControlDelay({self.inner!r}, steps={self.steps}, hold_first={self.hold_first})"


class TorqueNoise(PlantWrapper):
    """Additive Gaussian noise of standard deviation ``std`` [N·m] on every command, before saturation.

    Parameters
    ----------
    plant : robots.Plant or PlantWrapper
        The plant (or wrapper) that receives the commands.
    std : float or array_like
        Standard deviation σ >= 0 [N·m], one value for every joint or one per joint.
    seed : int or tuple of int, optional
        Seed of the generator (as ``numpy.random.default_rng`` takes it); :meth:`reset` restores it. Give it
        a stream distinct from the plant's encoder noise (``gpc sim`` uses ``(seed, 1)`` next to the plant's
        ``seed``).
    """

    def __init__(self, plant, std, seed=0):
        super().__init__(plant)
        s = np.array(np.broadcast_to(np.asarray(std, dtype=float), (plant.n,)))
        if not (np.all(np.isfinite(s)) and np.all(s >= 0)):
            raise ValueError(f"torque noise std must be >= 0 N·m and finite (scalar or one per joint); got {std!r}")
        seeds = seed if isinstance(seed, tuple) else (seed,)
        if not all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) and x >= 0 for x in seeds):
            raise ValueError(f"seed must be an integer >= 0 or a tuple of them; got {seed!r}")
        self.std = s
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._nu = np.zeros(plant.n)
        self._out = np.zeros(plant.n)

    def reset(self, q0=None, v0=None) -> None:
        """Reset the plant and reseed the noise (a run is reproducible).

        Parameters
        ----------
        q0 : array_like, optional
            Initial joint positions [rad] (default: the home posture).
        v0 : array_like, optional
            Initial joint velocities [rad/s] (default: zero).
        """
        self.inner.reset(q0, v0)
        self._rng = np.random.default_rng(self.seed)

    def write(self, tau) -> None:
        """Add a noise draw to ``tau`` (checked first: NaN/Inf are refused) and pass it on.

        Parameters
        ----------
        tau : numpy.ndarray
            Commanded joint torques, shape ``(n,)`` [N·m].
        """
        check_vector("tau", tau, self.n)
        self._rng.standard_normal(out=self._nu)   # ν ~ N(0, I)
        np.multiply(self._nu, self.std, out=self._nu)
        np.add(tau, self._nu, out=self._out)       # τ + σ ν (the plant saturates)
        self.inner.write(self._out)

    def __repr__(self) -> str:
        std = self.std[0] if np.all(self.std == self.std[0]) else self.std
        return f"TorqueNoise({self.inner!r}, std={std!r})"
