//! `drcc._drcc`: the Python extension module behind the `drcc` package (python/drcc).
//!
//! Three things, on NumPy arrays:
//!
//! - `PyController`: the core's controller at the host's capacity
//!   ([`drcc_host::planners::EvalController`], `K = 40`, `N = 400`, `E = 40`, up to 32
//!   pedestrians), stepped on forecast samples `(P, M, T, 2)` or moments, returning a `PyPlan`.
//!   The step runs with the GIL released.
//! - `risk`: the DR-CVaR constraint value of one pedestrian's moments at one or many robot
//!   positions (the core's [`drcc_core::risk::evaluate`], every model).
//! - `evaluate`: `drcc eval` as a call ([`drcc_host::cli::commands::evaluate_with_flags`]),
//!   with an optional Python forecaster called back for every forecast of the closed loop.
//!
//! Every invalid input raises `drcc.InputError` (a `ValueError`) with the core's message, which
//! names the field (and the pedestrian and step of a forecast); the evaluation's errors raise
//! `drcc.EvalError`. Nothing here panics on input: shapes are checked before any indexing.
//! The Python-facing documentation (docstrings, type hints) is in python/drcc.

use std::sync::{Arc, Mutex};

use drcc_core::moments::sample_moments;
use drcc_core::risk::{self as core_risk, RiskModel};
use drcc_core::{
    ControllerConfig, InputError as CoreInputError, Moments, Plan, Status, Sym2, Vec2,
};
use drcc_host::planners::{CAPACITY, EvalController, EvalPredictions};
use drcc_host::predict::{ForecastSpec, PredictError, Predictor, Query, Samples};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

create_exception!(
    _drcc,
    InputError,
    PyValueError,
    "An invalid input (the core's message names the field)."
);
create_exception!(
    _drcc,
    EvalError,
    PyRuntimeError,
    "An evaluation could not run (bad flags, a missing data file, an unreadable model)."
);

/// Horizon `K` of the controller (steps of `DT`).
const K: usize = 40;
/// The controller's step (s).
const DT: f64 = 0.1;

fn input_error(e: CoreInputError) -> PyErr {
    InputError::new_err(e.to_string())
}

fn value_error(msg: String) -> PyErr {
    InputError::new_err(msg)
}

/// A NumPy array's shape and its values, row-major, checked to have `ndim` dimensions.
fn array(
    name: &str,
    a: &PyReadonlyArrayDyn<'_, f64>,
    ndims: &[usize],
) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let shape = a.shape().to_vec();
    if !ndims.contains(&shape.len()) {
        return Err(value_error(format!(
            "{name}: {} dimensions (shape {shape:?}); expected {}",
            shape.len(),
            ndims
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(" or ")
        )));
    }
    let values: Vec<f64> = a.as_array().iter().copied().collect();
    Ok((shape, values))
}

fn point(name: &'static str, a: &PyReadonlyArrayDyn<'_, f64>) -> PyResult<Vec2> {
    let (shape, v) = array(name, a, &[1])?;
    if shape != [2] {
        return Err(value_error(format!(
            "{name}: shape {shape:?}; expected (2,)"
        )));
    }
    Ok(Vec2::new(v[0] as f32, v[1] as f32))
}

/// A 2×2 covariance from `[xx, xy, yy]` or a row-major `[[xx, xy], [yx, yy]]` (which must be
/// symmetric).
fn sym2(name: &str, v: &[f64]) -> PyResult<Sym2> {
    let s = match v.len() {
        3 => Sym2 {
            xx: v[0] as f32,
            xy: v[1] as f32,
            yy: v[2] as f32,
        },
        4 => {
            if v[1] != v[2] {
                return Err(value_error(format!(
                    "{name}: not symmetric ({} and {} off the diagonal)",
                    v[1], v[2]
                )));
            }
            Sym2 {
                xx: v[0] as f32,
                xy: v[1] as f32,
                yy: v[3] as f32,
            }
        }
        n => {
            return Err(value_error(format!(
                "{name}: {n} entries; expected 3 or 2×2"
            )));
        }
    };
    Ok(s)
}

/// The risk model named as `drcc eval --model` names it.
fn model(name: &str) -> PyResult<RiskModel> {
    drcc_host::cli::parse_model(name).map_err(|e| value_error(e.to_string()))
}

/// One pedestrian's forecast as the controller takes it: moments per forecast step.
struct Forecast {
    id: u32,
    origin: Option<Vec2>,
    moments: Vec<Moments>,
}

