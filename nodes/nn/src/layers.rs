//! The layers the networks are made of, as functions of a parameter list ([`crate::params`]).
//!
//! Weights are stored `[in, out]` (a layer is `x.matmul(w) + b`). The JellyBean convolutions,
//! Conv(3->32, k3, s2) ReLU and Conv(32->64, k3, s2) ReLU, run as im2col, one matmul per layer
//! (docs/dependencies.md section 4: about 3x faster than burn's `Conv2d` at these sizes, and it
//! never enters rayon). Kernels are ordered (kh, kw, channel) and the flatten (position, channel),
//! where PyTorch uses (channel, kh, kw) and (channel, position): fixed permutations of the
//! weights' rows, so the function class and the initial distribution are PyTorch's.

use crate::params::ParamSpec;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};

/// Output channels of the first convolution.
pub const CONV1: usize = 32;
/// Output channels of the second convolution.
pub const CONV2: usize = 64;

/// The side of a 3x3, stride-2 convolution's output on a `side x side` input.
pub fn conv_out(side: usize) -> usize {
    (side - 3) / 2 + 1
}

fn spec(name: &str, rows: usize, cols: usize) -> ParamSpec {
    ParamSpec {
        name: name.to_string(),
        shape: [rows, cols],
    }
}

/// A linear layer `name` of `inputs -> outputs`: weight `[in, out]` and bias `[1, out]`.
pub fn linear(out: &mut Vec<ParamSpec>, name: &str, inputs: usize, outputs: usize) {
    out.push(spec(&format!("{name}.weight"), inputs, outputs));
    out.push(spec(&format!("{name}.bias"), 1, outputs));
}

/// The two convolutions of the JellyBean CNN (`conv1`, `conv2`, four tensors) for `side x side x
/// 3` images. Returns the length of their flattened output (256 for side 11).
pub fn conv_layout(out: &mut Vec<ParamSpec>, side: usize) -> usize {
    let s2 = conv_out(conv_out(side));
    linear(out, "conv1", 3 * 9, CONV1);
    linear(out, "conv2", CONV1 * 9, CONV2);
    CONV2 * s2 * s2
}

/// The two convolutions (parameters `p[0..4]`, as [`conv_layout`] lays them out) with ReLU on a
/// batch of images, flattened: `[batch, 256]` for side 11.
///
/// Layer 1 runs on the patches of [`window_patches`]: for each of layer 2's windows, the nine
/// layer-1 positions it reads, in its (kh, kw) order. Layer 1's output is then layer 2's im2col
/// as it stands, a reshape away, with no slices or concatenation in the autodiff graph (whose
/// backward passes would allocate, zero and add a full-size gradient per window). Positions
/// shared by two windows are computed twice: 36 rows per image where 25 are distinct for side
/// 11, cheaper than the copies they replace.
pub fn conv_stack(p: &[Tensor<2>], obs: &[f32], side: usize, device: &Device) -> Tensor<2> {
    conv_stack_layers(p, obs, side, device).1
}

/// [`conv_stack`] with layer 1's activations too: `([batch * s2 * s2 * 9, 32], [batch, 256])`
/// for side 11 (layer 1's rows are its positions as layer 2's windows read them, shared
/// positions twice), for diagnostics of the hidden units.
pub fn conv_stack_layers(
    p: &[Tensor<2>],
    obs: &[f32],
    side: usize,
    device: &Device,
) -> (Tensor<2>, Tensor<2>) {
    let b = obs.len() / (side * side * 3);
    let s2 = conv_out(conv_out(side));
    let x: Tensor<2> = Tensor::from_data(
        TensorData::new(window_patches(obs, side), [b * s2 * s2 * 9, 27]),
        device,
    );
    let h1 = relu(dense(x, p, 0));
    let h = h1.clone().reshape([b * s2 * s2, 9 * CONV1]);
    (h1, relu(dense(h, p, 2)).reshape([b, s2 * s2 * CONV2]))
}

