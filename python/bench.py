"""Python overhead per control step: drcc.Controller.step (array conversion, shape checks,
moments, GIL release, the step, the Plan) against the same step timed inside Rust
(Controller._time_rust_steps: the same controller, build and inputs, no Python in between),
interleaved in blocks, medians; every step is the same work (a cold start from the same
generator state). Run: python3 python/bench.py [--reps N] [--pedestrians P]."""

import argparse
import os
import platform
import statistics
import sys
import time

import numpy as np

# The installed module, not python/drcc beside this script (which has no compiled extension).
_here = os.path.dirname(os.path.abspath(__file__))
sys.path = [p for p in sys.path if os.path.abspath(p or ".") != _here]

import drcc  # noqa: E402


def crowd(p):
    rng = np.random.default_rng(1)
    tau = (np.arange(40) + 1) * 0.1
    pos = rng.uniform(-3, 3, size=(p, 2))
    vel = rng.uniform(-1, 1, size=(p, 2))
    mean = pos[:, None, :] + vel[:, None, :] * tau[None, :, None]
    cov = np.zeros((p, 40, 3))
    cov[:, :, 0] = 0.02 * tau
    cov[:, :, 2] = 0.02 * tau
    return mean, cov


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--reps", type=int, default=400)
    ap.add_argument("--block", type=int, default=20)
    ap.add_argument("--pedestrians", type=int, nargs="+", default=[1, 16])
    args = ap.parse_args()
    print(f"python {platform.python_version()}, {platform.processor() or platform.machine()}")
    print("| pedestrians | Python step, median (ms) | Rust step, median (ms) | overhead (µs) | ratio |")
    print("|---|---|---|---|---|")
    robot, goal = np.array([-4.0, 0.0]), np.array([4.0, 0.0])
    for p in args.pedestrians:
        mean, cov = crowd(p)
        ctl = drcc.Controller("paper")
        py_t, rs_t = [], []
        for _ in range(3):  # warm-up
            ctl.step(robot, goal, mean=mean, cov=cov)
        # Every step is the same work: a cold start (reset) from the same generator state.
        for _ in range(args.reps // args.block):
            for _ in range(args.block):
                ctl.reset()
                ctl.seed(1)
                t0 = time.perf_counter()
                ctl.step(robot, goal, mean=mean, cov=cov)
                py_t.append(time.perf_counter() - t0)
            for _ in range(args.block):
                ctl.reset()
                ctl.seed(1)
                rs_t += ctl._c._time_rust_steps(robot, goal, mean, cov, 1)
        a, b = statistics.median(py_t) * 1e3, statistics.median(rs_t) * 1e3
        print(f"| {p} | {a:.3f} | {b:.3f} | {(a - b) * 1e3:.1f} | {a / b:.3f} |")


if __name__ == "__main__":
    main()
