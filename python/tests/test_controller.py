"""drcc.Controller: plans checked against independent oracles (the risk constraint in float64,
the single integrator's rollout, the input bound), every input error, determinism, and that
the step releases the GIL."""

import threading
import time

import numpy as np
import pytest

import drcc
from test_risk import paper_oracle


def check_plan(plan, robot, mean, cov3, eps=0.05, rc=0.4):
    """A feasible plan's positions satisfy the paper's constraint (float64 closed form, with the
    float32 tolerance of the core) at every step for every pedestrian, follow the single
    integrator p[k+1] = p[k] + 0.1·u[k], and keep |u| ≤ 2 m/s."""
    assert plan.feasible and plan.status == "feasible"
    assert plan.inputs.shape == (40, 2) and plan.positions.shape == (40, 2)
    np.testing.assert_array_equal(plan.control, plan.inputs[0])
    p = np.asarray(robot, dtype=np.float64)
    for k in range(40):
        p = p + 0.1 * plan.inputs[k]
        np.testing.assert_allclose(plan.positions[k], p, atol=1e-5)
    assert np.all(np.linalg.norm(plan.inputs, axis=1) <= 2.0 + 1e-6)
    worst = -np.inf
    for i in range(mean.shape[0]):
        for k in range(40):
            c = cov3[i, k]
            s = np.array([[c[0], c[1]], [c[1], c[2]]])
            worst = max(worst, paper_oracle(plan.positions[k], mean[i, k], s, rc, eps))
    assert worst <= 1e-4, worst
    assert plan.max_risk <= 0
    assert plan.max_risk == pytest.approx(worst, abs=1e-3)


def test_a_step_on_moments_is_feasible_and_consistent(crowd_moments):
    mean, cov = crowd_moments
    c = drcc.Controller()
    plan = c.step([-4.0, 0.0], [4.0, 0.0], mean=mean, cov=cov)
    check_plan(plan, [-4.0, 0.0], mean, cov)
    assert plan.pedestrians == 3
    assert plan.cost > 0 and plan.feasible_candidates > 0


def test_a_2x2_covariance_gives_the_same_plan(crowd_moments):
    mean, cov = crowd_moments
    full = np.zeros((3, 40, 2, 2))
    full[..., 0, 0], full[..., 0, 1], full[..., 1, 0], full[..., 1, 1] = (
        cov[..., 0], cov[..., 1], cov[..., 1], cov[..., 2])
    a = drcc.Controller(seed=3).step([-4, 0], [4, 0], mean=mean, cov=cov)
    b = drcc.Controller(seed=3).step([-4, 0], [4, 0], mean=mean, cov=full)
    np.testing.assert_array_equal(a.inputs, b.inputs)


def test_samples_are_reduced_to_their_mean_and_unbiased_covariance():
    """Samples whose per-step mean and unbiased covariance are exactly representable give the
    same plan, bit for bit, as those moments: ±a about the mean along each axis (M = 4 samples:
    mean exact, covariance 2a²/3 in float64 as NumPy computes it)."""
    rng = np.random.default_rng(5)
    mean = rng.uniform(-2, 2, size=(2, 40, 2))
    a = 0.25
    offs = np.array([[a, 0], [-a, 0], [0, a], [0, -a]])
    samples = mean[:, None, :, :] + offs[None, :, None, :]
    cov = np.zeros((2, 40, 3))
    centred = samples - samples.mean(axis=1, keepdims=True)
    cov[..., 0] = (centred[..., 0] ** 2).sum(axis=1) / 3
    cov[..., 1] = (centred[..., 0] * centred[..., 1]).sum(axis=1) / 3
    cov[..., 2] = (centred[..., 1] ** 2).sum(axis=1) / 3
    p1 = drcc.Controller(seed=9).step([-4, 0.3], [4, 0], samples=samples)
    p2 = drcc.Controller(seed=9).step([-4, 0.3], [4, 0], mean=samples.mean(axis=1), cov=cov)
    np.testing.assert_allclose(p1.inputs, p2.inputs, atol=0)


def test_same_seed_same_plan_other_seed_other_plan(crowd_moments):
    mean, cov = crowd_moments
    a = drcc.Controller(seed=1).step([-4, 0], [4, 0], mean=mean, cov=cov)
    b = drcc.Controller(seed=1).step([-4, 0], [4, 0], mean=mean, cov=cov)
    c = drcc.Controller(seed=2).step([-4, 0], [4, 0], mean=mean, cov=cov)
    np.testing.assert_array_equal(a.inputs, b.inputs)
    assert not np.array_equal(a.inputs, c.inputs)
    ctl = drcc.Controller(seed=1)
    ctl.step([-4, 0], [4, 0], mean=mean, cov=cov)
    ctl.seed(1)
    ctl.reset()
    np.testing.assert_array_equal(ctl.step([-4, 0], [4, 0], mean=mean, cov=cov).inputs, a.inputs)


def test_no_pedestrians_heads_for_the_goal():
    plan = drcc.Controller().step([0, 0], [5, 0], samples=np.zeros((0, 30, 40, 2)))
    assert plan.feasible and plan.pedestrians == 0
    assert plan.control[0] > 0 and abs(plan.control[1]) < 0.1
    assert plan.positions[-1][0] > 1.0


