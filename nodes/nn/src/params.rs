//! Parameters as one flat vector with a layout.
//!
//! Networks here are functions of a parameter list rather than `burn::Module`s: one flat `Vec<f32>`
//! is what the optimiser updates (Adam and SB3's *global* gradient-norm clip are a few loops over
//! it), what the learner sends to the actor as a policy version, and what a checkpoint stores.
//! Burn does the tensor algebra and the gradients; the flat vector is the single source of truth.

use burn::tensor::{Device, Tensor, TensorData};

/// One parameter tensor: a name and a 2-D shape (biases are `[1, n]` rows so they broadcast).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParamSpec {
    /// Where it sits in the net, for messages and checkpoints (`conv1.weight`, ...).
    pub name: String,
    /// Rows and columns.
    pub shape: [usize; 2],
}

impl ParamSpec {
    /// Number of floats.
    pub fn len(&self) -> usize {
        self.shape[0] * self.shape[1]
    }

    /// Whether it holds no float.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A layout and the values it describes.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// The tensors, in order.
    pub layout: Vec<ParamSpec>,
    /// All values, tensor after tensor, each row-major.
    pub values: Vec<f32>,
}

impl Params {
    /// Zero values for a layout.
    pub fn zeros(layout: Vec<ParamSpec>) -> Self {
        let n = layout.iter().map(ParamSpec::len).sum();
        Params {
            layout,
            values: vec![0.0; n],
        }
    }

    /// Total floats.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether there are no parameters.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The values of tensor `i`.
    pub fn slice(&self, i: usize) -> &[f32] {
        let start: usize = self.layout[..i].iter().map(ParamSpec::len).sum();
        &self.values[start..start + self.layout[i].len()]
    }

    /// The values of tensor `i`, mutable.
    pub fn slice_mut(&mut self, i: usize) -> &mut [f32] {
        let start: usize = self.layout[..i].iter().map(ParamSpec::len).sum();
        let n = self.layout[i].len();
        &mut self.values[start..start + n]
    }

    /// The tensors on `device`; with `track` they are autodiff leaves that keep their gradients.
    pub fn to_tensors(&self, device: &Device, track: bool) -> Vec<Tensor<2>> {
        let mut start = 0;
        self.layout
            .iter()
            .map(|p| {
                let data = TensorData::new(self.values[start..start + p.len()].to_vec(), p.shape);
                start += p.len();
                let t = Tensor::<2>::from_data(data, device);
                if track { t.require_grad() } else { t }
            })
            .collect()
    }
}

/// A tensor's values as a `Vec<f32>`.
pub fn to_vec<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("float tensor data")
}

/// The gradients of `tensors` (from [`Params::to_tensors`] with `track`) as one flat vector in the
/// layout's order; a tensor the loss does not reach gets zeros.
pub fn flat_grads(
    tensors: &[Tensor<2>],
    layout: &[ParamSpec],
    grads: &burn::tensor::Gradients,
) -> Vec<f32> {
    let mut out = Vec::with_capacity(layout.iter().map(ParamSpec::len).sum());
    for (t, p) in tensors.iter().zip(layout) {
        match t.grad(grads) {
            Some(g) => out.extend(to_vec(g)),
            None => out.extend(std::iter::repeat_n(0.0, p.len())),
        }
    }
    out
}
