"""The kernel module against independent computations (GPyTorch's ScaleKernel(RBFKernel), a plain loop over the
definition), its buffer contract and shapes, bad input, the allocation-free step form, and a second kernel plugged
in at the one place the module docstring names.

Tolerance: the expansion t = uᵀv − ½‖u‖² − ½‖v‖² of −½‖u − v‖² loses absolute accuracy of about
eps·(‖u‖² + ‖v‖²) to cancellation (GPyTorch's distance does the same); k = φ(t) inherits it as a relative error
(|φ'(t)/φ(t)| ≤ 1 for SE). Entries are compared at ``rtol_ij = 16 eps (1 + ½‖u_i‖² + ½‖v_j‖²)``: 16 covers the
few roundings in the dot product, the norms and exp.
"""
import math
import subprocess
import sys

import numpy as np
import pytest

from gp_control.gp import GPHyperparameters, SparseOnlineGP, kernels
from gp_control.gp.kernels import SE, StationaryKernel
from tests.alloc import step_memory

EPS = np.finfo(float).eps


def _hyper(seed=0, p=2, d=5):
    rng = np.random.default_rng(seed)
    return GPHyperparameters(rng.uniform(0.3, 3.0, (p, d)), rng.uniform(0.4, 2.0, p), np.full(p, 0.05),
                             x_offset=rng.normal(size=d), x_scale=rng.uniform(0.5, 2.0, d),
                             y_offset=rng.normal(size=p), y_scale=rng.uniform(0.5, 2.0, p))


def _points(h, n, seed, spread=2.0):
    rng = np.random.default_rng(seed)
    return h.x_offset + spread * h.x_scale * rng.normal(size=(n, h.n_inputs))


def _rtol(h, j, A, B):
    """rtol_ij = 16 eps (1 + ½‖u_i‖² + ½‖v_j‖²) (module docstring)."""
    _, ha = kernels.scaled(A, h.x_offset, h.input_gain[j])
    _, hb = kernels.scaled(B, h.x_offset, h.input_gain[j])
    return 16 * EPS * (1.0 + ha[:, None] + hb[None, :])


def _loop_se(h, j, A, B):
    """σ_f² exp(−½ Σ_i ((a_i − b_i)/(x_s,i ℓ_i))²), one pair at a time, from the difference (no expansion)."""
    K = np.empty((len(A), len(B)))
    for a in range(len(A)):
        for b in range(len(B)):
            r2 = sum(((A[a, i] - B[b, i]) / (h.x_scale[i] * h.lengthscale[j, i])) ** 2 for i in range(h.n_inputs))
            K[a, b] = h.signal_var[j] * math.exp(-0.5 * r2)
    return K


def _gpytorch_kernel(h, j, A, B, base=None):
    """GPyTorch's ScaleKernel(base) (default RBFKernel, ARD) on the normalized inputs, built here independently."""
    import gpytorch
    import torch

    base = gpytorch.kernels.RBFKernel(ard_num_dims=h.n_inputs) if base is None else base
    k = gpytorch.kernels.ScaleKernel(base).double()
    k.base_kernel.lengthscale = torch.as_tensor(h.lengthscale[j].copy())
    k.outputscale = torch.tensor(float(h.signal_var[j]), dtype=torch.float64)
    with torch.no_grad():
        return k(torch.as_tensor((A - h.x_offset) / h.x_scale),
                 torch.as_tensor((B - h.x_offset) / h.x_scale)).to_dense().numpy()


def _assert_close(K, ref, rtol):
    err = np.abs(K - ref)
    assert np.all(err <= rtol * np.abs(ref)), float(np.max(err / (rtol * np.abs(ref))))


def test_se_equals_a_plain_loop_and_gpytorch_rbf():
    h = _hyper()
    A = _points(h, 30, 1)
    B = _points(h, 20, 2)
    B[:3] = A[:3]  # coincident pairs (k = σ_f²)
    B[3] = A[4] + 1e-7  # a near pair
    B[4:6] = A[5:7] + 8.0 * h.x_scale  # far pairs
    for j in range(h.n_outputs):
        K = h.kernel(j, A, B)
        assert K.shape == (30, 20) and K.dtype == np.float64
        assert K.min() < 1e-10 * K.max()  # far pairs: the relative check covers the range of k
        rtol = _rtol(h, j, A, B)
        _assert_close(K, _loop_se(h, j, A, B), rtol)
        _assert_close(K, _gpytorch_kernel(h, j, A, B), rtol)
        G = h.kernel(j, A)
        _assert_close(G, _gpytorch_kernel(h, j, A, A), _rtol(h, j, A, A))


