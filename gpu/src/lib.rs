//! GPU evaluation of DRCC-MPC candidate batches (wgpu compute, DESIGN §3).
//!
//! [`GpuEvaluator`] implements [`drcc_core::BatchEvaluator`], so the whole controller runs on
//! the GPU with one switch:
//!
//! ```no_run
//! # use drcc_core::{ControllerConfig, PaperController, PaperPredictions, Vec2};
//! # use rand_core::SeedableRng;
//! let mut controller = PaperController::new(ControllerConfig::default()).unwrap();
//! let mut gpu = drcc_gpu::GpuEvaluator::new().expect("a GPU adapter");
//! let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
//! let preds = PaperPredictions::new();
//! let (robot, goal) = (Vec2::new(-3.0, 0.0), Vec2::new(3.0, 0.0));
//! // CPU: controller.step(robot, goal, &preds, &mut rng)
//! let plan = controller.step_batched(robot, goal, &preds, &mut rng, &mut gpu).unwrap();
//! # let _ = plan;
//! ```
//!
//! The compute shader (`evaluate.wgsl`, see [`SHADER_SOURCE`]) is a transcription of the
//! core's [`drcc_core::Problem::evaluate`] (rollout, cost of DESIGN §1.6, risk summary of the
//! paper / tight / reference-compatible models), one invocation per candidate, in the same
//! order of floating-point operations. On an IEEE-exact device (Mesa's lavapipe is one, see the
//! equivalence tests) the results are bit-identical to the core.
//!
//! The exact model ([`RiskModel::Exact`], DESIGN §1.4b) is the one exception: the core solves
//! its secular equation in `f64`, which WGSL does not portably have, so the shader runs the
//! same guarded Newton solve ([`drcc_core::exact`]) in `f32`, with the core's screening order
//! (Cantelli ceilings first, see [`drcc_core::risk::exact_ceiling`]; the shader's ceiling is
//! `f32` with its rounding added, the core's `f64`). Its cost is bit-identical as
//! above; its max risk and risk score agree with the core to a tolerance, and like the core's
//! the `f32` solve returns the lower end of its root bracket, so it errs towards infeasible
//! (the equivalence tests state the tolerances and check that the GPU never calls feasible a
//! candidate the core finds clearly infeasible).
//!
//! Buffers are allocated on the first [`BatchEvaluator::begin`] and grow only when the number
//! of candidates, the horizon or the number of pedestrians grows; a steady stream of batches of
//! one size creates no GPU buffer (see [`GpuStats::buffer_allocations`]).
//!
//! For large batches, [`GpuEvaluator::with_reduction`] turns on a GPU-side selection: a radix
//! select finds the `E`-th best key under the CEM's selection rule, and only the candidates
//! that can be elite are read back and visited.

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use drcc_core::cem::Evaluation;
use drcc_core::{BatchEvaluator, Problem, RiskModel, Sym2, Vec2};

/// The WGSL source of the compute shaders (one module, four entry points).
pub const SHADER_SOURCE: &str = include_str!("evaluate.wgsl");

/// Batches with at least this many candidates use the GPU-side reduction when one is enabled
/// with [`GpuEvaluator::with_reduction`] (DESIGN §3: "for large N (≥ 16k)").
pub const REDUCTION_MIN_CANDIDATES: usize = 16_384;

const WORKGROUP: u32 = 64;
/// Words of the state buffer: counters (16) and a 256-bin histogram.
const STATE_WORDS: usize = 16 + 256;
const STATE_COMPACT_COUNT: usize = 4;
/// Bytes of the state prefix read back with the compacted list.
const STATE_HEADER_BYTES: u64 = 64;