/// The plan of one control step.
#[pyclass(module = "drcc._drcc", name = "Plan", frozen)]
struct PyPlan {
    plan: Plan<K>,
    pedestrians: usize,
}

fn vec2s<'py>(py: Python<'py>, v: &[Vec2]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v
        .iter()
        .flat_map(|p| [f64::from(p.x), f64::from(p.y)])
        .collect();
    Array2::from_shape_vec((v.len(), 2), flat)
        .expect("len × 2 values")
        .into_pyarray(py)
}

#[pymethods]
impl PyPlan {
    /// The control to apply now, `u[0]` (m/s), shape `(2,)`.
    #[getter]
    fn control<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let c = self.plan.control;
        Array1::from_vec(vec![f64::from(c.x), f64::from(c.y)]).into_pyarray(py)
    }

    /// The planned inputs `u[0..K]`, shape `(K, 2)`.
    #[getter]
    fn inputs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec2s(py, &self.plan.inputs)
    }

    /// The planned positions `p[1..=K]`, shape `(K, 2)`.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        vec2s(py, &self.plan.positions)
    }

    /// `"feasible"` or `"no-feasible-sample"`.
    #[getter]
    fn status(&self) -> &'static str {
        match self.plan.status {
            Status::Feasible => "feasible",
            Status::NoFeasibleSample => "no-feasible-sample",
        }
    }

    /// Whether the plan satisfies the risk constraint at every step for every pedestrian.
    #[getter]
    fn feasible(&self) -> bool {
        self.plan.status == Status::Feasible
    }

    /// The plan's cost `J`.
    #[getter]
    fn cost(&self) -> f32 {
        self.plan.cost
    }

    /// The largest constraint value over steps and pedestrians (≤ 0 iff feasible).
    #[getter]
    fn max_risk(&self) -> f32 {
        self.plan.max_risk
    }

    /// The discounted risk score (paper eq. 11).
    #[getter]
    fn risk_score(&self) -> f32 {
        self.plan.risk_score
    }

    /// Candidates found feasible over all iterations.
    #[getter]
    fn feasible_candidates(&self) -> u32 {
        self.plan.feasible_candidates
    }

    /// Pedestrians the step planned against.
    #[getter]
    fn pedestrians(&self) -> usize {
        self.pedestrians
    }

    fn __repr__(&self) -> String {
        let c = self.plan.control;
        format!(
            "Plan(status={:?}, control=({:.4}, {:.4}), cost={:.4}, max_risk={:.4}, pedestrians={})",
            self.status(),
            c.x,
            c.y,
            self.plan.cost,
            self.plan.max_risk,
            self.pedestrians
        )
    }
}

/// The DRCC-MPC controller (see python/drcc/__init__.py for the Python documentation).
#[pyclass(module = "drcc._drcc", name = "Controller")]
struct PyController {
    controller: Box<EvalController>,
    predictions: Box<EvalPredictions>,
    rng: Pcg64Mcg,
}