def test_gram_is_exactly_symmetric_with_unit_diagonal():
    h = _hyper(seed=3)
    A = _points(h, 700, 4)  # more rows than one mirroring block
    for j in range(h.n_outputs):
        u, hu = kernels.scaled(A, h.x_offset, h.input_gain[j])
        G = SE.gram(u, hu)
        np.testing.assert_array_equal(G, G.T)
        assert np.all(np.abs(np.diag(G) - 1.0) <= 16 * EPS * (1.0 + 2 * hu))  # φ(0) = 1
        np.testing.assert_array_equal(np.tril(G), np.tril(SE.cross(u, hu, u, hu)))  # same numbers as cross


def test_scale_and_layouts():
    h = _hyper(seed=5)
    A = _points(h, 8, 6)
    u, hu = kernels.scaled(A, h.x_offset, h.input_gain[1])
    np.testing.assert_allclose(u, (A - h.x_offset) / h.x_scale / h.lengthscale[1], rtol=4 * EPS)
    np.testing.assert_allclose(hu, 0.5 * np.sum(u * u, 1), rtol=4 * EPS)
    q, b = kernels.query_rows(u, hu), kernels.basis_rows(u, hu)
    np.testing.assert_array_equal(q, np.c_[u, hu, np.ones(8)])
    np.testing.assert_array_equal(b, np.c_[u, -np.ones(8), -hu])
    # a · b' = uᵀv − h − h' = −½‖u − v‖²
    r2 = np.sum((u[:, None, :] - u[None, :, :]) ** 2, -1)
    np.testing.assert_allclose(q @ b.T, -0.5 * r2, rtol=0, atol=16 * EPS * (1 + 2 * hu.max()))


def test_out_buffer_contract_and_bad_input():
    h = _hyper(seed=7)
    u, hu = kernels.scaled(_points(h, 6, 8), h.x_offset, h.input_gain[0])
    v, hv = kernels.scaled(_points(h, 4, 9), h.x_offset, h.input_gain[0])
    out = np.full((6, 4), np.nan)
    assert SE.cross(u, hu, v, hv, out=out) is out and np.all(np.isfinite(out))
    np.testing.assert_array_equal(out, SE.cross(u, hu, v, hv))
    sq = np.full((6, 6), np.nan)
    assert SE.gram(u, hu, out=sq) is sq and np.all(np.isfinite(sq))
    assert SE.cross(u[:0], hu[:0], v, hv).shape == (0, 4) and SE.cross(u, hu, v[:0], hv[:0]).shape == (6, 0)
    with pytest.raises(ValueError, match=r"out must be a float64 array of shape \(6, 4\); got float64 \(4, 6\)"):
        SE.cross(u, hu, v, hv, out=np.empty((4, 6)))
    with pytest.raises(ValueError, match=r"out must be a float64 array of shape \(6, 6\); got float32"):
        SE.gram(u, hu, out=np.empty((6, 6), dtype=np.float32))
    with pytest.raises(ValueError, match=r"v must have shape \(rows, 5\); got shape \(4, 3\)"):
        SE.cross(u, hu, v[:, :3], hv)
    with pytest.raises(ValueError, match=r"half squared norms of u must have shape \(6,\); got shape \(5,\)"):
        SE.gram(u, hu[:5])
    with pytest.raises(TypeError, match="numpy arrays"):
        SE.gram(u.tolist(), hu)
    with pytest.raises(ValueError, match=r"X must have shape \(N, 5\); got shape \(3, 4\)"):
        kernels.scaled(np.zeros((3, 4)), h.x_offset, h.input_gain[0])
    bad = np.zeros((3, 5))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"B must be finite; got non-finite entries at flat index \[7\]"):
        h.kernel(0, np.zeros((2, 5)), bad)
    with pytest.raises(ValueError, match=r"A must have shape \(N, 5\); got shape \(5,\)"):
        h.kernel(0, np.zeros(5))


def test_step_form_equals_the_batch_form_and_does_not_allocate():
    """The online GP's layout: basis rows (G, M, d+2) of each group, one query column per group; evaluate() gives
    every group's kernel vector in one call, equal to the batch cross-kernel, without allocating."""
    h = _hyper(seed=9, p=3, d=7)
    G, M, d = 3, 50, 7
    Z = _points(h, M, 10)
    X = _points(h, 200, 11)
    gain = h.input_gain
    basis = np.zeros((G, M, d + 2))
    for g in range(G):
        kernels.basis_rows(*kernels.scaled(Z, h.x_offset, gain[g]), out=basis[g])
    q = kernels.query_rows(np.zeros((G, d)), np.zeros(G))
    u, hq, diff, sq = q[:, :d], q[:, d], np.empty(d), np.empty((G, d))
    k = np.empty((G, M, 1))

    def step(i):
        kernels.scale(X[i], h.x_offset, gain, u, hq, diff, sq)
        SE.evaluate(basis, q.reshape(G, d + 2, 1), k)

    step(0)
    for g in range(G):
        ref = SE.cross(*kernels.scaled(X[:1], h.x_offset, gain[g]), *kernels.scaled(Z, h.x_offset, gain[g]))
        _assert_close(k[g, :, 0], ref[0], _rtol(h, g, X[:1], Z)[0])
    growth, peak = step_memory(step, steps=200)
    assert growth == 0 and peak < 2048, (growth, peak)  # no (M,)-sized temporaries: a (3, 50) array is 1.2 KB