/// Why the GPU backend failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GpuError {
    /// No GPU adapter (Vulkan device) was found: no driver, or no device. On a machine
    /// without a GPU, install Mesa's software Vulkan driver (Debian: `mesa-vulkan-drivers`).
    NoAdapter(String),
    /// The adapter refused to create a device.
    RequestDevice(String),
    /// The shaders failed to compile or link on this device (a driver or wgpu bug: the WGSL is
    /// validated by the tests).
    Shader(String),
    /// [`BatchEvaluator::evaluate`] or [`BatchEvaluator::push`] before
    /// [`BatchEvaluator::begin`].
    NotBegun,
    /// [`BatchEvaluator::evaluate`] was called after fewer pushes than the problem's
    /// candidates (or a pushed index was out of range).
    IncompleteBatch {
        /// Distinct candidates pushed since the last evaluation.
        pushed: usize,
        /// Candidates the problem announced.
        expected: usize,
    },
    /// The problem's risk model has no GPU implementation.
    UnsupportedModel(RiskModel),
    /// The problem's plant has no GPU implementation (the shader rolls out the single
    /// integrator only; the differential drive runs on the CPU).
    UnsupportedPlant(&'static str),
    /// A buffer would exceed the device's limits.
    TooLarge {
        /// Which buffer.
        what: &'static str,
        /// Bytes it needs.
        bytes: u64,
        /// The device's limit.
        limit: u64,
    },
    /// Waiting for the device or mapping the result buffer failed.
    Readback(String),
}

impl fmt::Display for GpuError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoAdapter(e) => write!(
                f,
                "no GPU adapter found ({e}); on a machine without a GPU install Mesa's software \
                 Vulkan driver (mesa-vulkan-drivers)"
            ),
            Self::RequestDevice(e) => write!(f, "the GPU adapter refused a device: {e}"),
            Self::Shader(e) => write!(f, "GPU shader compilation failed: {e}"),
            Self::NotBegun => write!(f, "GPU batch used before begin()"),
            Self::IncompleteBatch { pushed, expected } => write!(
                f,
                "GPU batch incomplete: {pushed} of {expected} candidates pushed"
            ),
            Self::UnsupportedModel(m) => write!(f, "risk model {m:?} has no GPU implementation"),
            Self::UnsupportedPlant(p) => write!(
                f,
                "plant {p} has no GPU implementation (the shader rolls out the single integrator); use the CPU backend"
            ),
            Self::TooLarge { what, bytes, limit } => write!(
                f,
                "GPU buffer {what} needs {bytes} bytes, the device allows {limit}"
            ),
            Self::Readback(e) => write!(f, "GPU readback failed: {e}"),
        }
    }
}

impl std::error::Error for GpuError {}

/// The shader's code of a risk model (the `switch` in `risk_value` of the WGSL), or `None`
/// when the GPU has no implementation of it (every model has one at present; the `Option`
/// and [`GpuError::UnsupportedModel`] stay for models added to the core later).
pub fn model_code(model: RiskModel) -> Option<u32> {
    match model {
        RiskModel::Paper => Some(0),
        RiskModel::Tight => Some(1),
        RiskModel::ReferenceCompat => Some(2),
        // DESIGN §1.4b: the secular-equation solve of drcc_core::exact, in f32 (see the WGSL).
        RiskModel::Exact => Some(3),
        RiskModel::Gaussian => Some(4),
        RiskModel::MeanOnly => Some(5),
    }
}

/// `det Σ = Σ_xx Σ_yy − Σ_xy²`, in `f64` (the products of `f32` values are exact there) and
/// rounded once: the input of the shader's exact-model eigenvalues (`exact_delta2` in the WGSL),
/// where `f32` arithmetic would cancel for a nearly singular `Σ` (`drcc_core::exact`'s `eigen`
/// computes the smaller eigenvalue in `f64` for the same reason).
pub fn determinant(cov: Sym2) -> f32 {
    let (a, b, c) = (f64::from(cov.xx), f64::from(cov.xy), f64::from(cov.yy));
    (a * c - b * b) as f32
}

/// Counters of the backend's work, for tests and logs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GpuStats {
    /// GPU buffers created since construction (grows only when a batch is larger than all
    /// before it).
    pub buffer_allocations: u64,
    /// Batches evaluated.
    pub batches: u64,
    /// Candidates evaluated on the GPU.
    pub candidates: u64,
    /// Candidates read back and handed to the visitor.
    pub visited: u64,
    /// Batches that used the GPU-side reduction.
    pub reduced_batches: u64,
}

/// A description of the adapter in use.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AdapterSummary {
    /// Device name (e.g. `llvmpipe (LLVM 15.0.6, 256 bits)` for lavapipe).
    pub name: String,
    /// Driver name and version.
    pub driver: String,
    /// Device kind as wgpu reports it (`Cpu` for a software driver).
    pub device_type: String,
    /// Graphics API backend (`Vulkan`).
    pub backend: String,
}