impl PyController {
    /// Moments of every pedestrian of `samples` `(P, M, T, 2)` or of `mean` `(P, T, 2)` and
    /// `cov` `(P, T, 3)` / `(P, T, 2, 2)`, with their ids and origins.
    fn forecasts(
        samples: Option<&PyReadonlyArrayDyn<'_, f64>>,
        mean: Option<&PyReadonlyArrayDyn<'_, f64>>,
        cov: Option<&PyReadonlyArrayDyn<'_, f64>>,
        ids: Option<Vec<u32>>,
        origins: Option<&PyReadonlyArrayDyn<'_, f64>>,
    ) -> PyResult<Vec<Forecast>> {
        let per_ped: Vec<Vec<Moments>> = match (samples, mean, cov) {
            (Some(s), None, None) => {
                let (shape, v) = array("samples", s, &[4])?;
                let (p, m, t) = (shape[0], shape[1], shape[2]);
                if shape[3] != 2 {
                    return Err(value_error(format!(
                        "samples: shape {shape:?}; expected (P, M, T, 2)"
                    )));
                }
                let mut out = Vec::with_capacity(p);
                let mut buf = Vec::with_capacity(m);
                for i in 0..p {
                    let mut steps = Vec::with_capacity(t);
                    for k in 0..t {
                        buf.clear();
                        buf.extend((0..m).map(|j| {
                            let o = ((i * m + j) * t + k) * 2;
                            Vec2::new(v[o] as f32, v[o + 1] as f32)
                        }));
                        steps.push(sample_moments(&buf).map_err(input_error)?);
                    }
                    out.push(steps);
                }
                out
            }
            (None, Some(mu), Some(c)) => {
                let (ms, mv) = array("mean", mu, &[3])?;
                let (cs, cv) = array("cov", c, &[3, 4])?;
                let (p, t) = (ms[0], ms[1]);
                let width = cv.len() / (p * t).max(1);
                if ms[2] != 2 || cs[0] != p || cs[1] != t || !(cs[2..] == [3] || cs[2..] == [2, 2])
                {
                    return Err(value_error(format!(
                        "mean {ms:?} and cov {cs:?}: expected mean (P, T, 2) and cov (P, T, 3) or (P, T, 2, 2)"
                    )));
                }
                let mut out = Vec::with_capacity(p);
                for i in 0..p {
                    let mut steps = Vec::with_capacity(t);
                    for k in 0..t {
                        let o = (i * t + k) * 2;
                        let name = format!("cov[{i}, {k}]");
                        let w = (i * t + k) * width;
                        steps.push(Moments {
                            mean: Vec2::new(mv[o] as f32, mv[o + 1] as f32),
                            cov: sym2(&name, &cv[w..w + width])?,
                        });
                    }
                    out.push(steps);
                }
                out
            }
            _ => {
                return Err(value_error(
                    "pass either samples, or mean and cov (not both, not neither)".into(),
                ));
            }
        };
        let p = per_ped.len();
        if p > CAPACITY {
            return Err(input_error(CoreInputError::CapacityExceeded {
                field: "pedestrians",
                capacity: CAPACITY,
            }));
        }
        let ids = match ids {
            Some(ids) if ids.len() != p => {
                return Err(value_error(format!(
                    "ids: {} given for {p} pedestrians",
                    ids.len()
                )));
            }
            Some(ids) => ids,
            None => (0..p as u32).collect(),
        };
        let origins: Vec<Option<Vec2>> = match origins {
            None => vec![None; p],
            Some(o) => {
                let (shape, v) = array("origins", o, &[2])?;
                if shape != [p, 2] {
                    return Err(value_error(format!(
                        "origins: shape {shape:?}; expected ({p}, 2)"
                    )));
                }
                (0..p)
                    .map(|i| Some(Vec2::new(v[2 * i] as f32, v[2 * i + 1] as f32)))
                    .collect()
            }
        };
        Ok(per_ped
            .into_iter()
            .zip(ids)
            .zip(origins)
            .map(|((moments, id), origin)| Forecast {
                id,
                origin,
                moments,
            })
            .collect())
    }
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (config = "default", *, model = "paper", epsilon = 0.05, collision_radius = 0.4, allocation = "per-step", seed = 0))]
    fn new(
        config: &str,
        model: &str,
        epsilon: f64,
        collision_radius: f64,
        allocation: &str,
        seed: u64,
    ) -> PyResult<Self> {
        let mut cfg = match config {
            "default" => ControllerConfig::default(),
            "paper" => ControllerConfig::PAPER,
            other => {
                return Err(value_error(format!(
                    "config: {other:?}; expected \"default\" (the smooth controller) or \"paper\""
                )));
            }
        };
        cfg.risk.model = self::model(model)?;
        cfg.risk.allocation =
            drcc_host::cli::parse_allocation(allocation).map_err(|e| value_error(e.to_string()))?;
        cfg.risk.epsilon = epsilon as f32;
        cfg.risk.collision_radius = collision_radius as f32;
        let controller = EvalController::new(cfg).map_err(input_error)?;
        Ok(Self {
            controller: Box::new(controller),
            predictions: Box::new(EvalPredictions::new()),
            rng: Pcg64Mcg::seed_from_u64(seed),
        })
    }

    /// Reseeds the controller's generator.
    fn seed(&mut self, seed: u64) {
        self.rng = Pcg64Mcg::seed_from_u64(seed);
    }

    /// Forgets the previous plan and input (the next step starts cold).
    fn reset(&mut self) {
        self.controller.reset();
    }

    #[pyo3(signature = (robot, goal, *, samples = None, mean = None, cov = None, ids = None, forecast_dt = None, origins = None))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        robot: PyReadonlyArrayDyn<'_, f64>,
        goal: PyReadonlyArrayDyn<'_, f64>,
        samples: Option<PyReadonlyArrayDyn<'_, f64>>,
        mean: Option<PyReadonlyArrayDyn<'_, f64>>,
        cov: Option<PyReadonlyArrayDyn<'_, f64>>,
        ids: Option<Vec<u32>>,
        forecast_dt: Option<f64>,
        origins: Option<PyReadonlyArrayDyn<'_, f64>>,
    ) -> PyResult<PyPlan> {
        let pose = {
            let (shape, v) = array("robot", &robot, &[1])?;
            match shape[0] {
                2 => drcc_core::dynamics::Pose::from(Vec2::new(v[0] as f32, v[1] as f32)),
                3 => drcc_core::dynamics::Pose {
                    position: Vec2::new(v[0] as f32, v[1] as f32),
                    heading: v[2] as f32,
                },
                _ => {
                    return Err(value_error(format!(
                        "robot: shape {shape:?}; expected (2,) or (3,) with the heading"
                    )));
                }
            }
        };
        let goal = point("goal", &goal)?;
        let forecasts = Self::forecasts(
            samples.as_ref(),
            mean.as_ref(),
            cov.as_ref(),
            ids,
            origins.as_ref(),
        )?;
        let n = forecasts.len();
        let this = &mut *self;
        let (controller, predictions, rng) =
            (&mut this.controller, &mut this.predictions, &mut this.rng);
        let plan = py.detach(move || -> Result<Plan<K>, PyErrMessage> {
            let dt = controller.config().plant.dt();
            load(predictions, &forecasts, forecast_dt, dt)?;
            Ok(*controller.step(pose, goal, predictions, rng)?)
        });
        match plan {
            Ok(plan) => Ok(PyPlan {
                plan,
                pedestrians: n,
            }),
            Err(e) => Err(value_error(e.0)),
        }
    }

    /// For `python/bench.py`: `reps` steps like [`Self::step`] on moments, timed inside Rust
    /// (predictions filled and the step run, no Python in between), in seconds each. The same
    /// controller and build as the Python calls it is compared with.
    #[pyo3(signature = (robot, goal, mean, cov, reps))]
    fn _time_rust_steps(
        &mut self,
        py: Python<'_>,
        robot: PyReadonlyArrayDyn<'_, f64>,
        goal: PyReadonlyArrayDyn<'_, f64>,
        mean: PyReadonlyArrayDyn<'_, f64>,
        cov: PyReadonlyArrayDyn<'_, f64>,
        reps: usize,
    ) -> PyResult<Vec<f64>> {
        // A `Pose`, as `step` passes: the same instantiation of `Controller::step`.
        let robot = drcc_core::dynamics::Pose::from(point("robot", &robot)?);
        let goal = point("goal", &goal)?;
        let forecasts = Self::forecasts(None, Some(&mean), Some(&cov), None, None)?;
        let mut times = Vec::with_capacity(reps);
        let dt = self.controller.config().plant.dt();
        py.detach(|| -> Result<(), PyErrMessage> {
            for _ in 0..reps {
                let t0 = std::time::Instant::now();
                load(&mut self.predictions, &forecasts, None, dt)?;
                std::hint::black_box(self.controller.step(
                    robot,
                    goal,
                    &self.predictions,
                    &mut self.rng,
                )?);
                times.push(t0.elapsed().as_secs_f64());
            }
            Ok(())
        })
        .map_err(|e| value_error(e.0))?;
        Ok(times)
    }

    /// The horizon `K`.
    #[getter]
    fn horizon(&self) -> usize {
        K
    }

    /// The control step (s).
    #[getter]
    fn dt(&self) -> f32 {
        self.controller.config().plant.dt()
    }

    /// The previous applied input (the acceleration limit counts from it).
    #[getter]
    fn previous_input<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let u = self.controller.previous_input();
        Array1::from_vec(vec![f64::from(u.x), f64::from(u.y)]).into_pyarray(py)
    }
}

