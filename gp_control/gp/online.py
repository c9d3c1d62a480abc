r"""Sparse online Gaussian process regression, one SE-ARD GP per output, with a budget of M basis points.

Representation (Csató & Opper 2002, "Sparse on-line Gaussian processes", Neural Computation 14(3)): the posterior
process of each output after t samples, on a dictionary (basis) :math:`Z = \{z_1..z_m\}`, is

.. math::

    \mu(x) = k_Z(x)^\top \alpha, \qquad \Sigma(x, x') = k(x, x') + k_Z(x)^\top C\, k_Z(x'),
    \qquad Q = (K_{ZZ} + \epsilon I)^{-1},

with :math:`\alpha \in \mathbb R^m`, :math:`C \in \mathbb R^{m\times m}` (negative semi-definite) and the inverse Gram
matrix Q. All three are updated in O(m²) per sample by rank-one corrections. With :math:`k = k_Z(x)`,
:math:`\hat e = Q k` and the novelty (approximate linear dependence, ALD) :math:`\gamma = k(x,x) - k^\top\hat e`:

* **novel** point (:math:`\gamma > \nu`, the novelty threshold): ``x`` joins the basis and the update is the exact
  Bayesian one, :math:`s = [Ck;\,1]`, :math:`\bar\sigma^2 = k(x,x) + k^\top C k`,

  .. math:: \alpha \leftarrow [\alpha;0] + \frac{y - k^\top\alpha}{\sigma_n^2 + \bar\sigma^2} s,\quad
            C \leftarrow [C,0;0,0] - \frac{s s^\top}{\sigma_n^2 + \bar\sigma^2},\quad
            Q \leftarrow [Q,0;0,0] + \gamma^{-1}[\hat e;-1][\hat e;-1]^\top.

* **not novel**: the sample is absorbed on the fixed basis with the projected-process (DTC) likelihood
  :math:`y \approx \hat e^\top f_Z + \varepsilon`, exact sequential Bayes for that linear-Gaussian model,
  :math:`s = Ck + \hat e = (C + Q)k`, :math:`v = k^\top (C+Q) k`,

  .. math:: \alpha \leftarrow \alpha + \frac{y - k^\top\alpha}{\sigma_n^2 + v}s,\qquad
            C \leftarrow C - \frac{s s^\top}{\sigma_n^2 + v}.

  With a fixed basis this reproduces the batch DTC / SGPR posterior mean exactly (Seeger et al. 2003;
  Quiñonero-Candela & Rasmussen 2005); with every sample admitted (budget >= N) it is the exact GP.

* **budget full**: after an insertion the basis point with the smallest score
  :math:`\varepsilon_i = \sum_r \alpha_{ir}^2 / (Q_{ii} + C_{ii})` is deleted (the mean-based score of
  Csató & Opper 2002) with their deletion equations, with :math:`q^* = Q_{ii}`, :math:`c^* = C_{ii}` and the
  i-th columns :math:`Q^*, C^*` (i-th entry removed):

  .. math:: \hat\alpha = \alpha - \alpha_i Q^*/q^*,\quad
            \hat C = C + c^* Q^*Q^{*\top}/q^{*2} - (Q^* C^{*\top} + C^* Q^{*\top})/q^*,\quad
            \hat Q = Q - Q^*Q^{*\top}/q^*.

* **exponential forgetting** (factor λ ≤ 1 per sample): before each sample the basis function values decay back to
  the prior, :math:`f_Z \leftarrow \sqrt\lambda f_Z + \sqrt{1-\lambda}\,\eta`, :math:`\eta\sim\mathcal N(0,K_{ZZ})`
  (the "back-to-the-prior" forgetting of the KRLS tracker, Van Vaerenbergh, Lázaro-Gredilla & Santamaría, IEEE
  TNNLS 2012), which in this parameterization is simply :math:`\alpha \leftarrow \sqrt\lambda\alpha`,
  :math:`C \leftarrow \lambda C`. The O(m²) scaling of C is kept as a lazy scalar factor κ (C = κ C̃).

The dictionary policy (ALD novelty with a fixed budget and replacement) follows Nguyen-Tuong & Peters,
"Incremental Sparsification for Real-time Online Model Learning", AISTATS 2010; their protocol is the benchmark
(``gpc bench gp``).

Implementation notes
--------------------
* Outputs are processed in **groups** that share one kernel, one dictionary and one C: each output alone when
  lengthscales differ (ARD per joint, the default), or all outputs together when the hyperparameters are
  :attr:`~gp_control.gp.GPHyperparameters.shareable` (exactly equivalent, 1/p of the cost).
* Each group works in unit-signal coordinates, ỹ/σ_f, kernel k/σ_f², noise ratio ρ = σ_n²/σ_f².
* The kernel is :attr:`GPHyperparameters.stationary_kernel <gp_control.gp.GPHyperparameters.stationary_kernel>`
  (:mod:`gp_control.gp.kernels`, SE by default), resolved at construction; the dictionary is stored in the kernels'
  basis layout, so a kernel vector is one ``matmul`` with the step's query layout and the profile in place.
* The step path (:meth:`SparseOnlineGP.predict`, :meth:`SparseOnlineGP.update`) is numpy + BLAS level-2
  (``dsymv``, ``dsyr``, ``dsyr2``, ``dger`` on the lower triangle). Q and C̃ of each group live contiguously as
  L×L matrices (L = number of basis points while the dictionary fills, M + 1 once it is full, the spare row
  taking the incoming point before a deletion) in preallocated (M+1)² buffers, so the O(m²) work is on the m
  points actually held; the relayout on growth costs O(m²) and happens at most M times. No arrays are
  allocated per step. A predict followed by an update at the same input reuses k and Ck.
* Run the control loop with one BLAS thread (``threadpoolctl.threadpool_limits(1)``): these level-2 calls on
  ~300×300 matrices gain little from OpenBLAS threads and suffer badly when the cores are shared.
* Cost per sample, per group: predict one ``dsymv`` (C k); update one more ``dsymv`` (Q k; plus C k unless
  cached) and one ``dsyr``; an insertion adds one ``dsyr`` (Q); a deletion one ``dsyr2`` and two ``dsyr``.
* Numerical safeguards: jitter ε on the Gram diagonal; points with γ ≤ max(ν, ``min_novelty``) are never inserted
  (duplicates are absorbed), variances are clipped at 0, and :meth:`SparseOnlineGP.refactorize` (automatic every
  ``refactor_every`` updates, or called between trials) recomputes Q from the dictionary by Cholesky and projects
  C back onto its admissible set :math:`0 \preceq K + K C K \preceq K`.
"""
from __future__ import annotations

