r"""Structured online learning: explicit rigid-body and friction features with weights by recursive least squares,
beside the residual sparse GP (a GP with explicit basis functions, Rasmussen & Williams 2006, §2.7).

Why
---
An SE kernel on (q, q̇, u) is smooth; Coulomb friction jumps at q̇ = 0, exactly where the encoder-only velocity is
least certain. On a friction-dominated arm the GP alone learns the rigid-body error and not the friction. The
friction law is known in form and linear in its coefficients; so is the rigid-body error (Atkeson, An, Hollerbach
1986): the true plant obeys

.. math::
    \tau = Y(q, \dot q, \ddot q)\,\pi + \Phi(\dot q)\,\beta, \qquad
    \Phi_i(\dot q_i) = \big[\dot q_i,\ \sigma(\dot q_i),\ e^{-(\dot q_i / v_s)^2}\,\sigma(\dot q_i)\big], \quad
    \sigma(v) = \tanh(v / v_\epsilon)

(per joint: viscous b, Coulomb f_c and the Stribeck excess f_s − f_c, the plant's law in
:mod:`robots.friction`; Y the joint-torque regressor with the armature columns, :meth:`robots.NominalModel.regressor`).

Target and pairing (compare :mod:`gp_control.learning.online_gp`)
------------------------------------------------------------------
The weights θ = (Δπ, β) — Δπ the error of the nominal parameters π̂, β the friction — are learned in *torque*
space from the *inverse-dynamics* pairing: at step j (the fixed-lag smoother's lagged estimate q̃, ṽ, ã of step
j, L steps late) the residual of the nominal inverse dynamics

.. math:: r_j = \mathrm{sat}(\tau_j) - \hat M(\tilde q)\,\tilde a - \hat n(\tilde q, \tilde v)
          = Y(\tilde q, \tilde v, \tilde a)\,\Delta\pi + \Phi(\tilde v)\,\beta + \text{noise}

is regressed on :math:`h_j = [Y(\tilde q, \tilde v, \tilde a),\ \Phi(\tilde v)]`. Unlike the acceleration
targets of the GP, this target does not depend on the correction that was applied: each sample is a sample of the
one fixed linear relation, so no fixed-point iteration is needed. ``sat`` clips to ±τ_max (the actuator limit the
plant applies; without it a saturated step reads as a torque that never acted). Why the rigid-body columns: the
rigid-body error of a ±20 % model is not orthogonal to the friction features on a real motion; without its
columns, regressing the residual on Φ alone biases the friction (measured on the shipped 4-DoF arm in ``gpc run
online-fbl``: viscous 1.10 for 1.0 on joint 2, 0.38 for 0.5 on joint 3); with them both are recovered to ~1 %.

The estimate is Bayesian linear regression, computed recursively (RLS in Kalman form, :class:`RecursiveLeastSquares`):
prior θ ~ N(0, P₀) (the nominal model, no friction), noise variance per joint, exponential forgetting bounded by
the prior's trace (a bounded covariance wind-up in unexcited directions).

The law
-------
:class:`StructuredTorque` adds the learned structure to the torque of the learned computed torque:

.. math:: \tau = \hat M(\hat q)(u + \varepsilon) + \hat n(\hat q, \hat{\dot q})
          + Y(\hat q, \hat{\dot q}, u)\,\Delta\hat\pi + \Phi(v_f)\,\hat\beta

(the rigid-body part at the commanded acceleration u, as the command pairing does). The residual GP keeps its own
target (y = a − q̈ with a = u + ε, :mod:`gp_control.learning.online_gp`): the structured torque is part of the
plant it sees, so it learns only what the features miss (the Stribeck-velocity mismatch, payload transients,
estimator artefacts).

Which velocity enters the friction features (``friction_velocity``)
-------------------------------------------------------------------
* learning: the *smoothed* velocity ṽ of the step being learned — the physics depends on the real velocity, and the
  lagged smoothed estimate is the best one there is (its error is ~5·10⁻⁴ rad/s at 2^18 counts);
* the law: the *reference* q̇_d by default. At a reversal the causal estimate q̂̇ lags and is noisy, so its sign
  flips late and chatters, while q̇_d is exact and noise-free; once tracking is good q̇ ≈ q̇_d, so the feature
  evaluated there is the friction the joint feels (reference-velocity friction feed-forward, Armstrong-Hélouvry et
  al. 1994 §5). ``"estimate"`` uses q̂̇ (measured in ``gpc run online-fbl``).

Smoothing velocity v_ε = 0.01 rad/s (``v_smooth``): 20× the smoothed-velocity error, so the feature is a sign
where the data lie, and ~1 % of the test motion's peak speeds. v_s = 0.05 rad/s (``v_stribeck``) is the Stribeck
velocity of the plant's documented law (the shape of the Stribeck term is taken as known; its size is learned).

Sources: Rasmussen & Williams, *Gaussian Processes for Machine Learning*, 2006, §2.7; Atkeson, An, Hollerbach,
"Estimation of inertial parameters of manipulator loads and links", IJRR 5(3), 1986; Armstrong-Hélouvry, Dupont,
Canudas de Wit, "A survey of models, analysis tools and compensation methods for the control of machines with
friction", Automatica 30(7), 1994; Ljung & Söderström, *Theory and Practice of Recursive Identification*, 1983.
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from gp_control.validation import as_vector

__all__ = ["StructuredBasis", "RecursiveLeastSquares", "StructuredTorque", "StructuredLearner", "add_structure",
           "FRICTION_VELOCITIES"]

FRICTION_VELOCITIES = ("reference", "estimate")


def _diag_view(block: np.ndarray) -> np.ndarray:
    """A writable view of the diagonal of a square (n, n) block of a larger array (no copy)."""
    n = block.shape[0]
    return np.lib.stride_tricks.as_strided(block, shape=(n,), strides=(block.strides[0] + block.strides[1],))


class StructuredBasis:
    r"""The features h(q, q̇, q̈; v) = [Y(q, q̇, q̈), Φ(v)] (module docstring), written into a preallocated (n, p).

    The columns are the rigid-body regressor Y (10 n), the armature diagonal (n) (both only with ``rigid_body``),
    then the viscous (n), Coulomb (n) and Stribeck (n) features, each friction block diagonal (joint i's friction
    depends on q̇_i only). :attr:`friction_slices` locates the friction blocks in θ.

    Parameters
    ----------
    model : robots.NominalModel
        The nominal model (its kinematics give Y; its parameters π̂ the prior scale).
    rigid_body : bool, optional
        Include the rigid-body regressor (11 n columns: 10 per link + armature); ``False`` = friction only.
    v_smooth : float, optional
        Smoothing velocity v_ε of the smooth sign tanh(v / v_ε) [rad/s], > 0.
    v_stribeck : float or None, optional
        Stribeck velocity v_s [rad/s], > 0; ``None`` drops the Stribeck column.

    Raises
    ------
    ValueError
        If ``v_smooth`` or ``v_stribeck`` is not a finite velocity > 0.
    """

    def __init__(self, model, *, rigid_body: bool = True, v_smooth: float = 0.01, v_stribeck: float | None = 0.05):
        for name, val in (("v_smooth", v_smooth), ("v_stribeck", 1.0 if v_stribeck is None else v_stribeck)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"{name} must be a velocity > 0 [rad/s]; got {val!r}")
        self.model, self.n = model, model.n
        n = self.n
        self.rigid_body = bool(rigid_body)
        self.v_smooth = float(v_smooth)
        self.v_stribeck = None if v_stribeck is None else float(v_stribeck)
        self.n_rigid = 11 * n if self.rigid_body else 0
        k = 3 if self.v_stribeck is not None else 2
        self.p = self.n_rigid + k * n
        r0 = self.n_rigid
        self.friction_slices = {"viscous": slice(r0, r0 + n), "coulomb": slice(r0 + n, r0 + 2 * n)}
        if self.v_stribeck is not None:
            self.friction_slices["stribeck"] = slice(r0 + 2 * n, r0 + 3 * n)
        self._pin_model = model.model
        self._pin_data = model.model.createData()       # own working memory: the law's M̂, n̂ use model.data
        self._s = np.zeros(n)
        self._w = np.zeros(n)
        self._views: list = []

    def new_matrix(self) -> np.ndarray:
        """A zeroed (n, p) feature matrix for :meth:`fill`.

        The views of its diagonal blocks are made here, once, so that filling it allocates nothing; its
        off-diagonal friction entries stay zero.

        Returns
        -------
        numpy.ndarray
            The zeroed feature matrix H, shape ``(n, p)``, registered with this basis.
        """
        H = np.zeros((self.n, self.p))
        views = {name: _diag_view(H[:, sl]) for name, sl in self.friction_slices.items()}
        if self.rigid_body:
            views["armature"] = _diag_view(H[:, 10 * self.n:11 * self.n])
            views["Y"] = H[:, :10 * self.n]
        self._views.append((H, views))
        return H

    def prior_std(self, tau_max, v_max, rel: float = 0.5, floor: float = 1e-3) -> np.ndarray:
        """Prior standard deviation of θ.

        rel·abs(π̂) + floor for the rigid-body error (the nominal parameters known to ±50 % at the default
        ``rel``), 0.1 τ_max / v_max for viscous and 0.1 τ_max for Coulomb and Stribeck (vague: the data decide).

        Parameters
        ----------
        tau_max : float or array_like
            Actuator torque limit per joint [N·m].
        v_max : float or array_like
            Velocity limit per joint [rad/s].
        rel : float, optional
            Relative prior standard deviation of the nominal rigid-body parameters.
        floor : float, optional
            Added to the rigid-body prior standard deviations (a parameter that is nominally zero can still be
            learned).

        Returns
        -------
        numpy.ndarray
            The prior standard deviations, shape ``(p,)``.
        """
        tau_max, v_max = as_vector("tau_max", tau_max, self.n), as_vector("v_max", v_max, self.n)
        std = np.empty(self.p)
        if self.rigid_body:
            std[:self.n_rigid] = rel * np.abs(self.model.parameters()) + floor
        for name, sl in self.friction_slices.items():
            std[sl] = 0.1 * tau_max / (v_max if name == "viscous" else 1.0)
        return std

    def _views_of(self, H):
        for M, views in self._views:                         # one or two matrices: a scan, no hashing
            if M is H:
                return views
        raise ValueError("H must be a matrix made by this basis' new_matrix()")

    def friction_into(self, v: np.ndarray, H: np.ndarray) -> None:
        """Write Φ(v) into the diagonal friction blocks of H (allocation-free).

        Parameters
        ----------
        v : numpy.ndarray
            Joint velocities the friction features are evaluated at, shape ``(n,)`` [rad/s].
        H : numpy.ndarray
            A feature matrix made by :meth:`new_matrix`, written in place.

        Raises
        ------
        ValueError
            If ``H`` was not made by this basis' :meth:`new_matrix`.
        """
        views = self._views_of(H)
        s, w = self._s, self._w
        np.divide(v, self.v_smooth, out=s)
        np.tanh(s, out=s)                                    # σ(v) = tanh(v / v_ε)
        np.copyto(views["viscous"], v)                       # b q̇
        np.copyto(views["coulomb"], s)                       # f_c σ(q̇)
        if self.v_stribeck is not None:
            np.divide(v, self.v_stribeck, out=w)
            np.multiply(w, w, out=w)
            np.negative(w, out=w)
            np.exp(w, out=w)                                 # e^{−(v/v_s)²}
            np.multiply(w, s, out=w)
            np.copyto(views["stribeck"], w)                  # (f_s − f_c) e^{−(v/v_s)²} σ(q̇)

    def fill(self, q, v, a, v_friction, H: np.ndarray) -> np.ndarray:
        """Write the features h = [Y(q, v, a), diag(a), Φ(v_friction)] into H.

        Y comes from Pinocchio, which returns it as a new array, like every Pinocchio call on the step path; the
        rest is written in place. Without ``rigid_body`` only Φ is written.

        Parameters
        ----------
        q : numpy.ndarray
            Joint positions, shape ``(n,)`` [rad].
        v : numpy.ndarray
            Joint velocities of the regressor, shape ``(n,)`` [rad/s].
        a : numpy.ndarray
            Joint accelerations of the regressor and the armature columns, shape ``(n,)`` [rad/s²].
        v_friction : numpy.ndarray
            Joint velocities the friction features are evaluated at, shape ``(n,)`` [rad/s].
        H : numpy.ndarray
            A feature matrix made by :meth:`new_matrix`, written in place.

        Returns
        -------
        numpy.ndarray
            ``H``.
        """
        if self.rigid_body:
            views = self._views_of(H)
            np.copyto(views["Y"], pin.computeJointTorqueRegressor(self._pin_model, self._pin_data, q, v, a))
            np.copyto(views["armature"], a)                  # armature: τ_i += I_a,i q̈_i
        self.friction_into(v_friction, H)
        return H

    def friction_torque(self, theta, v) -> np.ndarray:
        """Friction torque Φ(v) β of the coefficients in θ at each velocity of v, for every joint.

        Allocating; for reports and figures.

        Parameters
        ----------
        theta : array_like
            The weights θ, shape ``(p,)`` (the friction coefficients are read at :attr:`friction_slices`).
        v : array_like
            Velocities, shape ``(N,)`` [rad/s].

        Returns
        -------
        numpy.ndarray
            Friction torques, shape ``(N, n)`` [N·m]: column i uses joint i's coefficients.
        """
        theta = np.asarray(theta, float)
        v = np.asarray(v, float)
        s = np.tanh(v / self.v_smooth)
        out = theta[self.friction_slices["viscous"]] * v[:, None] + theta[self.friction_slices["coulomb"]] * s[:, None]
        if self.v_stribeck is not None:
            out += theta[self.friction_slices["stribeck"]] * (np.exp(-(v / self.v_stribeck) ** 2) * s)[:, None]
        return out

    def friction_estimates(self, theta) -> dict:
        """Per-joint viscous, Coulomb and static (f_c + Stribeck excess) coefficients from θ.

        Parameters
        ----------
        theta : array_like
            The weights θ, shape ``(p,)``.

        Returns
        -------
        dict
            ``"viscous"`` and ``"coulomb"`` lists of n floats, and ``"static"`` (f_c + Stribeck excess) when the
            basis has the Stribeck column.
        """
        theta = np.asarray(theta, float)
        out = {name: theta[sl].tolist() for name, sl in self.friction_slices.items() if name != "stribeck"}
        if "stribeck" in self.friction_slices:
            out["static"] = (theta[self.friction_slices["coulomb"]] + theta[self.friction_slices["stribeck"]]).tolist()
        return out


class RecursiveLeastSquares:
    r"""Bayesian linear regression r = H θ + e, e ~ N(0, diag(R)), updated one (n, p) observation at a time.

    The n rows of one observation are absorbed as n sequential scalar updates (exact for a diagonal R):

    .. math::
        s = h^\top P h + R_i,\quad k = P h / s,\quad \theta \leftarrow \theta + k\,(r_i - h^\top\theta),\quad
        P \leftarrow P - k\,(P h)^\top

    then :math:`P \leftarrow P / \lambda` (forgetting factor λ) while trace(P) < trace(P₀): bounded forgetting,
    the total covariance never grows past the prior's, so directions the data stop exciting cannot wind up without
    bound (they can still grow past their own prior variance, up to that total).

    Parameters
    ----------
    prior_std : array_like
        Prior standard deviations of θ, shape ``(p,)``, > 0 (the prior mean θ₀ is 0).
    noise_std : array_like
        Standard deviation of the target per row, shape ``(n,)``, > 0.
    forgetting : float, optional
        Forgetting factor λ in (0, 1]; 1 = none.

    Raises
    ------
    ValueError
        If a standard deviation is not > 0 or ``forgetting`` is not in (0, 1].
    """

    def __init__(self, prior_std, noise_std, forgetting: float = 1.0):
        self.prior_std = as_vector("prior_std", prior_std)
        self.noise_var = as_vector("noise_std", noise_std) ** 2
        if np.any(self.prior_std <= 0) or np.any(self.noise_var <= 0):
            raise ValueError(f"prior_std and noise_std must be > 0; got {self.prior_std} and {np.sqrt(self.noise_var)}")
        if not (isinstance(forgetting, (int, float)) and 0.0 < forgetting <= 1.0):
            raise ValueError(f"forgetting must be in (0, 1] (1 = none); got {forgetting!r}")
        self.forgetting = float(forgetting)
        self.p, self.n = self.prior_std.shape[0], self.noise_var.shape[0]
        self.theta = np.zeros(self.p)
        self.P = np.zeros((self.p, self.p))
        self._trace0 = float(np.sum(self.prior_std ** 2))
        self._Ph = np.zeros(self.p)
        self._k = np.zeros(self.p)
        self._dk = np.zeros(self.p)
        self._outer = np.zeros((self.p, self.p))
        self._Pdiag = _diag_view(self.P)
        self.updates = 0
        self.reset()

    def reset(self) -> None:
        """Back to the prior."""
        self.theta.fill(0.0)
        self.P.fill(0.0)
        np.copyto(self._Pdiag, self.prior_std ** 2)
        self.updates = 0

    def predict(self, H: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the prediction r̂ = H θ of the current estimate into ``out``.

        Parameters
        ----------
        H : numpy.ndarray
            Features of one observation, shape ``(n, p)``.
        out : numpy.ndarray
            Output buffer of shape ``(n,)``, written in place.

        Returns
        -------
        numpy.ndarray
            ``out``, the predicted target.
        """
        return np.dot(H, self.theta, out=out)               # r̂ = H θ

    def update(self, H: np.ndarray, r: np.ndarray) -> None:
        """Absorb one observation r = H θ + e (n sequential scalar updates, then the bounded forgetting).

        Parameters
        ----------
        H : numpy.ndarray
            Features of the observation, shape ``(n, p)``.
        r : numpy.ndarray
            Target of the observation, shape ``(n,)``.
        """
        P, Ph, k, dk, outer, theta = self.P, self._Ph, self._k, self._dk, self._outer, self.theta
        for i in range(self.n):
            h = H[i]
            np.dot(P, h, out=Ph)                             # P h
            s = float(h.dot(Ph)) + self.noise_var[i]         # s = hᵀ P h + R_i
            np.divide(Ph, s, out=k)                          # k = P h / s
            np.multiply(k, float(r[i]) - float(h.dot(theta)), out=dk)
            theta += dk                                      # θ += k (r_i − hᵀθ)
            np.multiply(k[:, None], Ph[None, :], out=outer)  # k (P h)ᵀ
            P -= outer                                       # P −= k (P h)ᵀ
        if self.forgetting < 1.0 and float(np.add.reduce(self._Pdiag)) < self._trace0:
            P /= self.forgetting                             # P = P / λ (bounded by trace P₀)
        self.updates += 1


# the law, the learner and their assembly live in their own module (the features and the RLS above are what they
# share); re-exported here, where the derivation is
from gp_control.learning.structured_learner import (StructuredLearner, StructuredTorque,  # noqa: E402
                                                    add_structure, structure_residual_targets)