@pytest.mark.parametrize("kernel", kernels.KERNELS, ids=lambda k: k.name)
def test_profile_contract(kernel):
    """Every kernel: in place, φ(0) = 1, values in [0, 1], non-increasing in r², finite at extreme distances."""
    t = -0.5 * np.r_[0.0, np.geomspace(1e-12, 1e3, 40), 1e30, 1e300]
    out = t.copy()
    assert kernel.profile(out, out=out) is out
    assert out[0] == 1.0
    assert np.all((out >= 0) & (out <= 1)) and np.all(np.diff(out) <= 0)
    assert out[-1] == 0.0
    assert kernel.evaluate(np.zeros((1, 3)), np.zeros((3, 1)), np.empty((1, 1)))[0, 0] == 1.0
    assert kernel.evaluate(np.ones((1, 1)), np.full((1, 1), 1e-300), np.empty((1, 1)))[0, 0] == 1.0  # t > 0 clipped


def test_importing_gp_does_not_import_torch():
    code = "import sys, gp_control.gp, gp_control.gp.gpytorch_reference; assert 'torch' not in sys.modules, 'torch'"
    subprocess.run([sys.executable, "-c", code], check=True)


# ------------------------------------------------------------------ a second kernel, plugged in at one place
def _matern32_profile(t, out):
    a = np.sqrt(-6.0 * t)  # √3 r, r² = -2t
    np.subtract(np.log1p(a), a, out=out)  # (1 + √3 r) e^{-√3 r} = exp(log1p(a) - a); a test double may allocate
    return np.exp(out, out=out)


def _matern32_gpytorch(d, batch_shape=None):
    import gpytorch
    import torch

    return gpytorch.kernels.MaternKernel(nu=1.5, ard_num_dims=d, batch_shape=torch.Size(batch_shape or ()))


MATERN32 = StationaryKernel("matern32", _matern32_profile, _matern32_gpytorch)


def test_a_second_kernel_reaches_every_consumer(monkeypatch):
    """Matérn 3/2 defined as the module docstring says and made the hyperparameters' kernel: the online GP (step and
    batch paths, budget >= N: the exact GP) equals GPyTorch's exact GP with MaternKernel(nu=1.5) at the rtol 1e-6 of
    test_references, and GPHyperparameters.kernel equals GPyTorch's MaternKernel (rtol as above, ×4: √ and log1p)."""
    import gpytorch

    from gp_control.gp.gpytorch_reference import gpytorch_posterior

    monkeypatch.setattr(GPHyperparameters, "stationary_kernel", MATERN32)
    h = _hyper(seed=12, p=2, d=3)
    X, Xt = _points(h, 40, 13, 1.0), _points(h, 15, 14, 1.0)
    Y = np.c_[np.sin(X[:, 0]), np.cos(X[:, 1])] + 0.1 * np.random.default_rng(15).normal(size=(40, 2))
    ref = _gpytorch_kernel(h, 1, X, Xt, gpytorch.kernels.MaternKernel(nu=1.5, ard_num_dims=3))
    _assert_close(h.kernel(1, X, Xt), ref, 4 * _rtol(h, 1, X, Xt))

    gp = SparseOnlineGP(h, budget=40, novelty_threshold=0.0, min_novelty=1e-12)
    for i in range(40):
        gp.update(X[i], Y[i])
    assert gp.size == [40, 40]
    ref_m, ref_v = gpytorch_posterior(h, X, Y, Xt)
    mean, var = np.empty((15, 2)), np.empty((15, 2))
    for i in range(15):
        gp.predict(Xt[i], mean[i], var[i])
    atol = 1e-9 * float(np.max(h.y_scale))
    for m, v in ((mean, var), gp.predict_batch(Xt), SparseOnlineGP(h, budget=40).fit_batch(X, Y).predict_batch(Xt)):
        np.testing.assert_allclose(m, ref_m, rtol=1e-6, atol=atol)
        np.testing.assert_allclose(v, ref_v, rtol=1e-6, atol=atol ** 2)
