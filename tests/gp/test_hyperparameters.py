"""Hyperparameter structure (validation, sharing, persistence) and the GPyTorch type-II ML fit."""
import numpy as np
import pytest

from gp_control.gp import GPHyperparameters, SparseOnlineGP, fit_hyperparameters


def test_validation_names_the_bad_value():
    with pytest.raises(ValueError, match="lengthscale must be > 0"):
        GPHyperparameters([[1.0, -1.0]], [1.0], [0.1])
    with pytest.raises(ValueError, match="noise_var"):
        GPHyperparameters([[1.0, 1.0]], [1.0], [np.nan])
    with pytest.raises(ValueError, match="inconsistent number of outputs"):
        GPHyperparameters(np.ones((2, 3)), [1.0, 1.0, 1.0], [0.1, 0.1])
    with pytest.raises(ValueError, match="x_scale"):
        GPHyperparameters([[1.0, 1.0]], [1.0], [0.1], x_scale=[1.0, 0.0])
    h = GPHyperparameters([[1.0, 2.0]], [1.0], [0.1])
    with pytest.raises(ValueError, match="read-only"):
        h.lengthscale[0, 0] = 3.0  # frozen structure
    with pytest.raises(ValueError, match="share_dictionary=True"):
        SparseOnlineGP(GPHyperparameters(np.array([[1.0], [2.0]]), [1.0, 1.0], [0.1, 0.1]), share_dictionary=True)
    with pytest.raises(ValueError, match="forgetting"):
        SparseOnlineGP(h, forgetting=1.5)
    with pytest.raises(ValueError, match="budget"):
        SparseOnlineGP(h, budget=0)


def test_shareable_and_round_trip():
    h = GPHyperparameters(np.tile([1.0, 2.0], (3, 1)), [1.0, 2.0, 4.0], [0.1, 0.2, 0.4])
    assert h.shareable  # same lengthscales, same noise ratio
    assert not GPHyperparameters(np.tile([1.0, 2.0], (3, 1)), [1.0, 2.0, 4.0], [0.1, 0.2, 0.5]).shareable
    h2 = GPHyperparameters.from_dict(h.to_dict())
    for k, v in h.to_dict().items():
        np.testing.assert_array_equal(v, getattr(h2, k))


def test_type2_ml_fit_recovers_the_noise_and_feeds_the_online_gp():
    """Data from known smooth functions with noise std 0.1: the fitted noise variance (back in output units) is
    within a factor 2 of 0.01, and the exported hyperparameters give an online GP whose error is near the noise."""
    rng = np.random.default_rng(0)
    X = rng.uniform(-3, 3, (200, 2))
    F = np.c_[np.sin(X[:, 0]) * np.cos(X[:, 1]), 0.5 * X[:, 0] + np.sin(2 * X[:, 1])]
    Y = F + 0.1 * rng.normal(size=F.shape)
    h = fit_hyperparameters(X, Y, iterations=60, lr=0.1)
    noise = h.noise_var * h.y_scale ** 2  # σ_n² in output units
    assert np.all((noise > 0.005) & (noise < 0.02)), noise
    gp = SparseOnlineGP(h, budget=300, novelty_threshold=0.0)
    for i in range(len(X)):
        gp.update(X[i], Y[i])
    Xt = rng.uniform(-2.5, 2.5, (200, 2))
    Ft = np.c_[np.sin(Xt[:, 0]) * np.cos(Xt[:, 1]), 0.5 * Xt[:, 0] + np.sin(2 * Xt[:, 1])]
    rmse = np.sqrt(np.mean((gp.predict_batch(Xt)[0] - Ft) ** 2, 0))
    assert np.all(rmse < 0.1), rmse
    hs = fit_hyperparameters(X, Y, shared=True, iterations=10)
    assert hs.shareable
    re = gp.refitted(X[:60], Y[:60], fit_kwargs={"iterations": 10})
    assert re.n_updates == 60 and np.all(np.isfinite(re.predict_batch(Xt)[0]))
