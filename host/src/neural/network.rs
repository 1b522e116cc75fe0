//! The neural forecaster's network (eqs. N3–N6 of [`super`]) in `burn`, its parameters in the
//! model file's order, and the energy-score loss (eq. N7).

use burn::module::Module;
use burn::nn::Linear;
use burn::tensor::activation::{relu, softmax};
use burn::tensor::{Device, Tensor, TensorData};

use crate::nn::{LayerWeights, linear, mlp, read_linear};

use super::{ATT, EGO, HIDDEN, HORIZON, LATENT, NB_FEAT, NB_HIDDEN, SLOTS};

/// `(fan_in, fan_out)` of every layer, in the order of the model file: the history encoder
/// (2), the neighbour encoder (2), the attention query and key (1 each), the decoder (3).
pub fn layer_shapes() -> Vec<(usize, usize)> {
    vec![
        (EGO, HIDDEN),
        (HIDDEN, HIDDEN),
        (NB_FEAT, NB_HIDDEN),
        (NB_HIDDEN, NB_HIDDEN),
        (HIDDEN, ATT),
        (NB_HIDDEN, ATT),
        (HIDDEN + NB_HIDDEN + LATENT, HIDDEN),
        (HIDDEN, HIDDEN),
        (HIDDEN, 2 * HORIZON),
    ]
}

/// Every layer's parameters, in [`layer_shapes`] order.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    /// The layers.
    pub layers: Vec<LayerWeights>,
}

impl Weights {
    /// PyTorch's initialisation ([`LayerWeights::init`]) from a PCG stream seeded by `seed`,
    /// with the last layer scaled by 0.1 so that training starts near constant velocity.
    pub fn init(seed: u64) -> Self {
        let mut layers = crate::nn::init_layers(&layer_shapes(), seed);
        if let Some(l) = layers.last_mut() {
            l.weight
                .iter_mut()
                .chain(&mut l.bias)
                .for_each(|w| *w *= 0.1);
        }
        Self { layers }
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.layers.iter().map(LayerWeights::parameter_count).sum()
    }
}

/// The network ([module docs](super)).
#[derive(Module, Debug)]
pub struct Network {
    history: Vec<Linear>,
    neighbours: Vec<Linear>,
    query: Linear,
    key: Linear,
    decoder: Vec<Linear>,
}

/// A batch of inputs as tensors: `ego [B, EGO]`, `nb [B, SLOTS, NB_FEAT]`, `mask [B, SLOTS]`,
/// `sigma [B, 1]`, `stride [B, 1]`.
pub struct Batch {
    /// Eq. N1.
    pub ego: Tensor<2>,
    /// Eq. N2.
    pub nb: Tensor<3>,
    /// Additive attention mask.
    pub mask: Tensor<2>,
    /// `σ` (m).
    pub sigma: Tensor<2>,
    /// `s·Δt` (m).
    pub stride: Tensor<2>,
}

impl Batch {
    /// The batch of `b` inputs from flat arrays laid out as [`super::features::Windows`].
    pub fn new(
        ego: Vec<f32>,
        nb: Vec<f32>,
        mask: Vec<f32>,
        sigma: Vec<f32>,
        stride: Vec<f32>,
        device: &Device,
    ) -> Self {
        let b = sigma.len();
        Self {
            ego: Tensor::from_data(TensorData::new(ego, [b, EGO]), device),
            nb: Tensor::from_data(TensorData::new(nb, [b, SLOTS, NB_FEAT]), device),
            mask: Tensor::from_data(TensorData::new(mask, [b, SLOTS]), device),
            sigma: Tensor::from_data(TensorData::new(sigma, [b, 1]), device),
            stride: Tensor::from_data(TensorData::new(stride, [b, 1]), device),
        }
    }
}

impl Network {
    /// The network with `weights` on `device`.
    pub fn from_weights(weights: &Weights, device: &Device) -> Self {
        // The reader of the model file checks the layer count and shapes (`layer_shapes`).
        let l = |i: usize| linear(&weights.layers[i], device);
        let (history, neighbours) = (vec![l(0), l(1)], vec![l(2), l(3)]);
        let (query, key) = (l(4), l(5));
        let decoder = vec![l(6), l(7), l(8)];
        Self {
            history,
            neighbours,
            query,
            key,
            decoder,
        }
    }

    /// The network's parameters.
    pub fn weights(&self) -> Weights {
        Weights {
            layers: self
                .history
                .iter()
                .chain(&self.neighbours)
                .chain([&self.query, &self.key])
                .chain(&self.decoder)
                .map(read_linear)
                .collect(),
        }
    }

