r"""Online learning of the feedback-linearization error from encoder positions: the training target and its sign.

Setting (the lecture's "Control with approximate FBL"; Capotondi et al., CoRL 2019)
------------------------------------------------------------------------------------
The true robot, with friction (and a payload, …) as a generalized force :math:`\tau_f`:

.. math:: M(q)\,\ddot q + n(q, \dot q) = \tau + \tau_f(q, \dot q)

The law (:class:`gp_control.control.LearnedComputedTorque`) applies the acceleration command
:math:`a = u + \varepsilon` through the wrong model: :math:`\tau = \hat M(q)\,a + \hat n(q, \dot q)`, with the
outer loop :math:`u = \ddot q_d + K_P e + K_D \dot e`. Substituting,

.. math::  \ddot q = A\,a + c, \qquad A = M^{-1}\hat M, \qquad c = M^{-1}(\hat n - n + \tau_f)        \quad (1)

so :math:`\ddot q = a + \delta` with the perturbation :math:`\delta = (A - I)\,a + c`. Because :math:`\hat M
\ne M`, δ depends on the applied command itself: with ε applied, :math:`\ddot q - u = \varepsilon + \delta(u +
\varepsilon)`, and the raw residual measured under the learned correction is neither δ(u) nor −ε.

The correction that makes the closed loop :math:`\ddot q = u` (hence :math:`\ddot e + K_D \dot e + K_P e = 0`)
solves :math:`A(u + \varepsilon^*) + c = u`:

.. math:: \varepsilon^*(q, \dot q, u) = A^{-1}(u - c) - u                                               \quad (2)

a fixed function of (q, q̇, u). The sign: ε enters as :math:`a = u + \varepsilon`, so every target is
*applied minus measured*, :math:`y = a - \ddot q`.

Training pairs from one step k (``pairing``)
--------------------------------------------
The learner sees :math:`a_k = u_k + \varepsilon_k` (known: the law's outputs) and, L steps later, the smoothed
:math:`\hat q_k, \hat{\dot q}_k, \hat{\ddot q}_k` of that step (fixed-lag smoother on the encoder positions).

* ``"command"`` (default; the lecture's :math:`X_k = (q_k, \dot q_k, u_k)`): :math:`x = (\hat q_k,
  \hat{\dot q}_k, u_k)`, :math:`y = a_k - \hat{\ddot q}_k = -\delta_k`. A sample taken under the correction
  :math:`\varepsilon_j` teaches :math:`\varepsilon_{j+1}(u) = -\delta(u + \varepsilon_j) = -(A - I)(u +
  \varepsilon_j) - c`: a fixed-point iteration whose fixed point is (2) and whose contraction factor is
  :math:`\|A - I\| = \|M^{-1}\hat M - I\|` (the relative inertia error, ≈ 0.2 at ±20 %). This is where
  M̂ ≠ M enters the target: each sample's target depends on the ε in force when it was taken, and the iteration
  converges because the mismatch of the inertia is a contraction; with M̂ = M a single pass is exact. The data
  lie exactly where the law queries (the same (q, q̇, u), L steps earlier).
* ``"inverse"``: :math:`x = (\hat q_k, \hat{\dot q}_k, \hat{\ddot q}_k)`, :math:`y = a_k - \hat{\ddot
  q}_k`. By (1) the command that *would have produced* :math:`\ddot q_k` is :math:`a_k`, so by (2)
  :math:`\varepsilon^*(q_k, \dot q_k, \ddot q_k) = a_k - \ddot q_k` exactly: every sample is a sample of the one
  fixed function ε*, whatever ε was applied. But the law queries at u, the data sit at q̈, and q̈ ≠ u until
  learning has converged: the queries leave the data manifold, the posterior returns to the prior there, the
  correction fades, the error grows and pushes the queries further away. Measured in ``gpc run
  online-fbl`` (default robot, even with exact accelerations as targets): the error falls in the first period,
  then climbs back to the nominal level. Kept as an option because it is the textbook inverse-dynamics pairing.

Wrong targets, kept for the tests that show they fail (``target``):

* ``"raw"``: :math:`y = u_k - \ddot q_k = -(\varepsilon_k + \delta_k)`, the residual as if no correction had been
  applied: :math:`\varepsilon_{j+1} = -\varepsilon_j - \delta(u + \varepsilon_j)`, contraction factor ‖A‖ ≈ 1 —
  it alternates between ≈ −δ and ≈ 0 instead of converging.
* ``"negated"``: :math:`y = \ddot q_k - a_k = +\delta`, the wrong sign: it doubles the perturbation.

Data flow and timing
--------------------
The runner's estimator is the :class:`~gp_control.estimation.FixedLagSmoother` itself: its ``update`` returns the
causal Kalman estimate (what the law uses) and refreshes ``smoothed``, the estimate of the step ``lag`` steps
back. :meth:`OnlineGPLearner.observe` (called after the torque is sent) stores :math:`a_k, u_k` in a ring buffer
of ``lag + 1`` rows and, once the smoother is ready, forms the pair of step :math:`k - L` and updates the GP
every ``every``-th step (the others are skipped: 1 kHz samples are strongly correlated; ``every`` is measured
in ``gpc run online-fbl`` / ``gpc bench loop``). Non-finite samples are never absorbed; they are counted in
``rejected``. Everything on the step path is preallocated numpy.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["OnlineGPLearner", "acceleration_targets", "PAIRINGS", "TARGETS"]

PAIRINGS = ("command", "inverse")
TARGETS = ("applied", "raw", "negated")


class OnlineGPLearner:
    """Feeds a sparse online GP from a fixed-lag smoother at the control rate (a :class:`~gp_control.types.Learner`).

    Parameters
    ----------
    gp : SparseOnlineGP
        Regressor with ``update(x, y)`` (``n_inputs = 3n``, ``n_outputs = n``), e.g. :class:`SparseOnlineGP`.
    smoother : gp_control.estimation.FixedLagSmoother
        The smoother that is also the runner's estimator.
    law : gp_control.types.Controller
        The controller whose ``outputs`` hold ``"u"`` and (if it applies a correction) ``"eps"``.
    pairing : {"command", "inverse"}, optional
        Input pairing (see the module docstring).
    target : {"applied", "raw", "negated"}, optional
        ``"applied"`` (correct: a − q̈), ``"raw"`` or ``"negated"`` (wrong, for tests).
    every : int, optional
        Update the GP with every ``every``-th sample (1 = the control rate).
    skip : int, optional
        Samples of the first ``skip`` steps of a trial are not used (estimator start-up).
    enabled : bool, optional
        ``False`` observes but never updates (the nominal baseline with the same bookkeeping).
    """

    def __init__(self, gp, smoother, law, *, pairing: str = "command", target: str = "applied", every: int = 1,
                 skip: int = 50, enabled: bool = True):
        if pairing not in PAIRINGS:
            raise ValueError(f"pairing must be one of {PAIRINGS}; got {pairing!r}")
        if target not in TARGETS:
            raise ValueError(f"target must be one of {TARGETS}; got {target!r}")
        if not (isinstance(every, (int, np.integer)) and every >= 1):
            raise ValueError(f"every must be an integer >= 1 (update with every m-th sample); got {every!r}")
        if not (isinstance(skip, (int, np.integer)) and skip >= 0):
            raise ValueError(f"skip must be an integer >= 0 (steps); got {skip!r}")
        for name in ("smoothed", "ready", "lag"):
            if not hasattr(smoother, name):
                raise TypeError(f"smoother must be a FixedLagSmoother (needs .{name}); got {type(smoother).__name__}")
        outputs = getattr(law, "outputs", {})
        if "u" not in outputs:
            raise ValueError("law must expose outputs['u'] (the outer-loop acceleration), e.g. ComputedTorque or "
                             "LearnedComputedTorque")
        n = smoother.n
        if getattr(gp, "n_inputs", None) != 3 * n or getattr(gp, "n_outputs", None) != n:
            raise ValueError(f"gp must map {3 * n} inputs to {n} outputs; got "
                             f"{getattr(gp, 'n_inputs', None)} -> {getattr(gp, 'n_outputs', None)}")
        self.gp, self.smoother, self.n = gp, smoother, n
        self.pairing, self.target = pairing, target
        self.every, self.skip, self.enabled = int(every), int(skip), bool(enabled)
        self.lag = int(smoother.lag)
        self._u_law = outputs["u"]
        self._eps_law = outputs.get("eps")
        L1 = self.lag + 1
        self._a_ring = np.zeros((L1, n))   # applied a_k = u_k + ε_k
        self._u_ring = np.zeros((L1, n))
        self._a_rows = [self._a_ring[i] for i in range(L1)]
        self._u_rows = [self._u_ring[i] for i in range(L1)]
        self.x = np.zeros(3 * n)
        self.y = np.zeros(n)
        self._xq, self._xv, self._xa = self.x[:n], self.x[n:2 * n], self.x[2 * n:]
        self.trial = -1
        self.updates = 0          # GP updates in this trial
        self.rejected = 0         # non-finite samples refused in this trial
        self.history: list[dict] = []

    # ----------------------------------------------------------------------------------------- Learner
    def begin_trial(self, trial: int) -> None:
        """Start a trial: clear the lag buffers and the per-trial counters.

        Parameters
        ----------
        trial : int
            The learner's run counter, from 0.
        """
        self.trial = int(trial)
        self._a_ring.fill(0.0)
        self._u_ring.fill(0.0)
        self.updates = 0
        self.rejected = 0

    def observe(self, k: int, state, ref, u, tau) -> None:
        """Buffer a_k = u_k + ε_k and update the GP with the smoothed pair of step k − L (non-finite: rejected).

        Parameters
        ----------
        k : int
            Step index within the trial.
        state : JointState
            The estimate the controller used at step ``k``.
        ref : Reference
            The reference at step ``k``.
        u : numpy.ndarray or None
            The law's outer-loop acceleration ``outputs["u"]`` (``None`` for a law without one).
        tau : numpy.ndarray
            The torque command sent to the plant at step ``k`` [N·m].
        """
        slot = k % (self.lag + 1)
        a = self._a_rows[slot]
        np.copyto(self._u_rows[slot], self._u_law)
        if self._eps_law is None:
            np.copyto(a, self._u_law)
        else:
            np.add(self._u_law, self._eps_law, out=a)             # a_k = u_k + ε_k
        j = k - self.lag                                           # the step the smoothed estimate refers to
        if not self.enabled or j < self.skip or not self.smoother.ready or (j - self.skip) % self.every:
            return
        s = self.smoother.smoothed
        sj = j % (self.lag + 1)
        np.copyto(self._xq, s.q)
        np.copyto(self._xv, s.v)
        np.copyto(self._xa, s.a if self.pairing == "inverse" else self._u_rows[sj])
        y = self.y
        if self.target == "applied":
            np.subtract(self._a_rows[sj], s.a, out=y)             # y = a_j − q̈_j
        elif self.target == "raw":
            np.subtract(self._u_rows[sj], s.a, out=y)             # y = u_j − q̈_j (ignores ε_j: wrong)
        else:
            np.subtract(s.a, self._a_rows[sj], out=y)             # y = q̈_j − a_j (wrong sign)
        if not (math.isfinite(float(self.x.dot(self.x))) and math.isfinite(float(y.dot(y)))):
            self.rejected += 1
            return
        self.gp.update(self.x, y)
        self.updates += 1

    def end_trial(self, recording) -> None:
        """Append the trial's update counts and dictionary sizes to ``history``.

        Parameters
        ----------
        recording : gp_control.experiments.Recording
            The finished run's record.
        """
        self.history.append({"trial": self.trial, "updates": self.updates, "rejected": self.rejected,
                             "dictionary_size": list(getattr(self.gp, "size", []))})

    def __repr__(self) -> str:
        return (f"OnlineGPLearner(pairing={self.pairing!r}, target={self.target!r}, lag={self.lag}, "
                f"every={self.every}, enabled={self.enabled})")


def acceleration_targets(rec, smoothed, *, pairing: str = "command", start: int = 0, stride: int = 1):
    """Batch training pairs (X, Y) from a recorded run and its smoothed states (e.g. ``rts_smooth``).

    Same pairing and target as :class:`OnlineGPLearner`: ``y = a − q̈`` with ``a = u + ε`` from the recorded
    outputs, ``x = (q, q̇, q̈)`` (``"inverse"``) or ``(q, q̇, u)`` (``"command"``). Non-finite rows are
    dropped. For the hyperparameter fit on an excitation run before learning.

    Parameters
    ----------
    rec : gp_control.experiments.Recording
        The run, with the law's ``u`` (and ``eps``) outputs.
    smoothed : object
        Any object with arrays ``q, v, a`` of shape ``(N, n)`` (e.g. a ``SmoothedTrial``).
    pairing : {"command", "inverse"}, optional
        The input pairing.
    start : int, optional
        First row used.
    stride : int, optional
        Row step.

    Returns
    -------
    X : numpy.ndarray
        Inputs, shape ``(N', 3n)``.
    Y : numpy.ndarray
        Targets, shape ``(N', n)``.
    """
    if pairing not in PAIRINGS:
        raise ValueError(f"pairing must be one of {PAIRINGS}; got {pairing!r}")
    Q, V, A = (np.asarray(getattr(smoothed, k), dtype=float) for k in ("q", "v", "a"))
    for name, arr in (("q", Q), ("v", V), ("a", A)):
        if arr.shape != rec.q.shape:
            raise ValueError(f"smoothed.{name} must have shape {rec.q.shape}; got {arr.shape}")
    if "u" not in rec.outputs:
        raise ValueError("the recording has no outputs['u'] (run it with a computed-torque-type law)")
    u = rec.outputs["u"]
    applied = u + rec.outputs["eps"] if "eps" in rec.outputs else u
    sl = slice(start, None, stride)
    X = np.hstack([Q[sl], V[sl], (A if pairing == "inverse" else u)[sl]])
    Y = applied[sl] - A[sl]
    ok = np.isfinite(X).all(1) & np.isfinite(Y).all(1)
    return X[ok], Y[ok]