import math
import os
from decimal import Decimal

import numpy as np
import scipy.linalg
from scipy.linalg import blas as _blas

from gp_control.validation import as_matrix, check_vector
from gp_control.gp import kernels
from gp_control.gp.hyperparameters import GPHyperparameters

__all__ = ["SparseOnlineGP"]

_dsymv = _blas.dsymv
_dsyr = _blas.dsyr
_dsyr2 = _blas.dsyr2
_dger = _blas.dger
_scale = kernels.scale

_FORMAT_VERSION = 1


def _physical_memory() -> float:
    """Bytes of RAM of this machine (inf where the OS does not say)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return math.inf


def _check_options(budget, novelty_threshold, forgetting, jitter, min_novelty, refactor_every,
                   min_noise_ratio) -> None:
    """Range checks of :class:`SparseOnlineGP`'s options, each a one-line ``ValueError`` naming the value."""
    if not (isinstance(budget, (int, float, np.integer, np.floating)) and math.isfinite(budget)
            and int(budget) == budget and budget >= 1):
        raise ValueError(f"budget must be a positive integer; got {budget!r}")
    if not (0.0 <= novelty_threshold < 1.0):
        raise ValueError(f"novelty_threshold must be in [0, 1); got {novelty_threshold!r}")
    if not (0.0 < forgetting <= 1.0):
        raise ValueError(f"forgetting must be in (0, 1]; got {forgetting!r}")
    if not (0.0 <= jitter < 1e-2):
        raise ValueError(f"jitter must be in [0, 1e-2); got {jitter!r}")
    if not (0.0 <= min_novelty < 1.0):
        raise ValueError(f"min_novelty must be in [0, 1); got {min_novelty!r}")
    if int(refactor_every) != refactor_every or refactor_every < 0:
        raise ValueError(f"refactor_every must be a non-negative integer; got {refactor_every!r}")
    if not (0.0 <= min_noise_ratio < 1.0):
        raise ValueError(f"min_noise_ratio must be in [0, 1); got {min_noise_ratio!r}")