/// Replaces `predictions` with `forecasts`: on the controller's grid as they are
/// (`forecast_dt` `None`), or interpolated from their own grid of step `forecast_dt` onto the
/// controller's of step `dt` ([`EvalPredictions::push_forecast`], made now).
fn load(
    predictions: &mut EvalPredictions,
    forecasts: &[Forecast],
    forecast_dt: Option<f64>,
    dt: f32,
) -> Result<(), PyErrMessage> {
    predictions.clear();
    for f in forecasts {
        match forecast_dt {
            None => {
                let steps: &[Moments; K] = f.moments.as_slice().try_into().map_err(|_| {
                    PyErrMessage(format!(
                        "forecast of pedestrian {}: {} steps; the controller's grid has K = {K} steps of {DT} s (pass forecast_dt to interpolate a forecast on its own grid)",
                        f.id,
                        f.moments.len()
                    ))
                })?;
                predictions.push(f.id, steps)?;
            }
            Some(dt_pred) => {
                let origin = f.origin.ok_or_else(|| {
                    PyErrMessage(
                        "origins: needed with forecast_dt (each pedestrian's observed position when its forecast was made)".into(),
                    )
                })?;
                predictions.push_forecast(f.id, origin, &f.moments, dt_pred as f32, 0.0, dt)?;
            }
        }
    }
    Ok(())
}

