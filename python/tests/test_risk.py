"""drcc.risk against closed forms evaluated in float64 (DESIGN §1.3, §1.4, §1.4b), written here
from the formulas, not from the Rust code, and against a brute-force worst case for "exact"."""

import numpy as np
import pytest

import drcc

R_MIN = 100.0  # DESIGN §1.3: the ellipsoid's second radius R = max(R_MIN, d)


def offsets(rng, n, rc):
    """Robot positions around a pedestrian at the origin, outside the collision disk."""
    ang = rng.uniform(0, 2 * np.pi, n)
    dist = rc + rng.uniform(0.05, 4.0, n)
    return np.stack([np.cos(ang), np.sin(ang)], axis=1) * dist[:, None]


def random_cov(rng):
    a = rng.normal(size=(2, 2)) * rng.uniform(0.02, 0.5)
    s = a @ a.T + np.eye(2) * 1e-3
    return np.array([s[0, 0], s[0, 1], s[1, 1]]), s


def paper_oracle(p, mu, s, rc, eps):
    r = p - mu
    rho = np.linalg.norm(r)
    d = rho - rc
    n = r / rho
    t = np.array([-n[1], n[0]])
    big_r = max(R_MIN, d)
    tr = n @ s @ n / d**2 + t @ s @ t / big_r**2
    return -1 + tr / eps


def tight_oracle(p, mu, s, rc, eps):
    r = p - mu
    d = np.linalg.norm(r) - rc
    n = r / np.linalg.norm(r)
    return -1 + (1 - eps) * (n @ s @ n) / (eps * d**2)


def exact_oracle(p, mu, s, rc, eps):
    """Brute force: the squared Mahalanobis distance from the mean to the robot's disk, by dense
    sampling of its boundary; the exact bound 1/(1+δ²) ≤ ε ⇔ −1 + (1−ε)/(ε δ²) ≤ 0 (taken no
    larger than Cantelli's value, as DESIGN §1.4b defines the model)."""
    th = np.linspace(0, 2 * np.pi, 200_001)
    pts = p[None, :] + rc * np.stack([np.cos(th), np.sin(th)], axis=1)
    inv = np.linalg.inv(s)
    e = pts - mu
    delta2 = np.min(np.einsum("ij,jk,ik->i", e, inv, e))
    return min(-1 + (1 - eps) / (eps * delta2), tight_oracle(p, mu, s, rc, eps))


@pytest.mark.parametrize(
    "model,oracle", [("paper", paper_oracle), ("tight", tight_oracle), ("exact", exact_oracle)]
)
def test_risk_matches_the_closed_form(model, oracle):
    rng = np.random.default_rng(11)
    rc, eps = 0.4, 0.05
    for _ in range(6):
        c3, s = random_cov(rng)
        mu = rng.normal(size=2)
        ps = offsets(rng, 25, rc) + mu
        got = drcc.risk(ps, mu, c3, model=model, epsilon=eps, collision_radius=rc)
        assert got.shape == (25,)
        want = np.array([oracle(p, mu, s, rc, eps) for p in ps])
        want = np.minimum(want, 1e3)  # the core caps values at RISK_CAP = 1e3
        # float32 evaluation against float64; the brute-force minimum overestimates δ² by
        # O(1/200000²) relative.
        np.testing.assert_allclose(got, want, rtol=2e-4, atol=2e-5)


def test_one_position_gives_a_float_and_a_2x2_covariance_is_accepted():
    v = drcc.risk([1.0, 0.0], [0.0, 0.0], [[0.01, 0.0], [0.0, 0.01]])
    assert isinstance(v, float)
    assert v == pytest.approx(paper_oracle(np.array([1.0, 0]), np.zeros(2), np.eye(2) * 0.01, 0.4, 0.05), rel=1e-5)


def test_inside_the_disk_is_infeasible():
    assert drcc.risk([0.1, 0.0], [0.0, 0.0], [0.01, 0.0, 0.01]) > 0


def test_bad_input_raises_the_cores_error():
    with pytest.raises(drcc.InputError, match="not positive semi-definite"):
        drcc.risk([1.0, 0.0], [0.0, 0.0], [-0.1, 0.0, 0.01])
    with pytest.raises(drcc.InputError, match="non-finite"):
        drcc.risk([1.0, 0.0], [np.nan, 0.0], [0.1, 0.0, 0.01])
    with pytest.raises(drcc.InputError, match="positions: non-finite"):
        drcc.risk([[1.0, 0.0], [np.inf, 0.0]], [0.0, 0.0], [0.1, 0.0, 0.01])
    with pytest.raises(drcc.InputError, match="risk.epsilon"):
        drcc.risk([1.0, 0.0], [0.0, 0.0], [0.1, 0.0, 0.01], epsilon=1.5)
    with pytest.raises(drcc.InputError, match="a risk model"):
        drcc.risk([1.0, 0.0], [0.0, 0.0], [0.1, 0.0, 0.01], model="nonsense")
    with pytest.raises(drcc.InputError, match=r"expected \(2,\) or \(N, 2\)"):
        drcc.risk([1.0, 0.0, 3.0], [0.0, 0.0], [0.1, 0.0, 0.01])
    with pytest.raises(drcc.InputError, match="not symmetric"):
        drcc.risk([1.0, 0.0], [0.0, 0.0], [[0.1, 0.02], [0.0, 0.1]])
