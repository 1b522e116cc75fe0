//! The project's one deep-learning toolkit, on `burn` (CPU backend `flex`): a dense layer's
//! parameters in a plain form ([`LayerWeights`], what model files hold), their conversion to and
//! from `burn`'s [`Linear`], PyTorch's initialisation from the project's PCG stream, and the
//! ReLU multilayer perceptron. The SARL value network ([`crate::planners::sarl`]) and the
//! neural forecaster ([`crate::neural`]) are both built from these. Utilities: no import from
//! the crate.

use burn::module::Param;
use burn::nn::Linear;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use rand_core::Rng;

/// One dense layer's parameters: `weight[i·fan_out + o]` (input-major, burn's
/// `[d_input, d_output]`) and `bias[o]`; the layer computes `y = x W + b`.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerWeights {
    /// Inputs.
    pub fan_in: usize,
    /// Outputs.
    pub fan_out: usize,
    /// `fan_in × fan_out`, input-major.
    pub weight: Vec<f32>,
    /// `fan_out`.
    pub bias: Vec<f32>,
}

impl LayerWeights {
    /// PyTorch's `nn.Linear` initialisation, `U(−k, k)` with `k = 1/√fan_in` for weights and
    /// biases, drawn from `rng` (the weights input-major, then the biases).
    pub fn init(fan_in: usize, fan_out: usize, rng: &mut impl Rng) -> Self {
        let k = 1.0 / (fan_in as f64).sqrt();
        let mut draw = || ((2.0 * drcc_core::rng::uniform(rng) - 1.0) * k) as f32;
        let weight = (0..fan_in * fan_out).map(|_| draw()).collect();
        let bias = (0..fan_out).map(|_| draw()).collect();
        Self {
            fan_in,
            fan_out,
            weight,
            bias,
        }
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.weight.len() + self.bias.len()
    }
}

/// Every layer of a network of `shapes` (`(fan_in, fan_out)` in order) initialised by
/// [`LayerWeights::init`] from one PCG stream seeded by `seed`, layer after layer.
pub fn init_layers(shapes: &[(usize, usize)], seed: u64) -> Vec<LayerWeights> {
    use rand_core::SeedableRng;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    shapes
        .iter()
        .map(|&(fan_in, fan_out)| LayerWeights::init(fan_in, fan_out, &mut rng))
        .collect()
}

/// The `burn` layer holding `l` on `device`.
pub fn linear(l: &LayerWeights, device: &Device) -> Linear {
    let weight = Tensor::<2>::from_data(
        TensorData::new(l.weight.clone(), [l.fan_in, l.fan_out]),
        device,
    );
    let bias = Tensor::<1>::from_data(TensorData::new(l.bias.clone(), [l.fan_out]), device);
    Linear {
        weight: Param::from_tensor(weight),
        bias: Some(Param::from_tensor(bias)),
    }
}

/// The parameters of a `burn` layer (zero biases for a layer without).
pub fn read_linear(l: &Linear) -> LayerWeights {
    let w = l.weight.val();
    let [fan_in, fan_out] = w.dims();
    let weight = w.into_data().try_into_vec::<f32>().unwrap_or_default();
    let bias = l
        .bias
        .as_ref()
        .map(|b| {
            b.val()
                .into_data()
                .try_into_vec::<f32>()
                .unwrap_or_default()
        })
        .unwrap_or_else(|| vec![0.0; fan_out]);
    LayerWeights {
        fan_in,
        fan_out,
        weight,
        bias,
    }
}

/// `x` through `layers`, ReLU between them (and after the last if `last_relu`): CrowdNav's
/// `cadrl.py`, `mlp`.
pub fn mlp(layers: &[Linear], mut x: Tensor<2>, last_relu: bool) -> Tensor<2> {
    let n = layers.len();
    for (i, l) in layers.iter().enumerate() {
        x = l.forward(x);
        if i + 1 < n || last_relu {
            x = relu(x);
        }
    }
    x
}

/// What is wrong with a model file (SARL's or the neural forecaster's): `path: problem`.
#[derive(Debug, thiserror::Error)]
#[error("{}: {problem}", path.display())]
pub struct ModelFileError {
    /// The file.
    pub path: std::path::PathBuf,
    /// What is wrong.
    pub problem: String,
}

impl ModelFileError {
    /// The error `problem` of the file at `path`.
    pub fn new(path: &std::path::Path, problem: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            problem: problem.into(),
        }
    }
}

