"""Shared helpers of the drcc Python tests (run by scripts/test.sh: pytest python/tests)."""

import numpy as np
import pytest


def cv_samples(history, samples, steps, dt, seed):
    """A constant-velocity forecast in NumPy, independent of the Rust forecasters: the last
    displacement continued, plus Gaussian noise of standard deviation 0.05 m per step."""
    history = np.asarray(history, dtype=np.float64)
    v = (history[0] - history[1]) / dt if len(history) >= 2 else np.zeros(2)
    h = np.arange(1, steps + 1, dtype=np.float64)[:, None]
    mean = history[0] + v * (h * dt)
    noise = np.random.default_rng(seed).normal(size=(samples, steps, 2)) * (0.05 * h)
    return mean[None, :, :] + noise


@pytest.fixture
def crowd_moments():
    """firmware/scenario's crowd on the controller grid: three pedestrians at constant velocity,
    covariance 0.02·τ·I at τ = (k+1)·0.1 s."""
    crowd = [((0.0, 0.05), (0.0, 0.0)), ((2.0, 2.0), (0.0, -0.8)), ((-1.0, -2.5), (0.3, 1.0))]
    tau = (np.arange(40) + 1) * 0.1
    mean = np.array([[np.add(p, np.multiply(v, t)) for t in tau] for p, v in crowd])
    cov = np.zeros((3, 40, 3))
    cov[:, :, 0] = 0.02 * tau
    cov[:, :, 2] = 0.02 * tau
    return mean, cov
