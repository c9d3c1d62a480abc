r"""The observation model of dynamic identification: joint-torque regressor plus friction columns, stacked.

Per sample (q, q̇, q̈) the commanded joint torque is linear in the standard parameters θ:

.. math::
    \tau = Y(q,\dot q,\ddot q)\,\pi + \mathrm{diag}(\ddot q)\,I_a + \mathrm{diag}(\dot q)\,f_v
         + \mathrm{diag}(\tanh(\dot q / v_\epsilon))\,f_c
         \;[\, + \mathrm{diag}(e^{-(\dot q/v_s)^2}\tanh(\dot q/v_\epsilon))\,(f_s - f_c)\,]

θ = [π_1 … π_n (10 per body: m, m c, I about the joint frame origin — :mod:`robots.inertia`), armature I_a,
viscous f_v, Coulomb f_c (, Stribeck excess f_s − f_c)], one of each per joint. The first two blocks are
Pinocchio's ``computeJointTorqueRegressor`` and the armature columns (``robots.NominalModel.regressor``); the
rest mirror the plant's friction law (:mod:`robots.friction`) with the sign convention of a torque the motors
must supply (friction opposes motion, so the command includes +f_v q̇ + f_c tanh(q̇/v_ε) …).

The Coulomb column. The plant smooths sign(q̇) by tanh(q̇/v_ε) (v_ε = 0.01 rad/s on the shipped robots); the
column uses the same tanh with the robot's documented v_ε (``robot.friction.v_smooth``: a data-sheet fact of
the friction law, not of its magnitudes). With estimated velocities the difference from sign(q̇) is confined to
|q̇| < 3 v_ε = 0.03 rad/s (1.4–7 % of the samples of the study's optimized excitations: reversals and the
rest points between periods); there it avoids the ±f_c jumps that a velocity estimate of the wrong sign would
put into the regression.

The Stribeck term. The plant's friction adds (f_s − f_c) e^{−(q̇/v_s)²} tanh(q̇/v_ε) (v_s = 0.05 rad/s): extra
torque only near velocity reversals. Without its column (the default, the issue's viscous + Coulomb model) the
fit absorbs it into f_c and f_v (``gpc run identification``, ``friction``: Coulomb −0.5 … +3.4 % of the
plant's f_c, viscous 0 … 7 % low); the residual is a short pulse at each reversal, which is what the
identified model then mispredicts (in the study the Stribeck-column model's per-joint tracking MSE is 1× to
3,000× lower, median 3.5× on the iiwa and 9× on the WAM). ``stribeck=True`` adds the column with v_s fixed at the robot's documented value (the model is
then exactly the plant's and noise-free data recover every base parameter, see the tests).

Rows are stacked sample-major: row ``k n + i`` is joint i at sample k (so ``rows % n`` is the joint).

References: Atkeson, An, Hollerbach, IJRR 1986 (linearity in the inertial parameters); Swevers et al.,
IEEE T-RA 13(5) 1997 (friction in the identification model); Armstrong-Hélouvry et al., Automatica 1994
(Stribeck curve).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from gp_control.validation import as_matrix, as_vector

__all__ = ["ObservationModel", "INERTIAL_NAMES"]

#: Names of the 10 inertial parameters of one body (Pinocchio's order, about the joint frame origin).
INERTIAL_NAMES = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


class ObservationModel:
    """Regressor of a robot's rigid-body model plus armature and friction columns (see module docstring).

    Attributes: ``n`` joints, ``p`` parameters, ``names`` (p,), ``blocks`` name -> slice of θ.

    Parameters
    ----------
    model : robots.NominalModel
        Only its kinematics enter the regressor (any perturbed copy gives the same Y); its robot supplies
        v_ε (and v_s with ``stribeck=True``).
    stribeck : bool, optional
        Add the Stribeck column (v_s = ``robot.friction.v_stribeck``).
    v_smooth : float or array_like, optional
        Override v_ε of the Coulomb column [rad/s] (default: the robot's).
    """

    def __init__(self, model, *, stribeck: bool = False, v_smooth=None):
        for attr in ("model", "data", "robot", "n"):
            if not hasattr(model, attr):
                raise TypeError(f"model must be a robots.NominalModel; got {type(model).__name__}")
        self.nominal = model
        self.robot = model.robot
        self.n = n = int(model.n)
        fr = self.robot.friction
        self.v_smooth = as_vector("v_smooth", fr.v_smooth if v_smooth is None else v_smooth, n)
        if np.any(self.v_smooth <= 0):
            raise ValueError(f"v_smooth must be > 0 rad/s per joint; got {self.v_smooth}")
        self.stribeck = bool(stribeck)
        self.v_stribeck = np.array(fr.v_stribeck, dtype=float) if self.stribeck else None
        self._pin_model = model.model.copy()      # own structure + data: the caller's model is never touched
        self._pin_data = self._pin_model.createData()
        blocks = {"inertial": slice(0, 10 * n), "armature": slice(10 * n, 11 * n),
                  "viscous": slice(11 * n, 12 * n), "coulomb": slice(12 * n, 13 * n)}
        if self.stribeck:
            blocks["stribeck"] = slice(13 * n, 14 * n)
        self.blocks = blocks
        self.p = (14 if self.stribeck else 13) * n
        joints = self.robot.joint_names
        names = [f"{k}_{joints[j]}" for j in range(n) for k in INERTIAL_NAMES]
        for block in list(blocks)[1:]:
            names += [f"{block}_{joints[j]}" for j in range(n)]
        self.names = tuple(names)

    # ------------------------------------------------------------------------------------------- parameters
    def parameters(self, model=None, friction=None) -> np.ndarray:
        """Standard parameters θ of a nominal model (inertials + armature) and a :class:`robots.FrictionParams`.

        With ``model`` None the exact description (``robots.NominalModel(robot)``: the plant's inertials and
        armature) and ``friction`` None the robot's (the plant's) friction: the true θ of the default plant.

        Parameters
        ----------
        model : robots.NominalModel, optional
            Gives the inertials and armature.
        friction : robots.FrictionParams, optional
            Gives the friction columns' parameters.

        Returns
        -------
        numpy.ndarray
            The standard parameters θ, shape ``(p,)``.
        """
        import robots

        model = robots.NominalModel(self.robot) if model is None else model
        fr = self.robot.friction if friction is None else friction
        if fr.n != self.n:
            raise ValueError(f"friction is for {fr.n} joints; the model has {self.n}")
        parts = [model.parameters(), np.asarray(fr.viscous), np.asarray(fr.coulomb)]
        if self.stribeck:
            parts.append(np.asarray(fr.static) - np.asarray(fr.coulomb))
        return np.concatenate(parts)

    # ------------------------------------------------------------------------------------------- rows
    def rows(self, q, v, a, out: np.ndarray | None = None) -> np.ndarray:
        """Observation rows of one sample; τ = rows θ.

        Parameters
        ----------
        q : array_like
            Joint positions, shape ``(n,)`` [rad].
        v : array_like
            Joint velocities, shape ``(n,)`` [rad/s].
        a : array_like
            Joint accelerations, shape ``(n,)`` [rad/s²].
        out : numpy.ndarray, optional
            Output buffer, shape ``(n, p)``.

        Returns
        -------
        numpy.ndarray
            The rows, shape ``(n, p)``.
        """
        q = as_vector("q", q, self.n)
        v = as_vector("v", v, self.n)
        a = as_vector("a", a, self.n)
        if out is None:
            out = np.empty((self.n, self.p))
        self._fill(q[None], v[None], a[None], out[None])
        return out

    def _fill(self, Q, V, A, out):
        """Write every entry of ``out`` (K, n, p): the rows of K samples (Q, V, A each (K, n))."""
        n = self.n
        for k in range(Q.shape[0]):         # Pinocchio's regressor is per sample; the rest is column-wise
            out[k, :, : 10 * n] = pin.computeJointTorqueRegressor(self._pin_model, self._pin_data, Q[k], V[k], A[k])
        idx = np.arange(n)
        out[:, :, 10 * n:] = 0.0
        out[:, idx, 10 * n + idx] = A                               # armature: I_a q̈
        out[:, idx, 11 * n + idx] = V                               # viscous: f_v q̇
        S = np.tanh(V / self.v_smooth)
        out[:, idx, 12 * n + idx] = S                               # Coulomb: f_c tanh(q̇/v_ε)
        if self.stribeck:
            out[:, idx, 13 * n + idx] = np.exp(-(V / self.v_stribeck) ** 2) * S   # (f_s − f_c) e^{−(q̇/v_s)²} tanh

    def matrix(self, Q, V, A) -> np.ndarray:
        """Stacked observation matrix of K samples (rows sample-major, see module docstring).

        Parameters
        ----------
        Q : numpy.ndarray
            Positions, shape ``(K, n)`` [rad].
        V : numpy.ndarray
            Velocities, shape ``(K, n)`` [rad/s].
        A : numpy.ndarray
            Accelerations, shape ``(K, n)`` [rad/s²].

        Returns
        -------
        numpy.ndarray
            W, shape ``(K n, p)``.
        """
        Q = as_matrix("Q", Q)
        K = Q.shape[0]
        if Q.shape[1] != self.n:
            raise ValueError(f"Q must have shape (K, {self.n}); got {Q.shape}")
        V = as_matrix("V", V, (K, self.n))
        A = as_matrix("A", A, (K, self.n))
        W = np.empty((K * self.n, self.p))
        self._fill(Q, V, A, W.reshape(K, self.n, self.p))
        return W

    def torque(self, theta, Q, V, A) -> np.ndarray:
        """Torques τ = W θ of K samples.

        Parameters
        ----------
        theta : array_like
            Standard parameters, shape ``(p,)``.
        Q : numpy.ndarray
            Positions, shape ``(K, n)`` [rad].
        V : numpy.ndarray
            Velocities, shape ``(K, n)`` [rad/s].
        A : numpy.ndarray
            Accelerations, shape ``(K, n)`` [rad/s²].

        Returns
        -------
        numpy.ndarray
            The torques τ, shape ``(K, n)`` [N·m].
        """
        theta = as_vector("theta", theta, self.p)
        Q = as_matrix("Q", Q)
        return (self.matrix(Q, V, A) @ theta).reshape(Q.shape[0], self.n)

    def random_samples(self, count: int, seed: int = 0, margin: float = 0.05):
        """``count`` random (q, q̇, q̈) inside the joint limits (q̇, q̈ standard normal): for structural analysis.

        Parameters
        ----------
        count : int
            Number of samples.
        seed : int, optional
            Seed of the draws.
        margin : float, optional
            Share of each joint's range kept free at both ends.

        Returns
        -------
        Q, V, A : numpy.ndarray
            Shape ``(count, n)`` each.
        """
        if not isinstance(count, (int, np.integer)) or count < 1:
            raise ValueError(f"count must be a positive int; got {count!r}")
        rng = np.random.default_rng(seed)
        r = self.robot
        lo = np.where(np.isfinite(r.q_min), r.q_min, -np.pi)
        hi = np.where(np.isfinite(r.q_max), r.q_max, np.pi)
        pad = margin * (hi - lo)
        Q = rng.uniform(lo + pad, hi - pad, (count, self.n))
        return Q, rng.standard_normal((count, self.n)), rng.standard_normal((count, self.n))

    def __repr__(self) -> str:
        return f"ObservationModel({self.robot.name}, p={self.p}, stribeck={self.stribeck})"