/// The bytes of the model file at `path`: a regular file of at most `max` bytes. The problem
/// is `not a {what} (…)` for something else, `cannot read the {what}: … ({hint})` for a file
/// that cannot be read.
pub fn read_model_file(
    path: &std::path::Path,
    what: &str,
    hint: &str,
    max: u64,
) -> Result<Vec<u8>, ModelFileError> {
    if let Ok(meta) = std::fs::metadata(path)
        && (!meta.is_file() || meta.len() > max)
    {
        return Err(ModelFileError::new(
            path,
            format!("not a {what} (not a regular file of at most {max} bytes)"),
        ));
    }
    std::fs::read(path)
        .map_err(|e| ModelFileError::new(path, format!("cannot read the {what}: {e} ({hint})")))
}

/// Appends `layers` to a model file's bytes in the form [`read_layers`] reads (`u32` count, the
/// shapes, the weights and biases), then the FNV-1a-64 checksum ([`crate::seeds::fnv1a`]) of
/// every byte of `out`: the end of every model file the project writes.
pub fn write_layers_and_checksum(out: &mut Vec<u8>, layers: &[LayerWeights]) {
    out.extend_from_slice(&(layers.len() as u32).to_le_bytes());
    for l in layers {
        out.extend_from_slice(&(l.fan_in as u32).to_le_bytes());
        out.extend_from_slice(&(l.fan_out as u32).to_le_bytes());
    }
    for l in layers {
        for v in l.weight.iter().chain(&l.bias) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    let sum = crate::seeds::fnv1a(out);
    out.extend_from_slice(&sum.to_le_bytes());
}

/// The layers at the end of a model file, read by `r`: `u32` count, then per layer `u32 fan_in,
/// u32 fan_out`, then per layer `f32 weight[fan_in·fan_out]` (input-major) and `f32
/// bias[fan_out]`, up to the last byte `r` holds. The count and every shape must be
/// `expected`'s, and every number finite; the error is the problem in words, naming
/// `network` (e.g. "SARL's network").
pub fn read_layers(
    r: &mut Reader<'_>,
    expected: &[(usize, usize)],
    network: &str,
) -> Result<Vec<LayerWeights>, String> {
    let n = r.u32() as usize;
    if n != expected.len() {
        return Err(format!("{n} layers; {network} has {}", expected.len()));
    }
    for (i, &(ei, eo)) in expected.iter().enumerate() {
        let (fi, fo) = (r.u32() as usize, r.u32() as usize);
        if (fi, fo) != (ei, eo) {
            return Err(format!(
                "layer {i} is {fi} × {fo}; in {network} it is {ei} × {eo}"
            ));
        }
    }
    let need: usize = expected.iter().map(|(i, o)| 4 * (i * o + o)).sum();
    if r.left() != need {
        return Err(format!(
            "{} bytes of weights; the layers need {need}",
            r.left()
        ));
    }
    let mut layers = Vec::with_capacity(n);
    for (i, &(fan_in, fan_out)) in expected.iter().enumerate() {
        let weight = r.f32s(fan_in * fan_out);
        let bias = r.f32s(fan_out);
        if let Some(v) = weight.iter().chain(&bias).find(|v| !v.is_finite()) {
            return Err(format!("layer {i} holds a non-finite weight ({v})"));
        }
        layers.push(LayerWeights {
            fan_in,
            fan_out,
            weight,
            bias,
        });
    }
    Ok(layers)
}

/// Little-endian reads from a model file's bytes whose length was checked before (a read past
/// the end gives zeros).
pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader of `bytes` from offset `at`.
    pub fn new(bytes: &'a [u8], at: usize) -> Self {
        Self { bytes, at }
    }
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        if let Some(s) = self.bytes.get(self.at..self.at + N) {
            out.copy_from_slice(s);
        }
        self.at += N;
        out
    }
    /// The next `u32`.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    /// The next `u64`.
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    /// The next `f32`.
    pub fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    /// Bytes left.
    pub fn left(&self) -> usize {
        self.bytes.len().saturating_sub(self.at)
    }
    /// The next `n` `f32`s.
    pub fn f32s(&mut self, n: usize) -> Vec<f32> {
        (0..n).map(|_| self.f32()).collect()
    }
    /// The next `n` bytes (fewer at the end).
    pub fn bytes(&mut self, n: usize) -> &'a [u8] {
        let end = (self.at + n).min(self.bytes.len());
        let s = &self.bytes[self.at.min(end)..end];
        self.at += n;
        s
    }
}