impl AdapterSummary {
    /// `true` for a software (CPU) driver such as lavapipe.
    pub fn is_software(&self) -> bool {
        self.device_type == "Cpu"
    }
}

impl fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}, {}, {})",
            self.name, self.driver, self.device_type, self.backend
        )
    }
}

/// Device buffers sized for a capacity; replaced (never shrunk) when a batch needs more.
struct Buffers {
    /// Candidates × steps the inputs buffer holds.
    input_slots: usize,
    /// Candidates the result, compacted and readback buffers hold.
    candidates: usize,
    /// Moments (pedestrians × steps) the moments buffer holds.
    moment_slots: usize,
    inputs: wgpu::Buffer,
    moments: wgpu::Buffer,
    results: wgpu::Buffer,
    state: wgpu::Buffer,
    compacted: wgpu::Buffer,
    readback: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// Problem data of the current control step.
#[derive(Clone, Copy, Debug, Default)]
struct Step {
    candidates: usize,
    horizon: usize,
    pedestrians: usize,
}

/// A [`BatchEvaluator`] that evaluates each batch of candidates with a wgpu compute shader.
///
/// One value serves any `K` and `P` (the trait is implemented for all of them); its device
/// buffers grow to the largest batch seen. Create one per thread of control and reuse it.
pub struct GpuEvaluator {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: AdapterSummary,
    max_binding: u64,
    max_groups: u32,
    layout: wgpu::BindGroupLayout,
    evaluate: wgpu::ComputePipeline,
    histogram: wgpu::ComputePipeline,
    scan: wgpu::ComputePipeline,
    compact: wgpu::ComputePipeline,
    params: wgpu::Buffer,
    buffers: Option<Buffers>,
    /// Candidate-major host copy of the inputs (what the visitor is handed).
    host_inputs: Vec<Vec2>,
    /// Step-major upload staging (`[k·N + c]` as `x, y`).
    upload: Vec<f32>,
    moments_upload: Vec<[f32; 4]>,
    results: Vec<[f32; 4]>,
    records: Vec<[u32; 4]>,
    pushed: Vec<bool>,
    pushed_count: usize,
    step: Option<Step>,
    reduction_top: Option<usize>,
    reduction_min: usize,
    map_status: Arc<AtomicU32>,
    stats: GpuStats,
}

impl fmt::Debug for GpuEvaluator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("GpuEvaluator")
            .field("adapter", &self.adapter)
            .field("reduction_top", &self.reduction_top)
            .field("reduction_min", &self.reduction_min)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

const MAP_PENDING: u32 = 0;
const MAP_OK: u32 = 1;
const MAP_FAILED: u32 = 2;

impl GpuEvaluator {
    /// Opens the first Vulkan adapter (preferring a high-performance GPU; the environment
    /// variables of wgpu, e.g. `WGPU_ADAPTER_NAME`, are honoured), compiles the shaders and
    /// returns an evaluator without reduction.
    ///
    /// Errors: [`GpuError::NoAdapter`] when there is no adapter (never a panic),
    /// [`GpuError::RequestDevice`] when the adapter refuses a device.
    pub fn new() -> Result<Self, GpuError> {
        pollster::block_on(Self::new_async())
    }