/// An error message carried out of a GIL-free section (a `PyErr` is made after it).
struct PyErrMessage(String);

impl From<CoreInputError> for PyErrMessage {
    fn from(e: CoreInputError) -> Self {
        Self(e.to_string())
    }
}

/// The constraint value (DESIGN §1.3/§1.4) of one pedestrian with moments `(mean, cov)` at each
/// robot position of `positions` (`(2,)` or `(N, 2)`): one value per position, `≤ 0` where the
/// pair is feasible.
#[pyfunction]
#[pyo3(signature = (positions, mean, cov, *, model = "paper", epsilon = 0.05, collision_radius = 0.4))]
fn risk<'py>(
    py: Python<'py>,
    positions: PyReadonlyArrayDyn<'py, f64>,
    mean: PyReadonlyArrayDyn<'py, f64>,
    cov: PyReadonlyArrayDyn<'py, f64>,
    model: &str,
    epsilon: f64,
    collision_radius: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let model = self::model(model)?;
    let (shape, p) = array("positions", &positions, &[1, 2])?;
    if shape.last() != Some(&2) {
        return Err(value_error(format!(
            "positions: shape {shape:?}; expected (2,) or (N, 2)"
        )));
    }
    let mean = point("mean", &mean)?;
    let (_, c) = array("cov", &cov, &[1, 2])?;
    let m = Moments {
        mean,
        cov: sym2("cov", &c)?,
    };
    let m = drcc_core::moments::check_moments(&m, 0, 0).map_err(input_error)?;
    let (eps, rc) = (epsilon as f32, collision_radius as f32);
    if !(eps > 0.0 && eps < 1.0) {
        return Err(input_error(CoreInputError::InvalidConfig {
            field: "risk.epsilon",
        }));
    }
    if !(rc > 0.0 && rc.is_finite()) {
        return Err(input_error(CoreInputError::InvalidConfig {
            field: "risk.collision_radius",
        }));
    }
    let mut out = Vec::with_capacity(p.len() / 2);
    for xy in p.chunks_exact(2) {
        let q = Vec2::new(xy[0] as f32, xy[1] as f32);
        drcc_core::error::check_point(q, "positions").map_err(input_error)?;
        out.push(f64::from(core_risk::evaluate(model, q, &m, rc, eps).value));
    }
    Ok(Array1::from_vec(out).into_pyarray(py))
}

/// One forecast request of the closed loop, handed to a Python forecaster.
#[pyclass(module = "drcc._drcc", name = "ForecastRequest", frozen)]
struct PyRequest {
    /// The pedestrian's dataset id.
    #[pyo3(get)]
    id: u32,
    /// Simulation time of the forecast (s).
    #[pyo3(get)]
    time: f64,
    /// The scene file's 0.4 s grid index at that time (the `timestep` of a forecast file).
    #[pyo3(get)]
    grid: f64,
    /// Samples `M` asked for.
    #[pyo3(get)]
    samples: usize,
    /// Steps `H` asked for.
    #[pyo3(get)]
    steps: usize,
    /// Forecast step (s).
    #[pyo3(get)]
    dt: f64,
    /// A seed for the forecaster's own randomness (different for every request of a run,
    /// the same whenever the run is repeated).
    #[pyo3(get)]
    seed: u64,
    history: Vec<[f64; 2]>,
    neighbours: Vec<[f64; 4]>,
}