class SparseOnlineGP:
    """Independent sparse online GPs (one per output) with budget, novelty, replacement and forgetting.

    Parameters
    ----------
    hyper : GPHyperparameters
        Frozen kernel, noise and normalization (e.g. from :func:`~gp_control.gp.fit_hyperparameters`).
    budget : int
        Maximum number M of basis points per output group (default 300).
    novelty_threshold : float
        Threshold ν: a sample joins the basis when its ALD novelty γ = 1 - kᵀQk (unit-signal units, in [0, 1])
        exceeds ν.
        0 admits every distinct sample (exact GP while the budget lasts).
    forgetting : float
        Factor λ in (0, 1]; 1 disables forgetting. The effective memory is about 1/(1-λ) samples.
    share_dictionary : bool or None
        One dictionary for all outputs; requires ``hyper.shareable``. None: share when shareable.
    jitter : float
        Jitter ε added to the Gram diagonal (unit-signal units).
    min_novelty : float
        Hard floor on γ for insertion (default 1e-4; keeps ‖Q‖ = ‖(K_ZZ + εI)⁻¹‖ ≲ M/γ_min so that the rounding
        error of kᵀ(C+Q)k, about 1e-16·M·‖Q‖, stays far below the noise floor; duplicates are absorbed).
    refactor_every : int
        Recompute Q and repair C every this many updates (0: never automatically).
    min_noise_ratio : float
        Floor on the noise ratio ρ = σ_n²/σ_f² used by the step path (default 1e-6). Below it the rank-one
        updates would subtract numbers that agree to more digits than float64 holds (the DTC denominator
        σ_n² + kᵀ(C+Q)k is then dominated by rounding); noise_var smaller than this is treated as this floor.
    basis : array (m, d), optional
        A fixed basis (inducing inputs): no insertion or deletion; every sample is absorbed (DTC).
    """

    def __init__(self, hyper: GPHyperparameters, budget: int = 300, *, novelty_threshold: float = 0.05,
                 forgetting: float = 1.0, share_dictionary: bool | None = None, jitter: float = 1e-10,
                 min_novelty: float = 1e-4, refactor_every: int = 100_000, min_noise_ratio: float = 1e-6,
                 basis=None):
        if not isinstance(hyper, GPHyperparameters):
            raise TypeError(f"hyper must be a GPHyperparameters; got {type(hyper).__name__}")
        _check_options(budget, novelty_threshold, forgetting, jitter, min_novelty, refactor_every, min_noise_ratio)
        if share_dictionary is None:
            share_dictionary = hyper.shareable and hyper.n_outputs > 1
        if share_dictionary and not hyper.shareable:
            raise ValueError("share_dictionary=True needs equal lengthscales and noise ratios σ_n²/σ_f² for all "
                             "outputs (hyper.shareable is False); fit with fit_hyperparameters(..., shared=True)")
        self.hyper = hyper
        self.n_inputs = d = hyper.n_inputs
        self.n_outputs = p = hyper.n_outputs
        self.budget = int(budget)
        self.novelty_threshold = float(novelty_threshold)
        self.forgetting = float(forgetting)
        self.share_dictionary = bool(share_dictionary)
        self.jitter = float(jitter)
        self.min_novelty = float(min_novelty)
        self.refactor_every = int(refactor_every)
        self.min_noise_ratio = float(min_noise_ratio)
        G = 1 if self.share_dictionary else p
        R = p // G
        need = (2 * G + 1) * (self.budget + 1) ** 2 * 8          # Q, C̃ per group + scratch, float64 (below)
        if need > _physical_memory():
            # Decimal: an integer budget of 1e158 makes ``need`` too large for a float division
            raise ValueError(f"budget={budget!r} needs {Decimal(need) / 2 ** 30:.3g} GiB for its O(M²) factors "
                             f"({2 * G + 1} matrices of (M + 1)² floats); this machine has "
                             f"{_physical_memory() / 2 ** 30:.3g} GiB")
        self.n_groups, self._R = G, R
        rows = [0] if self.share_dictionary else list(range(p))
        self._freeze_constants(hyper, rows)
        self._allocate_memory(G, R, d)
        self._allocate_step_buffers(G, R, d, p)
        self._cache_version = -1
        self._version = 0
        self.n_updates = 0
        self.n_inserted = 0
        self.n_deleted = 0
        self._since_refactor = 0
        self.fixed_basis = False
        self._basis = None
        if basis is not None:
            self._basis = as_matrix("basis", basis)
            if self._basis.shape[1] != d:
                raise ValueError(f"basis must have {d} columns (n_inputs); got shape {self._basis.shape}")
            if self._basis.shape[0] > self.budget:
                raise ValueError(f"basis has {self._basis.shape[0]} points, more than budget={self.budget}")
        self.reset()

    def _freeze_constants(self, hyper: GPHyperparameters, rows: list) -> None:
        """Per-group constants of the step path, derived once from the hyperparameters."""
        self._kern = hyper.stationary_kernel  # resolved once (kernels module docstring)
        self._kern_eval = self._kern.evaluate  # bound once: the step path calls it directly
        self._x_offset = np.array(hyper.x_offset)
        self._inv_ell = hyper.input_gain[rows]  # x̃/ℓ = (x - x_o)/(x_s ℓ)
        self._rho = np.maximum(hyper.noise_var / hyper.signal_var, self.min_noise_ratio)[rows].tolist()  # ρ = σ_n²/σ_f²
        self._y_offset = np.array(hyper.y_offset)
        self._y_gain = hyper.y_scale * np.sqrt(hyper.signal_var)  # y = y_o + y_s σ_f ỹ
        self._y_gain_inv = 1.0 / self._y_gain
        self._var_gain = hyper.y_scale ** 2 * hyper.signal_var  # var y = y_s² σ_f² ṽ
        self._noise_gain = hyper.y_scale ** 2 * hyper.noise_var  # y_s² σ_n²
        self._sqrt_lam = math.sqrt(self.forgetting)
        self._thr = max(self.novelty_threshold, self.min_novelty)
        self._kdiag_q = 1.0 + self.jitter  # diagonal of K_ZZ + εI

    def _allocate_memory(self, G: int, R: int, d: int) -> None:
        """The dictionary and its factors, sized for the budget (capacity M + 1)."""
        Mc = self.budget + 1
        self._Mc = Mc
        # scaled basis in the kernels' basis layout [z/ℓ, -1, -½‖z/ℓ‖²]: one matmul with the query layout
        # [x̃/ℓ, ½‖x̃/ℓ‖², 1] gives -½‖x - z‖²/ℓ²
        self._Zaug = np.zeros((G, Mc, d + 2))
        self._Z = self._Zaug[:, :, :d]  # scaled basis z/ℓ (view)
        self._Xd = np.zeros((G, Mc, d))  # raw basis inputs
        self._hzn = np.zeros((G, Mc))  # ½‖z/ℓ‖²
        # Q = (K_ZZ + εI)⁻¹ and C̃ (C = κ C̃) per group, lower triangle valid, stored *contiguously* as m×m in the
        # first m² entries of a flat buffer, so that BLAS works on the m points held, not on the capacity
        self._Qbuf = np.zeros((G, Mc * Mc))
        self._Cbuf = np.zeros((G, Mc * Mc))
        self._scratch = np.zeros(Mc * Mc)
        self._alpha = np.zeros((G, Mc, R))
        self._kappa = [1.0] * G
        self._m = [0] * G  # basis points held per group
        self._lay = [0] * G  # layout size L >= m of the stored Q, C̃ (L = M + 1 once the budget is full)
        # views handed to BLAS (Fortran-ordered transposes of C-ordered blocks: lower C-triangle = upper F-triangle)
        self._alphaT = [self._alpha[g].T for g in range(G)]
        self._Q, self._C, self._QT, self._CT = [None] * G, [None] * G, [None] * G, [None] * G
        self._Qdiag, self._Cdiag = [None] * G, [None] * G
        self._kv, self._Ckv, self._Qkv, self._sv = [None] * G, [None] * G, [None] * G, [None] * G

    def _allocate_step_buffers(self, G: int, R: int, d: int, p: int) -> None:
        """Scratch arrays of one predict / update, so the step path allocates nothing."""
        Mc = self._Mc
        self._dx = np.zeros(d)
        self._xs_aug = kernels.query_rows(np.zeros((G, d)), np.zeros(G))  # query layout of the step's x
        self._xs = self._xs_aug[:, :d]  # x̃/ℓ (view)
        self._hxsn = self._xs_aug[:, d]  # ½‖x̃/ℓ‖² (view)
        self._xs2 = np.zeros((G, d))
        self._xs_col = self._xs_aug.reshape(G, d + 2, 1)
        self._k = np.zeros((G, Mc))
        self._k_col = self._k.reshape(G, Mc, 1)
        self._k_row = self._k.reshape(G, 1, Mc)
        self._Ck = np.zeros((G, Mc))
        self._Ck_col = self._Ck.reshape(G, Mc, 1)
        self._Qk = np.zeros((G, Mc))
        self._Qk_col = self._Qk.reshape(G, Mc, 1)
        self._s = np.zeros((G, Mc))
        self._mu = np.zeros((G, 1, R))
        self._mu_flat = self._mu.reshape(p)
        self._kck = np.zeros((G, 1, 1))
        self._kck_flat = self._kck.reshape(G)
        self._kqk = np.zeros((G, 1, 1))
        self._var = np.zeros(G)
        self._yt = np.zeros(p)
        self._yt_g = self._yt.reshape(G, 1, R)
        self._e = np.zeros((G, 1, R))
        self._e_rows = [self._e[g, 0] for g in range(G)]
        self._a_row = np.zeros(R)
        self._colq = np.zeros(Mc)
        self._colc = np.zeros(Mc)
        self._colt = np.zeros(Mc)
        self._score = np.zeros(Mc)
        self._den = np.zeros(Mc)
        self._a2 = np.zeros((Mc, R))
        self._last_x = np.zeros(d)
        self._xdiff = np.zeros(d)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all data: empty dictionary (or the fixed basis with the prior posterior)."""
        for a in (self._Zaug, self._Xd, self._hzn, self._Qbuf, self._Cbuf, self._alpha):
            a.fill(0.0)
        self._kappa[:] = [1.0] * self.n_groups
        self._m[:] = [0] * self.n_groups
        self._lay[:] = [0] * self.n_groups
        for g in range(self.n_groups):
            self._views(g)
        self._cache_version = -1
        self._version += 1
        self.n_updates = self.n_inserted = self.n_deleted = self._since_refactor = 0
        self.fixed_basis = False
        if self._basis is not None:
            self._set_basis_arrays(self._basis)
            self.fixed_basis = True

    def _set_basis_arrays(self, B: np.ndarray) -> None:
        m = B.shape[0]
        for g in range(self.n_groups):
            zs, self._hzn[g, :m] = kernels.scaled(B, self._x_offset, self._inv_ell[g])  # z/ℓ, ½‖z/ℓ‖²
            self._Z[g, :m] = zs
            self._Xd[g, :m] = B
            self._m[g] = m
            self._resize(g, m, keep=False)
        self._sync_aug()
        self.refactorize(repair_c=False)

    def _views(self, g: int) -> None:
        """(Re)build the L×L views of group g's Q, C̃ and the length-L views of its step vectors."""
        m = self._lay[g]
        for name, buf in (("Q", self._Qbuf), ("C", self._Cbuf)):
            A = buf[g, :m * m].reshape(m, m)
            getattr(self, "_" + name)[g] = A
            getattr(self, "_" + name + "T")[g] = A.T  # Fortran-ordered view for BLAS
            getattr(self, "_" + name + "diag")[g] = np.diagonal(A)
        for v in (self._Ck, self._Qk, self._s):
            v[g, m:] = 0.0
        self._kv[g] = self._k[g, :m]
        self._Ckv[g] = self._Ck[g, :m]
        self._Qkv[g] = self._Qk[g, :m]
        self._sv[g] = self._s[g, :m]

    def _resize(self, g: int, m_new: int, keep: bool = True) -> None:
        """Change the layout size L of group g to m_new, keeping the leading block of Q and C̃ (new rows zero).

        O(L²), only while the dictionary fills up: once full, the layout stays at M + 1 (the spare row takes the
        incoming point before a deletion)."""
        m = self._lay[g]
        n2 = m_new * m_new
        for buf in (self._Qbuf[g], self._Cbuf[g]):
            if keep and m > 0:
                mm = min(m, m_new)
                tmp = self._scratch[:n2].reshape(m_new, m_new)
                tmp[:mm, :mm] = buf[:m * m].reshape(m, m)[:mm, :mm]
                tmp[mm:, :] = 0.0
                tmp[:, mm:] = 0.0
                buf[:n2] = self._scratch[:n2]
            else:
                buf[:n2] = 0.0
        self._lay[g] = m_new
        self._views(g)

    def _sync_aug(self) -> None:
        """Rewrite the basis layout of every group from Z and hzn (empty slots all zero)."""
        for g in range(self.n_groups):
            m = self._m[g]
            self._Zaug[g, m:] = 0.0
            kernels.basis_rows(self._Z[g, :m], self._hzn[g, :m], out=self._Zaug[g, :m])

    @property
    def size(self) -> list[int]:
        """Current number of basis points per group."""
        return list(self._m)

    def dictionary(self, group: int = 0) -> np.ndarray:
        """Copy of the raw basis inputs of a group.

        Parameters
        ----------
        group : int, optional
            Dictionary group (0 when the dictionary is shared; else the output index).

        Returns
        -------
        numpy.ndarray
            The basis inputs, shape ``(m, d)``.
        """
        return self._Xd[group, :self._m[group]].copy()

    def mean_weights(self, output: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        r"""The posterior mean of one output in closed form, for use outside numpy (e.g. as a CasADi expression).

        The copies satisfy :math:`\mu(x) = y_0 + \sum_i w_i \exp(-\tfrac12\|(x - z_i)\odot s\|^2)`, equal to
        :meth:`predict`'s mean.

        Parameters
        ----------
        output : int, optional
            Output index.

        Returns
        -------
        Z : numpy.ndarray
            The raw basis inputs, shape ``(m, d)``.
        s : numpy.ndarray
            The inverse lengthscales in raw input units ``s = 1/(x_s ℓ)``, shape ``(d,)``.
        w : numpy.ndarray
            The weights in output units ``w = y_s σ_f α``, shape ``(m,)``.
        y0 : float
            The offset ``y_o``.
        """
        if not (isinstance(output, (int, np.integer)) and 0 <= output < self.n_outputs):
            raise ValueError(f"output must be an int in [0, {self.n_outputs}); got {output!r}")
        g = self.group_of_output(int(output))
        r = int(output) - g * self._R
        m = self._m[g]
        w = self._y_gain[output] * self._alpha[g, :m, r]  # w = y_s σ_f α
        return (self._Xd[g, :m].copy(), self._inv_ell[g].copy(), np.array(w), float(self._y_offset[output]))

    def group_of_output(self, j: int) -> int:
        """Dictionary group that serves output ``j`` (0 when the dictionary is shared).

        Parameters
        ----------
        j : int
            Output index.

        Returns
        -------
        int
            The group index.
        """
        return 0 if self.share_dictionary else j

    # ------------------------------------------------------------------ step path
    def _kernel(self, x: np.ndarray) -> None:
        """k_g = φ(-½‖(x - z)/ℓ_g‖²) for every group and basis slot, into self._k (an empty slot, an all-zero basis
        row, gives φ(0) = 1, which meets zero rows of α, Q and C)."""
        _scale(x, self._x_offset, self._inv_ell, self._xs, self._hxsn, self._dx, self._xs2)  # x̃/ℓ, ½‖x̃/ℓ‖²
        self._kern_eval(self._Zaug, self._xs_col, self._k_col)  # k = φ(zᵀx - ½‖x‖² - ½‖z‖²)

    def predict(self, x: np.ndarray, mean_out: np.ndarray, var_out: np.ndarray | None = None, *,
                include_noise: bool = False) -> np.ndarray:
        r"""Posterior mean (and variance) of every output at ``x``, written into caller buffers.

        .. math:: \mu_j = y_{o,j} + y_{s,j}\sigma_{f,j}\,k^\top\alpha_j, \qquad
                  \sigma_j^2 = y_{s,j}^2\sigma_{f,j}^2\,(1 + k^\top C k)\;[+\,y_{s,j}^2\sigma_{n,j}^2]

        Parameters
        ----------
        x : numpy.ndarray
            Query input, shape ``(d,)``, float64.
        mean_out : numpy.ndarray
            Buffer ``(p,)`` float64, overwritten with the posterior means.
        var_out : numpy.ndarray or None, optional
            Buffer ``(p,)`` float64, overwritten with the latent variance (plus noise if ``include_noise``).
        include_noise : bool, optional
            Add the observation noise variance to ``var_out``.

        Returns
        -------
        numpy.ndarray
            ``mean_out``.
        """
        check_vector("x", x, self.n_inputs)
        p = self.n_outputs
        if mean_out.shape != (p,) or mean_out.dtype != np.float64:
            raise ValueError(f"mean_out must be a float64 array of shape ({p},); got {mean_out.dtype} {mean_out.shape}")
        if var_out is not None and (var_out.shape != (p,) or var_out.dtype != np.float64):
            raise ValueError(f"var_out must be a float64 array of shape ({p},); got {var_out.dtype} {var_out.shape}")
        self._kernel(x)
        np.matmul(self._k_row, self._alpha, out=self._mu)  # kᵀα
        np.multiply(self._mu_flat, self._y_gain, out=mean_out)
        mean_out += self._y_offset  # μ = y_o + y_s σ_f kᵀα
        if var_out is not None:
            CT, kap, kv, Ckv, msz = self._CT, self._kappa, self._kv, self._Ckv, self._lay
            for g in range(self.n_groups):
                if msz[g]:
                    _dsymv(kap[g], CT[g], kv[g], beta=0.0, y=Ckv[g], overwrite_y=1)  # Ck = κ C̃ k
            np.matmul(self._k_row, self._Ck_col, out=self._kck)  # kᵀCk
            np.add(self._kck_flat, 1.0, out=self._var)  # ṽ = k(x,x) + kᵀCk
            np.maximum(self._var, 0.0, out=self._var)
            np.multiply(self._var_gain, self._var, out=var_out)  # σ² = y_s² σ_f² ṽ
            if include_noise:
                var_out += self._noise_gain
            np.copyto(self._last_x, x)
            self._cache_version = self._version  # k and Ck of this x may serve the next update
        else:
            self._cache_version = -1  # k was overwritten, Ck was not computed
        return mean_out

    def update(self, x: np.ndarray, y: np.ndarray) -> None:
        """Absorb one sample ``(x, y)``; O(M²) per group. NaN/Inf or wrong shapes raise and leave the model unchanged.

        Parameters
        ----------
        x : numpy.ndarray
            Input, shape ``(d,)``, float64.
        y : numpy.ndarray
            One target per output, shape ``(p,)``, float64.
        """
        check_vector("x", x, self.n_inputs)
        check_vector("y", y, self.n_outputs)
        G = self.n_groups
        Ck, Qk, s = self._Ck, self._Qk, self._s
        kap, msz, kv = self._kappa, self._lay, self._kv
        cached = self._cache_version == self._version
        if cached:
            np.subtract(x, self._last_x, out=self._xdiff)
            cached = not self._xdiff.any()
        if not cached:
            self._kernel(x)
            for g in range(G):
                if msz[g]:
                    _dsymv(kap[g], self._CT[g], kv[g], beta=0.0, y=self._Ckv[g], overwrite_y=1)  # Ck = κ C̃ k
        if self.forgetting < 1.0:
            lam = self.forgetting
            for g in range(G):
                kap[g] *= lam  # C ← λ C (lazy)
            Ck *= lam
            self._alpha *= self._sqrt_lam  # α ← √λ α
        for g in range(G):
            if msz[g]:
                _dsymv(1.0, self._QT[g], kv[g], beta=0.0, y=self._Qkv[g], overwrite_y=1)  # ê = Q k
        np.matmul(self._k_row, self._Qk_col, out=self._kqk)  # kᵀQk
        np.matmul(self._k_row, self._Ck_col, out=self._kck)  # kᵀCk
        np.subtract(y, self._y_offset, out=self._yt)
        self._yt *= self._y_gain_inv  # ỹ = (y - y_o)/(y_s σ_f)
        np.matmul(self._k_row, self._alpha, out=self._mu)  # kᵀα
        np.subtract(self._yt_g, self._mu, out=self._e)  # innovation ỹ - kᵀα
        kqk = self._kqk.ravel().tolist()
        kck = self._kck.ravel().tolist()
        for g in range(G):
            gamma = self._kdiag_q - kqk[g]  # γ = k(x,x) + ε - kᵀQk
            m = self._m[g]
            if gamma > self._thr and not self.fixed_basis:
                den = self._rho[g] + max(1.0 + kck[g], 0.0)  # σ_n² + k(x,x) + kᵀCk
                sg = Ck[g]
                sg[m] = 1.0  # s = [Ck; 1]
                qg = Qk[g]
                qg[m] = -1.0  # [ê; -1]
                if m + 1 > self._lay[g]:
                    self._resize(g, m + 1)  # new zero row/column m in Q and C̃
                _dger(1.0 / den, self._e_rows[g], sg, a=self._alphaT[g], overwrite_a=1)  # α += e s/den
                _dsyr(-1.0 / (den * kap[g]), self._Ckv[g], a=self._CT[g], overwrite_a=1)  # C -= s sᵀ/den
                _dsyr(1.0 / gamma, self._Qkv[g], a=self._QT[g], overwrite_a=1)  # Q += [ê;-1][ê;-1]ᵀ/γ
                kernels.basis_rows(self._xs[g], self._hxsn[g], out=self._Zaug[g, m])  # z = x̃/ℓ joins
                self._hzn[g, m] = self._hxsn[g]
                self._Xd[g, m] = x
                self._m[g] = m + 1
                self.n_inserted += 1
                if m + 1 > self.budget:
                    self._delete(g, self._select(g))
            else:
                if not m:
                    continue
                sg = s[g]
                np.add(Ck[g], Qk[g], out=sg)  # s = (C + Q) k
                den = self._rho[g] + max(kck[g] + kqk[g], 0.0)  # σ_n² + kᵀ(C + Q)k
                _dger(1.0 / den, self._e_rows[g], sg, a=self._alphaT[g], overwrite_a=1)  # α += e s/den
                _dsyr(-1.0 / (den * kap[g]), self._sv[g], a=self._CT[g], overwrite_a=1)  # C -= s sᵀ/den
            if kap[g] < 1e-150:  # renormalize the lazy forgetting factor
                self._C[g] *= kap[g]
                kap[g] = 1.0
        self._version += 1
        self.n_updates += 1
        self._since_refactor += 1
        if self.refactor_every and self._since_refactor >= self.refactor_every:
            self.refactorize()

    # ------------------------------------------------------------------ dictionary maintenance
    def _full_col(self, A: np.ndarray, j: int, out: np.ndarray) -> np.ndarray:
        """Column j of the symmetric m×m matrix whose lower triangle is stored in A (zero-padded to len(out))."""
        m = A.shape[0]
        out[:j] = A[j, :j]
        out[j:m] = A[j:, j]
        out[m:] = 0.0
        return out

    def _select(self, g: int) -> int:
        """Index of the basis point with the smallest score ε_i = Σ_r α_ir² / (Q_ii + C_ii)."""
        m = self._m[g]
        den = self._den[:m]
        score = self._score[:m]
        np.multiply(self._Cdiag[g][:m], self._kappa[g], out=den)
        den += self._Qdiag[g][:m]  # Q_ii + C_ii
        np.maximum(den, 1e-300, out=den)
        np.multiply(self._alpha[g], self._alpha[g], out=self._a2)
        np.add.reduce(self._a2[:m], axis=1, out=score)  # Σ_r α_ir²
        score /= den
        return int(np.argmin(score))

    def _delete(self, g: int, j: int) -> None:
        """Remove basis point j of group g (Csató & Opper deletion equations), then move the last point into j."""
        Q, C, al = self._Q[g], self._C[g], self._alpha[g]
        kap = self._kappa[g]
        qc = self._full_col(Q, j, self._colq)
        cc = self._full_col(C, j, self._colc)
        qs = qc[j]  # q* = Q_jj
        cs = cc[j]  # c̃* = C̃_jj
        qc[j] = 0.0
        cc[j] = 0.0
        np.copyto(self._a_row, al[j])
        m = self._m[g]
        L = self._lay[g]
        qm, cm = qc[:L], cc[:L]
        _dger(-1.0 / qs, self._a_row, qc, a=self._alphaT[g], overwrite_a=1)  # α -= α_j Q*/q*
        _dsyr(cs / (qs * qs), qm, a=self._CT[g], overwrite_a=1)  # C += c* Q*Q*ᵀ/q*²
        _dsyr2(-1.0 / qs, qm, cm, a=self._CT[g], overwrite_a=1)  # C -= (Q*C*ᵀ + C*Q*ᵀ)/q*
        _dsyr(-1.0 / qs, qm, a=self._QT[g], overwrite_a=1)  # Q -= Q*Q*ᵀ/q*
        del kap
        last = m - 1
        for A in (Q, C):
            A[j, :] = 0.0
            A[:, j] = 0.0
        al[j] = 0.0
        if j != last:
            for A in (Q, C):
                col = self._full_col(A, last, self._colt)[:L]
                col[j] = col[last]
                col[last] = 0.0
                A[j, :] = col
                A[:, j] = col
                A[last, :] = 0.0
                A[:, last] = 0.0
            al[j] = al[last]
            al[last] = 0.0
            self._Zaug[g, j] = self._Zaug[g, last]
            self._Xd[g, j] = self._Xd[g, last]
            self._hzn[g, j] = self._hzn[g, last]
        self._Zaug[g, last] = 0.0
        self._Xd[g, last] = 0.0
        self._hzn[g, last] = 0.0
        self._m[g] = last
        self.n_deleted += 1

    def refactorize(self, repair_c: bool = True) -> None:
        """Recompute Q = (K_ZZ + εI)⁻¹ from the dictionary and project C onto 0 ⪯ K + KCK ⪯ K. O(M³) per group.

        Called automatically every ``refactor_every`` updates; call it between trials to keep the step path
        free of this cost. Exact arithmetic leaves the posterior unchanged.

        Parameters
        ----------
        repair_c : bool, optional
            Keep C, projected as above; ``False`` resets C to zero (used while the working memory is built).
        """
        for g in range(self.n_groups):
            m = self._m[g]
            Csym = None
            if m > 0 and repair_c:
                Cl = np.tril(self._C[g][:m, :m])
                Csym = self._kappa[g] * (Cl + np.tril(Cl, -1).T)  # C = κ C̃, symmetric
            self._Q[g].fill(0.0)
            self._C[g].fill(0.0)
            self._kappa[g] = 1.0
            if m == 0:
                continue
            K = self._kern.gram(self._Z[g, :m], self._hzn[g, :m])  # K_ZZ
            K[np.diag_indices(m)] += self.jitter  # K_ZZ + εI
            L = np.linalg.cholesky(K)
            Linv = scipy.linalg.solve_triangular(L, np.eye(m), lower=True)
            self._Q[g][:m, :m] = Linv.T @ Linv  # Q = L⁻ᵀL⁻¹
            if Csym is not None:
                W = L.T @ Csym @ L + np.eye(m)  # W = L⁻¹ Σ_u L⁻ᵀ = I + Lᵀ C L ∈ [0, I]
                W = 0.5 * (W + W.T)
                w, V = np.linalg.eigh(W)
                tol = 1e-9
                if w.min() < -tol or w.max() > 1.0 + tol:
                    w = np.clip(w, 0.0, 1.0)
                    Csym = Linv.T @ ((V * (w - 1.0)) @ V.T) @ Linv  # C = L⁻ᵀ (W - I) L⁻¹
                self._C[g][:m, :m] = 0.5 * (Csym + Csym.T)
        self._since_refactor = 0
        self._cache_version = -1
        self._version += 1

    # ------------------------------------------------------------------ batch helpers (allocate; not step path)
    def _sym(self, A: np.ndarray, m: int) -> np.ndarray:
        Al = np.tril(A[:m, :m])
        return Al + np.tril(Al, -1).T

    def predict_batch(self, X, *, include_noise: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance at many inputs (vectorized, allocating).

        Parameters
        ----------
        X : array_like
            Query inputs, shape ``(N, d)``.
        include_noise : bool, optional
            Add the observation noise variance to the variances.

        Returns
        -------
        mean, var : numpy.ndarray
            Posterior means and variances, shape ``(N, p)`` each.
        """
        X = as_matrix("X", X)
        if X.shape[1] != self.n_inputs:
            raise ValueError(f"X must have {self.n_inputs} columns; got shape {X.shape}")
        N = X.shape[0]
        G, R = self.n_groups, self._R
        mean = np.empty((N, self.n_outputs))
        var = np.empty((N, self.n_outputs))
        for g in range(G):
            m = self._m[g]
            Kx = self._kern.cross(*kernels.scaled(X, self._x_offset, self._inv_ell[g]),
                                  self._Z[g, :m], self._hzn[g, :m])  # k_Z(x), (N, m)
            mu = Kx @ self._alpha[g, :m]  # kᵀα, (N, R)
            Cs = self._kappa[g] * self._sym(self._C[g], m)
            v = np.maximum(1.0 + np.einsum("nm,nm->n", Kx @ Cs, Kx), 0.0)  # 1 + kᵀCk
            cols = slice(g * R, (g + 1) * R)
            mean[:, cols] = mu
            var[:, cols] = v[:, None]
        mean = self._y_offset + self._y_gain * mean
        var = self._var_gain * var
        if include_noise:
            var = var + self._noise_gain
        return mean, var

    def fit_batch(self, X, Y, basis=None) -> "SparseOnlineGP":
        r"""Batch posterior (no forgetting) of the data (X, Y) on a basis, replacing the working memory.

        DTC on the basis Z (default: X itself, the exact GP, if it fits in the budget). With
        :math:`K_{ZZ}+\epsilon I = LL^\top`, :math:`V = L^{-1}K_{ZX}`, :math:`B = I + VV^\top/\rho`:

        .. math:: C = L^{-\top}(B^{-1} - I)L^{-1},\qquad \alpha = L^{-\top}B^{-1}V\tilde y/\rho .

        Sequential :meth:`update` calls on the same basis reproduce this (the test suite checks it).

        Parameters
        ----------
        X : array_like
            Inputs, shape ``(N, d)``.
        Y : array_like
            Targets, shape ``(N, p)``.
        basis : array_like, optional
            The basis Z, shape ``(m, d)`` with m <= budget (default: ``X``).

        Returns
        -------
        SparseOnlineGP
            This regressor (for chaining).
        """
        X = as_matrix("X", X)
        Y = as_matrix("Y", Y)
        if X.shape[1] != self.n_inputs or Y.shape != (X.shape[0], self.n_outputs):
            raise ValueError(f"X must be (N, {self.n_inputs}) and Y (N, {self.n_outputs}); got {X.shape}, {Y.shape}")
        B = X if basis is None else as_matrix("basis", basis)
        if B.shape[0] > self.budget:
            raise ValueError(f"basis of {B.shape[0]} points exceeds budget={self.budget}")
        keep_fixed = self._basis
        self._basis = None
        self.reset()
        self._basis = keep_fixed
        self._set_basis_arrays(B)
        self.fixed_basis = keep_fixed is not None
        Yt = (Y - self._y_offset) * self._y_gain_inv  # ỹ
        m = B.shape[0]
        R = self._R
        for g in range(self.n_groups):
            zs, hz = self._Z[g, :m], self._hzn[g, :m]
            Kzz = self._kern.gram(zs, hz) + self.jitter * np.eye(m)  # K_ZZ + εI
            Kzx = self._kern.cross(zs, hz, *kernels.scaled(X, self._x_offset, self._inv_ell[g]))  # K_ZX
            L = np.linalg.cholesky(Kzz)
            V = scipy.linalg.solve_triangular(L, Kzx, lower=True)  # V = L⁻¹K_ZX
            rho = self._rho[g]
            Bm = np.eye(m) + V @ V.T / rho  # B = I + VVᵀ/ρ
            Lb = np.linalg.cholesky(Bm)
            Binv = scipy.linalg.cho_solve((Lb, True), np.eye(m))
            Linv = scipy.linalg.solve_triangular(L, np.eye(m), lower=True)
            Cg = Linv.T @ (Binv - np.eye(m)) @ Linv  # C = L⁻ᵀ(B⁻¹ - I)L⁻¹
            yg = Yt[:, g * R:(g + 1) * R]
            self._alpha[g, :m] = Linv.T @ (Binv @ (V @ yg)) / rho  # α = L⁻ᵀB⁻¹Vỹ/ρ
            self._C[g][:m, :m] = 0.5 * (Cg + Cg.T)
            self._kappa[g] = 1.0
        self.n_updates = X.shape[0]
        self._version += 1
        self._cache_version = -1
        return self

    def refitted(self, X, Y, *, fit_kwargs: dict | None = None, **kwargs) -> "SparseOnlineGP":
        """A new regressor with hyperparameters re-fitted (GPyTorch) on the batch (X, Y) and the same options.

        Its working memory is rebuilt by streaming (X, Y). For periodic refits outside the control step: build
        it in a background or between-trial phase, then swap it in.

        Parameters
        ----------
        X : array_like
            Inputs, shape ``(N, d)``.
        Y : array_like
            Targets, shape ``(N, p)``.
        fit_kwargs : dict, optional
            Keyword arguments of :func:`~gp_control.gp.fit_hyperparameters`.
        **kwargs
            Options of the new regressor that replace this one's (``budget``, ``forgetting``, …).

        Returns
        -------
        SparseOnlineGP
            The new regressor; this one is unchanged.
        """
        from gp_control.gp.hyperparameters import fit_hyperparameters

        X = as_matrix("X", X)
        Y = as_matrix("Y", Y)
        hyper = fit_hyperparameters(X, Y, shared=self.share_dictionary, **(fit_kwargs or {}))
        opts = dict(budget=self.budget, novelty_threshold=self.novelty_threshold, forgetting=self.forgetting,
                    share_dictionary=self.share_dictionary, jitter=self.jitter, min_novelty=self.min_novelty,
                    refactor_every=self.refactor_every, min_noise_ratio=self.min_noise_ratio, basis=self._basis)
        opts.update(kwargs)
        new = SparseOnlineGP(hyper, **opts)
        for i in range(X.shape[0]):
            new.update(X[i], Y[i])
        return new

    # ------------------------------------------------------------------ persistence
    def save(self, path) -> None:
        """Write hyperparameters, options and working memory to an ``.npz`` file.

        Parameters
        ----------
        path : str or pathlib.Path
            Destination file.
        """
        h = self.hyper.to_dict()
        np.savez(
            path, format_version=_FORMAT_VERSION,
            **{f"hyper_{k}": v for k, v in h.items()},
            options=np.array([self.budget, self.novelty_threshold, self.forgetting, float(self.share_dictionary),
                              self.jitter, self.min_novelty, self.refactor_every, self.min_noise_ratio],
                             dtype=float),
            basis=np.zeros((0, self.n_inputs)) if self._basis is None else self._basis,
            has_basis=self._basis is not None, fixed_basis=self.fixed_basis,
            Z=self._Z, Xd=self._Xd, hzn=self._hzn, Q=self._Qbuf, C=self._Cbuf, alpha=self._alpha,
            kappa=np.array(self._kappa), m=np.array(self._m), lay=np.array(self._lay),
            counters=np.array([self.n_updates, self.n_inserted, self.n_deleted, self._since_refactor]),
        )

    @classmethod
    def load(cls, path) -> "SparseOnlineGP":
        """Rebuild a regressor saved with :meth:`save` (predictions are bit-identical).

        Parameters
        ----------
        path : str or pathlib.Path
            The ``.npz`` file.

        Returns
        -------
        SparseOnlineGP
            The regressor with its hyperparameters, options and working memory.
        """
        with np.load(path, allow_pickle=False) as f:
            if int(f["format_version"]) != _FORMAT_VERSION:
                raise ValueError(f"{path}: unsupported format_version {int(f['format_version'])}")
            hyper = GPHyperparameters.from_dict({k[6:]: f[k] for k in f.files if k.startswith("hyper_")})
            o = f["options"]
            gp = cls(hyper, int(o[0]), novelty_threshold=float(o[1]), forgetting=float(o[2]),
                     share_dictionary=bool(o[3]), jitter=float(o[4]), min_novelty=float(o[5]),
                     refactor_every=int(o[6]), min_noise_ratio=float(o[7]), basis=f["basis"] if bool(f["has_basis"]) else None)
            for name, attr in (("Z", "_Z"), ("Xd", "_Xd"), ("hzn", "_hzn"), ("Q", "_Qbuf"), ("C", "_Cbuf"),
                               ("alpha", "_alpha")):
                src = f[name]
                dst = getattr(gp, attr)
                if src.shape != dst.shape:
                    raise ValueError(f"{path}: array {name} has shape {src.shape}, expected {dst.shape}")
                np.copyto(dst, src)
            gp._kappa[:] = f["kappa"].tolist()
            gp._m[:] = [int(v) for v in f["m"]]
            gp._lay[:] = [int(v) for v in f["lay"]]
            for g in range(gp.n_groups):
                gp._views(g)
            gp._sync_aug()
            gp.fixed_basis = bool(f["fixed_basis"])
            c = f["counters"]
            gp.n_updates, gp.n_inserted, gp.n_deleted, gp._since_refactor = (int(v) for v in c)
        gp._version += 1
        return gp