def test_a_forecast_on_its_own_grid_is_interpolated():
    """A standing pedestrian with a constant covariance, forecast on a 0.4 s grid (10 steps) and
    interpolated, is the same on the 0.1 s grid: the plans agree bit for bit."""
    mu, c = np.array([0.0, 0.1]), np.array([0.05, 0.01, 0.04])
    coarse_mean = np.broadcast_to(mu, (1, 10, 2))
    coarse_cov = np.broadcast_to(c, (1, 10, 3))
    fine = drcc.Controller(seed=4).step(
        [-4, 0], [4, 0], mean=np.broadcast_to(mu, (1, 40, 2)), cov=np.broadcast_to(c, (1, 40, 3)))
    interp = drcc.Controller(seed=4).step(
        [-4, 0], [4, 0], mean=coarse_mean, cov=coarse_cov, forecast_dt=0.4, origins=[mu])
    np.testing.assert_array_equal(fine.inputs, interp.inputs)


@pytest.mark.parametrize(
    "kwargs,message",
    [
        (dict(samples=np.full((1, 30, 40, 2), np.nan)), "forecast.samples: non-finite"),
        (dict(samples=np.zeros((1, 1, 40, 2))), "1 given, at least 2 needed"),
        (dict(samples=np.zeros((1, 30, 10, 2))), "10 steps; the controller's grid has K = 40"),
        (dict(samples=np.zeros((1, 30, 40, 3))), r"expected \(P, M, T, 2\)"),
        (dict(samples=np.zeros((33, 2, 40, 2))), "pedestrians: capacity 32 exceeded"),
        (dict(mean=np.zeros((1, 40, 2)), cov=np.tile([-1.0, 0, 1], (1, 40, 1))),
         "forecast.cov of pedestrian 0 at step 0: not positive semi-definite"),
        (dict(mean=np.zeros((1, 40, 2)), cov=np.zeros((2, 40, 3))), "expected mean"),
        (dict(mean=np.zeros((1, 40, 2))), "pass either samples, or mean and cov"),
        (dict(), "pass either samples, or mean and cov"),
        (dict(samples=np.zeros((2, 2, 40, 2)), ids=[7]), "ids: 1 given for 2 pedestrians"),
        (dict(samples=np.zeros((1, 2, 10, 2)), forecast_dt=0.4), "origins: needed"),
        (dict(samples=[["a"]]), "samples: not an array of numbers"),
    ],
)
def test_bad_input_raises_the_cores_message(kwargs, message):
    with pytest.raises(drcc.InputError, match=message):
        drcc.Controller().step([-4, 0], [4, 0], **kwargs)


def test_the_pedestrian_id_is_named():
    cov = np.tile([0.1, 0, 0.1], (2, 40, 1))
    cov[1, 7] = [0.1, 0.5, 0.1]
    with pytest.raises(drcc.InputError, match="pedestrian 42 at step 7"):
        drcc.Controller().step([-4, 0], [4, 0], mean=np.zeros((2, 40, 2)), cov=cov, ids=[41, 42])


def test_bad_robot_goal_and_config():
    with pytest.raises(drcc.InputError, match="robot: non-finite"):
        drcc.Controller().step([np.nan, 0], [4, 0], samples=np.zeros((0, 2, 40, 2)))
    with pytest.raises(drcc.InputError, match="goal: magnitude exceeds"):
        drcc.Controller().step([0, 0], [1e9, 0], samples=np.zeros((0, 2, 40, 2)))
    with pytest.raises(drcc.InputError, match=r"robot: shape \[4\]"):
        drcc.Controller().step([0, 0, 0, 0], [1, 0], samples=np.zeros((0, 2, 40, 2)))
    with pytest.raises(drcc.InputError, match="config.risk.epsilon: out of range"):
        drcc.Controller(epsilon=0.0)
    with pytest.raises(drcc.InputError, match="config.risk.collision_radius"):
        drcc.Controller(collision_radius=-1.0)
    with pytest.raises(drcc.InputError, match="config"):
        drcc.Controller("fast")
    with pytest.raises(drcc.InputError, match="a risk model"):
        drcc.Controller(model="safe")


def test_the_step_releases_the_gil():
    """While one thread is inside a long step (32 pedestrians close by, nothing feasible, the
    exact model), another Python thread keeps running: it could not if the step held the GIL."""
    rng = np.random.default_rng(0)
    mean = np.broadcast_to(rng.uniform(-0.5, 0.5, size=(32, 1, 2)), (32, 40, 2))
    cov = np.tile([0.3, 0.0, 0.3], (32, 40, 1))
    ctl = drcc.Controller("paper", model="exact")
    ticks = []
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.0005)

    t = threading.Thread(target=ticker)
    t.start()
    time.sleep(0.01)
    try:
        t0 = time.perf_counter()
        plan = ctl.step([0, 0], [4, 0], mean=mean, cov=cov)
        t1 = time.perf_counter()
    finally:
        stop.set()
        t.join()
    during = [x for x in ticks if t0 < x < t1]
    assert not plan.feasible
    assert t1 - t0 > 0.02, "the step should take a while"
    assert len(during) >= 5, (len(during), t1 - t0)
