"""drcc.evaluate / evaluate_run: a Python forecaster in the closed loop gives the same run as the
same samples read back through --forecaster file: (here and through the drcc binary), and the
callback's errors reach the caller."""

import json
import os
import subprocess

import numpy as np
import pytest

import drcc
from conftest import cv_samples

TIMING = ("comp", "comp_ms")


def without_timing(record):
    r = {k: v for k, v in record.items() if k not in TIMING}
    r.pop("method", None)
    return r


class Recorder:
    """A NumPy constant-velocity forecaster that records every forecast it makes."""

    def __init__(self):
        self.forecasts = {}
        self.requests = []

    def __call__(self, req):
        self.requests.append(req)
        s = cv_samples(req.history, req.samples, req.steps, req.dt, req.seed)
        key = (int(round(req.grid)), req.id)
        assert key not in self.forecasts, "one forecast per pedestrian and grid step"
        assert float(key[0]) == req.grid, "the paper's clock puts forecasts on the grid"
        self.forecasts[key] = s
        return s

    def write(self, path):
        with open(path, "w") as f:
            f.write("timestep,ped_id,sample,step,x,y\n")
            for (t, pid), s in sorted(self.forecasts.items()):
                for m in range(s.shape[0]):
                    for h in range(s.shape[1]):
                        f.write(f"{t},{pid},{m},{h + 1},{float(s[m, h, 0])!r},{float(s[m, h, 1])!r}\n")


@pytest.mark.parametrize("scene,run", [("hotel", 3), ("eth", 5)])
def test_a_python_forecaster_is_the_same_run_as_its_samples_from_a_file(tmp_path, scene, run):
    rec = Recorder()
    live = drcc.evaluate_run(scene, run, rec, epsilon=0.05)
    assert live["error"] is None
    assert live["method"] == "DRCC-MPC python:Recorder/paper/per-step"
    assert len(rec.requests) > 10
    r0 = rec.requests[0]
    assert r0.samples == 30 and r0.steps == 10 and r0.dt == pytest.approx(0.4)
    assert r0.history.shape[1] == 2 and r0.neighbours.shape[1] == 4
    path = tmp_path / "forecasts.csv"
    rec.write(path)
    replayed = drcc.evaluate_run(scene, run, f"file:{path}", epsilon=0.05)
    assert replayed["error"] is None
    assert without_timing(replayed) == without_timing(live)
    # The run saw pedestrians: the comparison is not between two empty runs.
    assert live["max_visible"] > 0 and live["metrics"]["min_distance"] is not None
    # A different forecast changes the run (the comparison can fail).
    other = drcc.evaluate_run(
        scene, run, lambda q: cv_samples(q.history, q.samples, q.steps, q.dt, q.seed + 1),
        epsilon=0.05)
    assert without_timing(other) != without_timing(live)

    binary = os.environ.get("DRCC_BIN")
    if not binary:
        pytest.skip("DRCC_BIN not set: the comparison with the drcc binary is skipped")
    out = tmp_path / "out"
    subprocess.run(
        [binary, "eval", "--scenes", scene, "--runs", f"{run}..{run}", "--eps", "0.05",
         "--forecaster", f"file:{path}", "--out", str(out), "--quiet"],
        check=True, capture_output=True)
    cli = json.loads((out / "eval.json").read_text())["runs"]
    assert len(cli) == 1
    assert without_timing(cli[0]) == without_timing(live)


def test_the_request_holds_the_observed_past_newest_first():
    """Requests for one pedestrian on consecutive grid steps overlap: the newest observed
    position of one is the second newest of the next (so the history is newest first, every
    0.4 s), the history is at most 8 long, and the seeds differ between requests but repeat
    with the run."""
    rec, again = Recorder(), Recorder()
    drcc.evaluate_run("hotel", 2, rec)
    drcc.evaluate_run("hotel", 2, again)
    by_key = {(int(r.grid), r.id): r for r in rec.requests}
    overlaps = 0
    for (g, pid), r in by_key.items():
        assert 1 <= len(r.history) <= 8
        nxt = by_key.get((g + 1, pid))
        if nxt is not None and len(nxt.history) >= 2:
            np.testing.assert_array_equal(nxt.history[1], r.history[0])
            overlaps += 1
    assert overlaps > 10
    seeds = [r.seed for r in rec.requests]
    assert len(set(seeds)) == len(seeds)
    assert seeds == [r.seed for r in again.requests]


def test_several_runs_and_a_reactive_crowd():
    recs = drcc.evaluate(lambda q: cv_samples(q.history, q.samples, q.steps, q.dt, q.seed),
                         scenes="hotel", runs="1..3", eps=[0.05, 0.1])
    assert [(r["run"], r["epsilon"]) for r in recs] == [(1, 0.05), (2, 0.05), (3, 0.05),
                                                        (1, 0.1), (2, 0.1), (3, 0.1)]
    assert all(r["error"] is None for r in recs)
    ep = drcc.evaluate_run("circle-crossing", 1,
                           lambda q: cv_samples(q.history, q.samples, q.steps, q.dt, q.seed),
                           crowd="orca", threads=1)
    assert ep["error"] is None and ep["episode"] is not None


def test_the_forecasters_exception_is_raised():
    def broken(req):
        raise KeyError(f"no forecast for {req.id}")

    with pytest.raises(KeyError, match="no forecast for"):
        drcc.evaluate_run("hotel", 1, broken)


@pytest.mark.parametrize(
    "result,message",
    [
        (lambda q: np.zeros((30, 10)), r"expected \(M, H, 2\)"),
        (lambda q: np.zeros((30, 10, 3)), r"expected \(M, H, 2\)"),
        (lambda q: "nope", "not an array of numbers|could not convert"),
    ],
)
def test_a_bad_forecast_is_an_error(result, message):
    with pytest.raises((drcc.InputError, ValueError), match=message):
        drcc.evaluate_run("hotel", 1, result)


def test_a_non_finite_forecast_names_the_pedestrian():
    def nan_forecast(q):
        s = cv_samples(q.history, q.samples, q.steps, q.dt, q.seed)
        s[0, 3, 0] = np.nan
        return s

    r = drcc.evaluate_run("hotel", 1, nan_forecast)
    assert r["error"] is not None and "pedestrian" in r["error"] and "non-finite" in r["error"]


def test_bad_flags_are_the_clis_errors():
    with pytest.raises(drcc.EvalError, match="--eps"):
        drcc.evaluate_run("hotel", 1, epsilon=2.0)
    with pytest.raises(drcc.EvalError, match="unexpected argument"):
        drcc.evaluate(scenes="hotel", runs="1", no_such_flag=3)
    with pytest.raises(drcc.EvalError, match="pass one, not both|once"):
        drcc.evaluate(lambda q: None, scenes="hotel", runs="1", forecaster="cv")
    # Under --forecaster's alias too: the flag's source decides, not its spelling.
    with pytest.raises(drcc.EvalError, match="pass one, not both"):
        drcc.evaluate(lambda q: None, scenes="hotel", runs="1", predictor="cv")
    with pytest.raises(drcc.EvalError, match="/nonexistent/forecasts.csv: cannot read file|/nonexistent/forecasts.csv"):
        drcc.evaluate_run("hotel", 1, "file:/nonexistent/forecasts.csv")