    /// The context `c = [h, a]` of each input (eqs. N3, N4): `[B, HIDDEN + NB_HIDDEN]`.
    pub fn context(&self, x: &Batch) -> Tensor<2> {
        let [b, slots, feat] = x.nb.dims();
        let h = mlp(&self.history, x.ego.clone(), true);
        let e = mlp(
            &self.neighbours,
            x.nb.clone().reshape([b * slots, feat]),
            true,
        );
        let k = self.key.forward(e.clone()).reshape([b, slots, ATT]);
        let q = self.query.forward(h.clone()).reshape([b, 1, ATT]);
        let scores = (k * q).sum_dim(2).reshape([b, slots]) / (ATT as f64).sqrt() + x.mask.clone();
        let w = softmax(scores, 1).reshape([b, slots, 1]);
        let a = (e.reshape([b, slots, NB_HIDDEN]) * w)
            .sum_dim(1)
            .reshape([b, NB_HIDDEN]);
        Tensor::cat(vec![h, a], 1)
    }

    /// `M` sampled futures per input for the latent draws `z [B, M, LATENT]` (eqs. N5, N6):
    /// `[B, M, 2·HORIZON]`, local positions (m), step-major `(x₁, y₁, x₂, …)`.
    pub fn forward(&self, x: &Batch, z: Tensor<3>) -> Tensor<3> {
        let [b, m, _] = z.dims();
        let c = self.context(x);
        let width = c.dims()[1];
        let c = c
            .reshape([b, 1, width])
            .expand([b, m, width])
            .reshape([b * m, width]);
        let input = Tensor::cat(vec![c, z.reshape([b * m, LATENT])], 1);
        let o = relu(self.decoder[0].forward(input));
        let o = relu(self.decoder[1].forward(o));
        let o = self.decoder[2].forward(o).reshape([b, m, 2 * HORIZON]);
        // Eq. N6: σ·o plus the constant-velocity path (k·stride, 0).
        let device = x.sigma.device();
        let ramp: Vec<f32> = (0..HORIZON).flat_map(|k| [(k + 1) as f32, 0.0]).collect();
        let ramp = Tensor::<2>::from_data(TensorData::new(ramp, [1, 2 * HORIZON]), &device);
        let cv = x.stride.clone().matmul(ramp).reshape([b, 1, 2 * HORIZON]);
        o * x.sigma.clone().reshape([b, 1, 1]) + cv
    }
}

/// Eq. N7, the mean over the batch of the energy score of each input's `M` samples
/// `x [B, M, D]` against its truth `y [B, D]` (the fair estimator of
/// [`crate::scoring::energy_score`], over the whole 12-step path):
/// ```text
/// ES = (1/M) Σₘ ‖xₘ − y‖ − 1/(2M(M−1)) Σ_{m≠m'} ‖xₘ − xₘ'‖
/// ```
/// The norms are `√(‖·‖² + 10⁻⁸)` so that the gradient is defined at 0 (the diagonal pairs,
/// which add `M·10⁻⁴` to the second sum). Also returned: the mean best-of-M ADE (m), for the log.
pub fn energy_loss(x: Tensor<3>, y: Tensor<2>) -> (Tensor<1>, Tensor<1>) {
    let [b, m, d] = x.dims();
    let diff = x.clone() - y.reshape([b, 1, d]);
    let to_truth = (diff.clone().powi_scalar(2).sum_dim(2) + 1e-8).sqrt(); // [B, M, 1]
    let pairs = (x.clone().reshape([b, m, 1, d]).expand([b, m, m, d])
        - x.reshape([b, 1, m, d]).expand([b, m, m, d]))
    .powi_scalar(2)
    .sum_dim(3)
        + 1e-8;
    let spread = pairs.sqrt().sum_dims(&[1, 2]).reshape([b]);
    let es = to_truth.mean_dim(1).reshape([b]) - spread / (2.0 * (m * (m - 1)) as f64);
    // Best-of-M ADE: per step distances [B, M, H], mean over steps, min over samples.
    let h = d / 2;
    let step = (diff.reshape([b, m, h, 2]).powi_scalar(2).sum_dim(3) + 1e-12)
        .sqrt()
        .reshape([b, m, h])
        .mean_dim(2)
        .reshape([b, m]);
    let best = step.min_dim(1).reshape([b]);
    (es.mean(), best.mean())
}