/// Layer 1's im2col for [`conv_stack`], from the observations themselves (which need no
/// gradient): for each image, each of layer 2's output positions (oh, ow) on its `s2 x s2` grid,
/// each (kh, kw) of its 3x3 window, the 3x3x3 image patch under layer-1 position
/// (2 oh + kh, 2 ow + kw), in (kh', kw', channel) order. Returns `[batch * s2 * s2 * 9, 27]`
/// values, row-major.
pub fn window_patches(obs: &[f32], side: usize) -> Vec<f32> {
    let s2 = conv_out(conv_out(side));
    let len = side * side * 3;
    let batch = obs.len() / len;
    let mut out = Vec::with_capacity(batch * s2 * s2 * 9 * 27);
    for image in obs.chunks_exact(len) {
        for oh in 0..s2 {
            for ow in 0..s2 {
                for kh in 0..3 {
                    for kw in 0..3 {
                        // Layer-1 position (h1, w1) reads image rows 2 h1 .. 2 h1 + 3.
                        let (h1, w1) = (2 * oh + kh, 2 * ow + kw);
                        for r in 0..3 {
                            // (kw', channel) is contiguous in a channel-last image row.
                            let at = ((2 * h1 + r) * side + 2 * w1) * 3;
                            out.extend_from_slice(&image[at..at + 9]);
                        }
                    }
                }
            }
        }
    }
    out
}

/// Linear layer `i` of a parameter list: `x p[i] + p[i + 1]`.
pub fn dense(x: Tensor<2>, p: &[Tensor<2>], i: usize) -> Tensor<2> {
    x.matmul(p[i].clone()) + p[i + 1].clone()
}

/// A batch of observations as a tensor.
pub fn batch(obs: Vec<f32>, obs_len: usize, device: &Device) -> Tensor<2> {
    let n = obs.len() / obs_len;
    Tensor::from_data(TensorData::new(obs, [n, obs_len]), device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Params, to_vec};
    use lifelong_numerics::rng::Xoshiro256PlusPlus;

    /// A direct convolution, written out, to check the im2col path against.
    fn conv_direct(
        x: &[f32],
        side: usize,
        cin: usize,
        w: &[f32],
        b: &[f32],
        cout: usize,
    ) -> Vec<f32> {
        let s = conv_out(side);
        let mut y = vec![0.0f32; s * s * cout];
        for oh in 0..s {
            for ow in 0..s {
                for o in 0..cout {
                    let mut acc = b[o];
                    for c in 0..cin {
                        for kh in 0..3 {
                            for kw in 0..3 {
                                let xi = ((2 * oh + kh) * side + 2 * ow + kw) * cin + c;
                                let wi = ((kh * 3 + kw) * cin + c) * cout + o;
                                acc += x[xi] * w[wi];
                            }
                        }
                    }
                    y[(oh * s + ow) * cout + o] = acc.max(0.0);
                }
            }
        }
        y
    }

    fn random(n: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<f32> {
        (0..n).map(|_| rng.uniform(-0.5, 0.5) as f32).collect()
    }

    #[test]
    fn im2col_convolutions_equal_direct_ones() {
        let mut layout = Vec::new();
        let flat = conv_layout(&mut layout, 11);
        assert_eq!(flat, 256);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let n: usize = layout.iter().map(ParamSpec::len).sum();
        // Non-zero biases so their placement is checked too.
        let params = Params {
            layout,
            values: random(n, &mut rng),
        };
        // Two images, so the batch's row order is checked as well as one image's.
        let x: Vec<f32> = (0..2 * 363).map(|_| rng.below(2) as f32).collect();

        let device = Device::flex();
        let got = to_vec(conv_stack(
            &params.to_tensors(&device, false),
            &x,
            11,
            &device,
        ));
        assert_eq!(got.len(), 2 * 256);
        for (image, got) in x.chunks(363).zip(got.chunks(256)) {
            let h1 = conv_direct(image, 11, 3, params.slice(0), params.slice(1), CONV1);
            let h2 = conv_direct(&h1, 5, CONV1, params.slice(2), params.slice(3), CONV2);
            for (g, w) in got.iter().zip(&h2) {
                assert!((g - w).abs() < 1e-4, "{g} vs {w}");
            }
        }
    }

    #[test]
    fn a_linear_layer_is_x_w_plus_b() {
        let mut layout = Vec::new();
        linear(&mut layout, "fc", 2, 3);
        assert_eq!(layout[0].shape, [2, 3]);
        assert_eq!(layout[1].shape, [1, 3]);
        let params = Params {
            layout,
            values: vec![1., 2., 3., 4., 5., 6., 0.5, -0.5, 0.],
        };
        let device = Device::flex();
        let x = batch(vec![1., 0., 2., -1.], 2, &device);
        let y = to_vec(dense(x, &params.to_tensors(&device, false), 0));
        // [1, 0]: row 0 of w plus b; [2, -1]: 2 row 0 - row 1 plus b.
        assert_eq!(y, vec![1.5, 1.5, 3.0, -1.5, -1.5, 0.0]);
    }
}