#[pymethods]
impl PyRequest {
    /// Observed positions, newest first, every `dt` (up to 8), shape `(n, 2)`.
    #[getter]
    fn history<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let flat: Vec<f64> = self.history.iter().flatten().copied().collect();
        Array2::from_shape_vec((self.history.len(), 2), flat)
            .expect("n × 2")
            .into_pyarray(py)
    }

    /// The other pedestrians present, `[x, y, vx, vy]`, shape `(n, 4)`.
    #[getter]
    fn neighbours<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let flat: Vec<f64> = self.neighbours.iter().flatten().copied().collect();
        Array2::from_shape_vec((self.neighbours.len(), 4), flat)
            .expect("n × 4")
            .into_pyarray(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "ForecastRequest(id={}, time={}, grid={}, history={} positions, neighbours={}, samples={}, steps={}, dt={})",
            self.id,
            self.time,
            self.grid,
            self.history.len(),
            self.neighbours.len(),
            self.samples,
            self.steps,
            self.dt
        )
    }
}

/// A Python callable as the closed loop's forecaster: called with a [`PyRequest`], it returns
/// samples `(M, H, 2)` (float64, C order: the Python wrapper converts). The first exception it
/// raises is kept and re-raised after the evaluation.
struct PyForecaster {
    callback: Py<PyAny>,
    name: String,
    error: Mutex<Option<PyErr>>,
}

impl Predictor for PyForecaster {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn predict(
        &self,
        query: &Query<'_>,
        spec: &ForecastSpec,
        rng: &mut Pcg64Mcg,
    ) -> Result<Samples, PredictError> {
        let request = PyRequest {
            id: query.id,
            time: query.time,
            grid: query.grid,
            samples: spec.samples,
            steps: spec.steps,
            dt: spec.dt,
            seed: rng.next_u64(),
            history: query.history.to_vec(),
            neighbours: query.neighbours.to_vec(),
        };
        Python::attach(|py| {
            let result = self
                .callback
                .call1(py, (request,))
                .and_then(|r| samples_of(r.bind(py), query.id));
            result.map_err(|e| {
                let msg = format!("forecaster {}: {e}", self.name);
                let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
                if slot.is_none() {
                    *slot = Some(e);
                }
                PredictError(msg)
            })
        })
    }
}

/// Samples `(M, H, 2)` from the forecaster's return value.
fn samples_of(r: &Bound<'_, PyAny>, id: u32) -> PyResult<Samples> {
    let a: PyReadonlyArrayDyn<'_, f64> = r.extract().map_err(|_| {
        value_error(format!(
            "pedestrian {id}: the forecaster returned {}; expected a float64 array (M, H, 2)",
            r.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })?;
    let shape = a.shape().to_vec();
    if shape.len() != 3 || shape[2] != 2 {
        return Err(value_error(format!(
            "pedestrian {id}: the forecaster returned shape {shape:?}; expected (M, H, 2)"
        )));
    }
    let v: Vec<f64> = a.as_array().iter().copied().collect();
    let (m, h) = (shape[0], shape[1]);
    Ok((0..m)
        .map(|j| {
            (0..h)
                .map(|k| {
                    let o = (j * h + k) * 2;
                    [v[o], v[o + 1]]
                })
                .collect()
        })
        .collect())
}

/// `drcc eval FLAGS…` as a call: the records as a JSON array (what `eval.json`'s `records`
/// holds). `forecaster`, if given, is called for every forecast; its first exception is
/// re-raised.
#[pyfunction]
#[pyo3(signature = (flags, forecaster = None, name = None))]
fn evaluate(
    py: Python<'_>,
    flags: Vec<String>,
    forecaster: Option<Py<PyAny>>,
    name: Option<String>,
) -> PyResult<String> {
    let custom = forecaster.map(|callback| {
        Arc::new(PyForecaster {
            callback,
            name: format!("python:{}", name.unwrap_or_else(|| "forecaster".into())),
            error: Mutex::new(None),
        })
    });
    let predictor = custom.clone().map(|c| c as Arc<dyn Predictor>);
    let records = py.detach(|| drcc_host::cli::commands::evaluate_with_flags(&flags, predictor));
    if let Some(c) = &custom
        && let Some(e) = c.error.lock().unwrap_or_else(|p| p.into_inner()).take()
    {
        return Err(e);
    }
    let records = records.map_err(|e| EvalError::new_err(e.to_string()))?;
    serde_json::to_string(&records).map_err(|e| EvalError::new_err(e.to_string()))
}

/// The module `drcc._drcc`.
#[pymodule]
fn _drcc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyController>()?;
    m.add_class::<PyPlan>()?;
    m.add_class::<PyRequest>()?;
    m.add_function(wrap_pyfunction!(risk, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("EvalError", m.py().get_type::<EvalError>())?;
    m.add("HORIZON", K)?;
    m.add("SAMPLES", 400usize)?;
    m.add("CAPACITY", CAPACITY)?;
    m.add("DT", DT)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