    async fn new_async() -> Result<Self, GpuError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::VULKAN;
        desc.flags = wgpu::InstanceFlags::empty();
        let desc = desc.with_env();
        let instance = wgpu::Instance::new(desc);
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let summary = AdapterSummary {
            name: info.name.clone(),
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
            device_type: format!("{:?}", info.device_type),
            backend: format!("{:?}", info.backend),
        };
        let limits = adapter.limits();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("drcc-gpu"),
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::RequestDevice(e.to_string()))?;
        let max_binding = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);

        // Shader or pipeline errors come back as a value, not as wgpu's default panic.
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("drcc evaluate.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SHADER_SOURCE.into()),
        });
        let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("drcc bind group layout"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                },
                storage(1, true),
                storage(2, true),
                storage(3, false),
                storage(4, false),
                storage(5, false),
            ],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("drcc pipeline layout"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let evaluate = pipeline("evaluate");
        let histogram = pipeline("select_histogram");
        let scan = pipeline("select_scan");
        let compact = pipeline("select_compact");
        if let Some(e) = scope.pop().await {
            return Err(GpuError::Shader(e.to_string()));
        }
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("drcc params"),
            size: 64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Ok(Self {
            device,
            queue,
            adapter: summary,
            max_binding,
            max_groups: limits.max_compute_workgroups_per_dimension,
            layout,
            evaluate,
            histogram,
            scan,
            compact,
            params,
            buffers: None,
            host_inputs: Vec::new(),
            upload: Vec::new(),
            moments_upload: Vec::new(),
            results: Vec::new(),
            records: Vec::new(),
            pushed: Vec::new(),
            pushed_count: 0,
            step: None,
            reduction_top: None,
            reduction_min: REDUCTION_MIN_CANDIDATES,
            map_status: Arc::new(AtomicU32::new(MAP_PENDING)),
            stats: GpuStats {
                buffer_allocations: 1,
                ..GpuStats::default()
            },
        })
    }

    /// Enables the GPU-side reduction for batches of at least [`REDUCTION_MIN_CANDIDATES`]
    /// candidates, for a CEM that keeps `top` elites (`E`; the controller's `E` const
    /// parameter, 40 in the paper's configuration).
    ///
    /// With it, [`BatchEvaluator::evaluate`] visits only candidates that can be elite under the
    /// selection rule of DESIGN §1.7 step 3 — if any candidate is feasible (max risk ≤ 0), the
    /// feasible ones whose cost is at most the `top`-th smallest feasible cost; else those whose
    /// risk score is at most the `top`-th smallest score — in increasing index order. Ties at
    /// the threshold are all visited, so the elite *set* is the same as when visiting every
    /// candidate. Two things differ from the full visit: the plan's `feasible_candidates`
    /// count (skipped feasible candidates are not counted), and the storage order of the
    /// core's elite set, on which the rounding of its refit sum depends (the next iteration's
    /// sampling mean can differ in the last bits; `reduced_controller_step_matches_core` in
    /// tests/tests/gpu_equivalence.rs measures it).
    ///
    /// Without reduction (the default) every candidate is read back and visited.
    pub fn with_reduction(mut self, top: usize) -> Self {
        self.reduction_top = Some(top.max(1));
        self
    }

    /// Sets or clears the reduction (see [`Self::with_reduction`]) on an existing evaluator.
    pub fn set_reduction(&mut self, top: Option<usize>) {
        self.reduction_top = top.map(|t| t.max(1));
    }

    /// Changes the batch size from which the reduction is used (default
    /// [`REDUCTION_MIN_CANDIDATES`]); mainly for tests on small batches.
    pub fn set_reduction_min_candidates(&mut self, candidates: usize) {
        self.reduction_min = candidates;
    }

    /// The adapter in use.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.adapter
    }

    /// Work counters since construction.
    pub fn stats(&self) -> GpuStats {
        self.stats
    }

    /// Evaluates `candidates` against `problem` and writes each candidate's evaluation to
    /// `out` (same length), without selection: a convenience for tests and benchmarks
    /// (upload, dispatch, full readback). Ignores the reduction setting.
    pub fn evaluate_all<const K: usize, const P: usize>(
        &mut self,
        problem: &Problem<'_, K, P>,
        candidates: &[[Vec2; K]],
        out: &mut [Evaluation],
    ) -> Result<(), GpuError> {
        let mut problem = *problem;
        problem.candidates = candidates.len();
        <Self as BatchEvaluator<K, P>>::begin(self, &problem)?;
        for (i, c) in candidates.iter().enumerate() {
            <Self as BatchEvaluator<K, P>>::push(self, i as u32, c);
        }
        let saved = self.reduction_top.take();
        let mut slot = out.iter_mut();
        let r = <Self as BatchEvaluator<K, P>>::evaluate(self, &mut |_, _, ev| {
            if let Some(o) = slot.next() {
                *o = ev;
            }
        });
        self.reduction_top = saved;
        r
    }

    fn create_buffer(&mut self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.stats.buffer_allocations += 1;
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(16),
            usage,
            mapped_at_creation: false,
        })
    }

    fn check_size(&self, what: &'static str, bytes: u64) -> Result<(), GpuError> {
        if bytes > self.max_binding {
            return Err(GpuError::TooLarge {
                what,
                bytes,
                limit: self.max_binding,
            });
        }
        Ok(())
    }

    /// Makes sure the device buffers hold `step`; grows (recreates) only what is too small.
    fn ensure_buffers(&mut self, step: Step) -> Result<(), GpuError> {
        let input_slots = step.candidates * step.horizon;
        let moment_slots = (step.pedestrians * step.horizon).max(1);
        let candidates = step.candidates.max(1);
        self.check_size("inputs", input_slots as u64 * 8)?;
        self.check_size("moments", moment_slots as u64 * 32)?;
        self.check_size("results", (candidates as u64 + 4) * 16)?;
        let (have_in, have_m, have_c) = self
            .buffers
            .as_ref()
            .map_or((0, 0, 0), |b| (b.input_slots, b.moment_slots, b.candidates));
        if input_slots <= have_in && moment_slots <= have_m && candidates <= have_c {
            return Ok(());
        }
        use wgpu::BufferUsages as U;
        let old = self.buffers.take();
        let (input_slots, moment_slots, candidates) = (
            input_slots.max(have_in),
            moment_slots.max(have_m),
            candidates.max(have_c),
        );
        let keep = |o: &Option<Buffers>, f: fn(&Buffers) -> (usize, &wgpu::Buffer), need: usize| {
            o.as_ref()
                .map(f)
                .filter(|(cap, _)| *cap >= need)
                .map(|(_, b)| b.clone())
        };
        let inputs = match keep(&old, |b| (b.input_slots, &b.inputs), input_slots) {
            Some(b) => b,
            None => self.create_buffer(
                "drcc inputs",
                input_slots as u64 * 8,
                U::STORAGE | U::COPY_DST,
            ),
        };
        let moments = match keep(&old, |b| (b.moment_slots, &b.moments), moment_slots) {
            Some(b) => b,
            None => self.create_buffer(
                "drcc moments",
                moment_slots as u64 * 32,
                U::STORAGE | U::COPY_DST,
            ),
        };
        let c_old = keep(&old, |b| (b.candidates, &b.results), candidates);
        let (results, compacted, readback) = match (c_old, old.as_ref()) {
            (Some(r), Some(o)) => (r, o.compacted.clone(), o.readback.clone()),
            _ => (
                self.create_buffer(
                    "drcc results",
                    candidates as u64 * 16,
                    U::STORAGE | U::COPY_SRC,
                ),
                self.create_buffer(
                    "drcc compacted",
                    candidates as u64 * 16,
                    U::STORAGE | U::COPY_SRC,
                ),
                self.create_buffer(
                    "drcc readback",
                    STATE_HEADER_BYTES + candidates as u64 * 16,
                    U::MAP_READ | U::COPY_DST,
                ),
            ),
        };
        let state = match old.as_ref() {
            Some(o) => o.state.clone(),
            None => self.create_buffer(
                "drcc state",
                STATE_WORDS as u64 * 4,
                U::STORAGE | U::COPY_SRC | U::COPY_DST,
            ),
        };
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("drcc bind group"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: inputs.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: moments.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: results.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: state.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 5,
                    resource: compacted.as_entire_binding(),
                },
            ],
        });
        self.buffers = Some(Buffers {
            input_slots,
            candidates,
            moment_slots,
            inputs,
            moments,
            results,
            state,
            compacted,
            readback,
            bind_group,
        });
        Ok(())
    }

    /// Maps `readback[0..bytes]`, waits, and copies it out with `read`.
    fn read_back(&self, bytes: u64, read: impl FnOnce(&[u8])) -> Result<(), GpuError> {
        let buffers = self.buffers.as_ref().ok_or(GpuError::NotBegun)?;
        let status = Arc::clone(&self.map_status);
        status.store(MAP_PENDING, Ordering::Release);
        let slice = buffers.readback.slice(0..bytes);
        slice.map_async(wgpu::MapMode::Read, move |r| {
            status.store(
                if r.is_ok() { MAP_OK } else { MAP_FAILED },
                Ordering::Release,
            );
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        match self.map_status.load(Ordering::Acquire) {
            MAP_OK => {}
            MAP_FAILED => return Err(GpuError::Readback("map_async failed".into())),
            _ => return Err(GpuError::Readback("mapping did not complete".into())),
        }
        {
            let view = slice
                .get_mapped_range()
                .map_err(|e| GpuError::Readback(e.to_string()))?;
            read(&view);
        }
        buffers.readback.unmap();
        Ok(())
    }

    fn dispatch(
        encoder: &mut wgpu::CommandEncoder,
        pipeline: &wgpu::ComputePipeline,
        bind: &wgpu::BindGroup,
        groups: u32,
    ) {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: None,
            timestamp_writes: None,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, bind, &[]);
        pass.dispatch_workgroups(groups, 1, 1);
    }

    /// Records and runs the evaluation (and the reduction when `reduce`), then fills
    /// `self.results` (full) or `self.records` (reduced). Returns whether the reduction was
    /// used.
    fn run_batch(&mut self, step: Step, reduce: bool) -> Result<bool, GpuError> {
        let n = step.candidates;
        let buffers = self.buffers.as_ref().ok_or(GpuError::NotBegun)?;
        self.queue.write_buffer(
            &buffers.inputs,
            0,
            bytemuck::cast_slice(&self.upload[..2 * n * step.horizon]),
        );
        let groups = (n as u32).div_ceil(WORKGROUP);
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        encoder.clear_buffer(&buffers.state, 0, None);
        Self::dispatch(&mut encoder, &self.evaluate, &buffers.bind_group, groups);
        // Records the reduction's read-back size: the header plus up to `cap` records.
        let cap = if reduce {
            let top = self.reduction_top.unwrap_or(1);
            // `Params::top` (the last word): the reduction may have been set after begin().
            self.queue
                .write_buffer(&self.params, 60, bytemuck::bytes_of(&(top as u32)));
            for _ in 0..4 {
                Self::dispatch(&mut encoder, &self.histogram, &buffers.bind_group, groups);
                Self::dispatch(&mut encoder, &self.scan, &buffers.bind_group, 1);
            }
            Self::dispatch(&mut encoder, &self.compact, &buffers.bind_group, groups);
            let cap = n.min(4 * top + 256);
            encoder.copy_buffer_to_buffer(
                &buffers.state,
                0,
                &buffers.readback,
                0,
                STATE_HEADER_BYTES,
            );
            encoder.copy_buffer_to_buffer(
                &buffers.compacted,
                0,
                &buffers.readback,
                STATE_HEADER_BYTES,
                cap as u64 * 16,
            );
            cap
        } else {
            encoder.copy_buffer_to_buffer(&buffers.results, 0, &buffers.readback, 0, n as u64 * 16);
            0
        };
        self.queue.submit(Some(encoder.finish()));

        if !reduce {
            self.read_results(n)?;
            return Ok(false);
        }
        let mut count = 0usize;
        let mut fits = true;
        {
            let mut records = std::mem::take(&mut self.records);
            records.clear();
            let r = self.read_back(STATE_HEADER_BYTES + cap as u64 * 16, |bytes| {
                let (header, body) = bytes.split_at(STATE_HEADER_BYTES as usize);
                let word = |i: usize| {
                    header
                        .get(4 * i..4 * i + 4)
                        .map_or(0, |w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
                };
                count = word(STATE_COMPACT_COUNT) as usize;
                fits = count <= cap;
                if fits {
                    records.extend(
                        body.chunks_exact(16)
                            .take(count)
                            .map(bytemuck::pod_read_unaligned::<[u32; 4]>),
                    );
                }
            });
            self.records = records;
            r?;
        }
        if fits {
            // The compaction appends in arbitrary order; the visitor needs increasing index.
            self.records.sort_unstable_by_key(|r| r[0]);
            return Ok(true);
        }
        // Massive ties at the threshold: read everything back instead (always correct).
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        let buffers = self.buffers.as_ref().ok_or(GpuError::NotBegun)?;
        encoder.copy_buffer_to_buffer(&buffers.results, 0, &buffers.readback, 0, n as u64 * 16);
        self.queue.submit(Some(encoder.finish()));
        self.read_results(n)?;
        Ok(false)
    }

    /// Reads the first `n` results back into `self.results` (no allocation once grown).
    fn read_results(&mut self, n: usize) -> Result<(), GpuError> {
        let mut results = std::mem::take(&mut self.results);
        results.clear();
        let r = self.read_back(n as u64 * 16, |bytes| {
            results.extend(
                bytes
                    .chunks_exact(16)
                    .map(bytemuck::pod_read_unaligned::<[f32; 4]>),
            );
        });
        self.results = results;
        r
    }
}

/// The `Params` uniform of the WGSL, as 16 little-endian words.
fn params_words<const K: usize, const P: usize>(
    problem: &Problem<'_, K, P>,
    model: u32,
    step: Step,
    top: u32,
) -> [u32; 16] {
    let f = f32::to_bits;
    let (w, risk) = (&problem.cost, &problem.risk);
    [
        f(problem.robot.x),
        f(problem.robot.y),
        f(problem.goal.x),
        f(problem.goal.y),
        f(problem.plant.dt()),
        f(w.position),
        f(w.terminal),
        f(w.input),
        f(w.discount),
        f(risk.collision_radius),
        f(risk.epsilon),
        model,
        step.candidates as u32,
        step.pedestrians as u32,
        step.horizon as u32,
        top,
    ]
}

impl<const K: usize, const P: usize> BatchEvaluator<K, P> for GpuEvaluator {
    type Error = GpuError;

    fn begin(&mut self, problem: &Problem<'_, K, P>) -> Result<(), GpuError> {
        self.step = None;
        let model =
            model_code(problem.risk.model).ok_or(GpuError::UnsupportedModel(problem.risk.model))?;
        if problem.plant.single_integrator().is_none() {
            return Err(GpuError::UnsupportedPlant("differential drive"));
        }
        // One invocation per candidate, 64 per workgroup, one dispatch dimension.
        let max_candidates = u64::from(self.max_groups) * u64::from(WORKGROUP);
        if problem.candidates as u64 > max_candidates {
            return Err(GpuError::TooLarge {
                what: "candidates (count, not bytes)",
                bytes: problem.candidates as u64,
                limit: max_candidates,
            });
        }
        let peds = problem.predictions.steps();
        let step = Step {
            candidates: problem.candidates,
            horizon: K,
            pedestrians: peds.len(),
        };
        self.ensure_buffers(step)?;
        let top = self.reduction_top.unwrap_or(0) as u32;
        let words = params_words(problem, model, step, top);
        let buffers = self.buffers.as_ref().ok_or(GpuError::NotBegun)?;
        self.queue
            .write_buffer(&self.params, 0, bytemuck::cast_slice(&words));
        // Moments, step-major (see the WGSL's `moments` binding).
        self.moments_upload.clear();
        // The Gaussian baseline's quantile, as drcc_core::risk::evaluate computes it.
        let z = drcc_core::risk::normal_quantile(1.0 - problem.risk.epsilon).max(0.0);
        for k in 0..K {
            for ped in peds {
                let m = &ped[k];
                self.moments_upload
                    .push([m.mean.x, m.mean.y, m.cov.xx, m.cov.xy]);
                self.moments_upload
                    .push([m.cov.yy, determinant(m.cov), z, 0.0]);
            }
        }
        if !self.moments_upload.is_empty() {
            self.queue.write_buffer(
                &buffers.moments,
                0,
                bytemuck::cast_slice(&self.moments_upload),
            );
        }
        let n = step.candidates;
        self.host_inputs.clear();
        self.host_inputs.resize(n * K, Vec2::ZERO);
        self.upload.clear();
        self.upload.resize(2 * n * K, 0.0);
        self.pushed.clear();
        self.pushed.resize(n, false);
        self.pushed_count = 0;
        self.step = Some(step);
        Ok(())
    }

    fn push(&mut self, index: u32, inputs: &[Vec2; K]) {
        let Some(step) = self.step else {
            return;
        };
        let c = index as usize;
        if c >= step.candidates {
            return;
        }
        self.host_inputs[c * K..(c + 1) * K].copy_from_slice(inputs);
        let n = step.candidates;
        for (k, u) in inputs.iter().enumerate() {
            let at = 2 * (k * n + c);
            self.upload[at] = u.x;
            self.upload[at + 1] = u.y;
        }
        if !self.pushed[c] {
            self.pushed[c] = true;
            self.pushed_count += 1;
        }
    }

    fn evaluate(
        &mut self,
        visit: &mut dyn FnMut(u32, &[Vec2; K], Evaluation),
    ) -> Result<(), GpuError> {
        let step = self.step.ok_or(GpuError::NotBegun)?;
        if self.pushed_count != step.candidates {
            return Err(GpuError::IncompleteBatch {
                pushed: self.pushed_count,
                expected: step.candidates,
            });
        }
        self.pushed.iter_mut().for_each(|p| *p = false);
        self.pushed_count = 0;
        let n = step.candidates;
        if n == 0 {
            return Ok(());
        }
        let reduce = self.reduction_top.is_some() && n >= self.reduction_min;
        let reduced = self.run_batch(step, reduce)?;
        self.stats.batches += 1;
        self.stats.candidates += n as u64;
        let host = &self.host_inputs;
        let inputs_of = |c: usize| host.get(c * K..).and_then(|s| s.first_chunk::<K>());
        if reduced {
            self.stats.reduced_batches += 1;
            self.stats.visited += self.records.len() as u64;
            for r in &self.records {
                let c = r[0] as usize;
                let ev = Evaluation {
                    cost: f32::from_bits(r[1]),
                    max_risk: f32::from_bits(r[2]),
                    score: f32::from_bits(r[3]),
                };
                if let Some(u) = inputs_of(c) {
                    visit(r[0], u, ev);
                }
            }
        } else {
            self.stats.visited += n as u64;
            for (c, r) in self.results.iter().enumerate().take(n) {
                let ev = Evaluation {
                    cost: r[0],
                    max_risk: r[1],
                    score: r[2],
                };
                if let Some(u) = inputs_of(c) {
                    visit(c as u32, u, ev);
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn models_have_distinct_codes_matching_the_shader() {
        assert_eq!(model_code(RiskModel::Paper), Some(0));
        assert_eq!(model_code(RiskModel::Tight), Some(1));
        assert_eq!(model_code(RiskModel::ReferenceCompat), Some(2));
        assert_eq!(model_code(RiskModel::Exact), Some(3));
        assert_eq!(model_code(RiskModel::Gaussian), Some(4));
        assert_eq!(model_code(RiskModel::MeanOnly), Some(5));
        for (name, code) in [
            ("MODEL_PAPER", 0),
            ("MODEL_TIGHT", 1),
            ("MODEL_REFERENCE_COMPAT", 2),
            ("MODEL_EXACT", 3),
        ] {
            let decl = format!("const {name}: u32 = {code}u;");
            assert!(SHADER_SOURCE.contains(&decl), "{decl} missing in the WGSL");
        }
    }

    #[test]
    fn determinant_is_accurate_for_nearly_singular_covariances() {
        // Σ = l·v vᵀ rounded to f32: the f32 formula cancels to noise, the f64 one keeps the
        // (tiny, possibly negative) determinant of the f32 matrix, up to one rounding.
        let (c, s) = (0.6f32, 0.8f32);
        let cov = Sym2::new(0.3 * c * c, 0.3 * c * s, 0.3 * s * s);
        let (a, b, d) = (f64::from(cov.xx), f64::from(cov.xy), f64::from(cov.yy));
        let want = a * d - b * b;
        let got = f64::from(determinant(cov));
        assert!(
            (got - want).abs() <= 1e-7 * want.abs(),
            "{got:e} vs {want:e}"
        );
        assert_eq!(determinant(Sym2::new(2.0, 0.5, 1.0)), 1.75);
    }

    #[test]
    fn errors_read_well() {
        let e = GpuError::NoAdapter("none".into());
        assert!(e.to_string().contains("mesa-vulkan-drivers"));
        let e = GpuError::IncompleteBatch {
            pushed: 3,
            expected: 400,
        };
        assert_eq!(
            e.to_string(),
            "GPU batch incomplete: 3 of 400 candidates pushed"
        );
    }
}
