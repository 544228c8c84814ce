//! PPO-LSTM's memory: one LSTM layer between the feature extractor and the heads, and the rule
//! that says where its state starts from zero.
//!
//! The paper trains on "sequence chunks of length 8" with the state reset per chunk. Here the
//! actor resets at the same places, so that acting and training run one and the same function:
//! the state is zero before the observation of every step that is a multiple of the sequence
//! length, after every transition that ended a soft horizon, and at the start of each rollout
//! (a new policy acts there). Actor and learner both call [`Memory::resets_at`]; the learner's
//! [`Memory::sequences`] are the runs between resets. Because rollouts end at multiples of
//! `n_steps`, a rollout boundary is a reset, so a checkpoint (written at one) needs no recurrent
//! state and a resumed run acts as the original did. sb3-contrib's `RecurrentPPO` instead
//! carries the state across steps and stores it per step; docs/paper_setup.md section 3.4 says
//! why that scheme and the paper's chunks cannot both hold.
//!
//! The layer is PyTorch's `nn.LSTM` (gates in its order i, f, g, o; two biases; its default
//! initialisation, which sb3-contrib keeps), stored `[in, 4 * hidden]` like the other layers.

use burn::tensor::activation::{sigmoid, tanh};
use burn::tensor::{Device, Tensor};
use lifelong_nn::params::ParamSpec;
use std::ops::Range;

/// The LSTM of a recurrent network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Memory {
    /// Hidden (and cell) units.
    pub hidden: usize,
    /// Steps between the resets that the step count sets (the paper's chunks).
    pub sequence_length: usize,
}

/// The LSTM's state between steps: hidden and cell, each `[batch, hidden]`.
pub type State = (Tensor<2>, Tensor<2>);

impl Memory {
    /// Whether the state is zero before the observation of environment step `step`, which
    /// `after_horizon_end` says followed a transition that ended a soft horizon.
    pub fn resets_at(&self, step: u64, after_horizon_end: bool) -> bool {
        after_horizon_end || step.is_multiple_of(self.sequence_length.max(1) as u64)
    }

    /// The sequences of a rollout's first `n` observations, the first of which is that of step
    /// `first_step`: consecutive index ranges covering `0..n`, a new one at index 0 (a rollout
    /// starts with a new policy) and wherever [`Memory::resets_at`] says. `dones[i]` is 1 where
    /// transition `i` ended a soft horizon; only `dones[..n - 1]` is read.
    pub fn sequences(&self, first_step: u64, n: usize, dones: &[u8]) -> Vec<Range<usize>> {
        let mut out = Vec::new();
        let mut start = 0;
        for i in 1..n {
            let after_end = dones.get(i - 1).is_some_and(|&d| d == 1);
            if self.resets_at(first_step + i as u64, after_end) {
                out.push(start..i);
                start = i;
            }
        }
        if n > 0 {
            out.push(start..n);
        }
        out
    }
}

/// The LSTM's four parameter tensors for `inputs` features: `lstm.weight_ih` `[inputs, 4h]`,
/// `lstm.bias_ih` `[1, 4h]`, `lstm.weight_hh` `[h, 4h]`, `lstm.bias_hh` `[1, 4h]` (weights
/// followed by their biases, as every layer of the layout is).
pub fn layout(out: &mut Vec<ParamSpec>, inputs: usize, hidden: usize) {
    for (name, rows) in [("ih", inputs), ("hh", hidden)] {
        out.push(ParamSpec {
            name: format!("lstm.weight_{name}"),
            shape: [rows, 4 * hidden],
        });
        out.push(ParamSpec {
            name: format!("lstm.bias_{name}"),
            shape: [1, 4 * hidden],
        });
    }
}

/// The LSTM (parameters `p[at..at + 4]`) over `steps` time steps of `batch` sequences whose
/// inputs `x` are laid out time-major (row `t * batch + s` is step `t` of sequence `s`), from
/// `state` (zeros if `None`). Returns every step's hidden output, time-major like `x`, and the
/// state after the last step.
pub fn unroll(
    p: &[Tensor<2>],
    at: usize,
    x: Tensor<2>,
    batch: usize,
    steps: usize,
    state: Option<State>,
    device: &Device,
) -> (Tensor<2>, State) {
    let hidden = p[at + 2].dims()[0];
    // The input's part of every gate at once: one product for all steps.
    let xw = x.matmul(p[at].clone()) + p[at + 1].clone() + p[at + 3].clone();
    let mut state = state;
    let mut outputs = Vec::with_capacity(steps);
    for t in 0..steps {
        let xt = xw.clone().narrow(0, t * batch, batch);
        let gates = match &state {
            // A zero state adds nothing: skip its product.
            None => xt,
            Some((h, _)) => xt + h.clone().matmul(p[at + 2].clone()),
        };
        let mut g = gates.chunk(4, 1).into_iter();
        let (Some(i), Some(f), Some(cell), Some(o)) = (g.next(), g.next(), g.next(), g.next())
        else {
            unreachable!("four gates of {hidden} columns each")
        };
        let (i, f, cell, o) = (sigmoid(i), sigmoid(f), tanh(cell), sigmoid(o));
        let c = match state {
            None => i * cell,
            Some((_, c)) => f * c + i * cell,
        };
        let h = o * tanh(c.clone());
        outputs.push(h.clone());
        state = Some((h, c));
    }
    let state = state.unwrap_or_else(|| {
        (
            Tensor::zeros([batch, hidden], device),
            Tensor::zeros([batch, hidden], device),
        )
    });
    (Tensor::cat(outputs, 0), state)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn memory(sequence_length: usize) -> Memory {
        Memory {
            hidden: 4,
            sequence_length,
        }
    }

    #[test]
    fn sequences_start_at_the_rollout_at_multiples_of_the_length_and_after_horizon_ends() {
        let m = memory(4);
        // A rollout from step 8: resets at 12 and 16 by the count.
        assert_eq!(m.sequences(8, 10, &[0; 10]), vec![0..4, 4..8, 8..10]);
        // From step 6 (not aligned): a rollout starts a sequence anyway, the next at step 8.
        assert_eq!(m.sequences(6, 7, &[0; 7]), vec![0..2, 2..6, 6..7]);
        // A horizon ended by transition 2 (step 10 -> 11): a sequence starts at index 3.
        let mut dones = [0u8; 8];
        dones[2] = 1;
        assert_eq!(m.sequences(8, 8, &dones), vec![0..3, 3..4, 4..8]);
        assert!(m.sequences(0, 0, &[]).is_empty());
        // The actor's rule is the same one.
        assert!(m.resets_at(12, false) && m.resets_at(11, true) && !m.resets_at(11, false));
    }

    /// PyTorch's LSTM equations, one scalar at a time, for sequence `s` of a time-major `x`.
    fn by_hand(
        w: &[Vec<f32>],
        x: &[f32],
        inputs: usize,
        hidden: usize,
        steps: usize,
        batch: usize,
        s: usize,
    ) -> Vec<f32> {
        let sig = |v: f32| 1.0 / (1.0 + (-v).exp());
        let (mut h, mut c) = (vec![0.0f32; hidden], vec![0.0f32; hidden]);
        let mut out = Vec::new();
        for t in 0..steps {
            let row = &x[(t * batch + s) * inputs..(t * batch + s + 1) * inputs];
            let gate = |j: usize| {
                w[1][j]
                    + w[3][j]
                    + (0..inputs)
                        .map(|k| row[k] * w[0][k * 4 * hidden + j])
                        .sum::<f32>()
                    + (0..hidden)
                        .map(|k| h[k] * w[2][k * 4 * hidden + j])
                        .sum::<f32>()
            };
            let g: Vec<f32> = (0..4 * hidden).map(gate).collect();
            for u in 0..hidden {
                let (i, f, cell) = (sig(g[u]), sig(g[hidden + u]), g[2 * hidden + u].tanh());
                c[u] = f * c[u] + i * cell;
            }
            h = (0..hidden)
                .map(|u| sig(g[3 * hidden + u]) * c[u].tanh())
                .collect();
            out.extend(&h);
        }
        out
    }

    #[test]
    fn the_unrolled_layer_computes_pytorchs_lstm_equations() {
        use burn::tensor::TensorData;
        use lifelong_nn::params::to_vec;
        use lifelong_numerics::rng::Xoshiro256PlusPlus;
        let (inputs, hidden, steps, batch) = (3, 2, 4, 2);
        let mut specs = Vec::new();
        layout(&mut specs, inputs, hidden);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let w: Vec<Vec<f32>> = specs
            .iter()
            .map(|p| {
                (0..p.len())
                    .map(|_| rng.uniform(-0.8, 0.8) as f32)
                    .collect()
            })
            .collect();
        let device = Device::flex();
        let p: Vec<Tensor<2>> = w
            .iter()
            .zip(&specs)
            .map(|(v, spec)| Tensor::from_data(TensorData::new(v.clone(), spec.shape), &device))
            .collect();
        let x: Vec<f32> = (0..steps * batch * inputs)
            .map(|_| rng.uniform(-1.0, 1.0) as f32)
            .collect();
        let input = Tensor::from_data(TensorData::new(x.clone(), [steps * batch, inputs]), &device);
        let (out, (h, c)) = unroll(&p, 0, input, batch, steps, None, &device);
        let out = to_vec(out);
        for s in 0..batch {
            let want = by_hand(&w, &x, inputs, hidden, steps, batch, s);
            for t in 0..steps {
                for u in 0..hidden {
                    let got = out[(t * batch + s) * hidden + u];
                    let want = want[t * hidden + u];
                    assert!(
                        (got - want).abs() < 1e-5,
                        "step {t} sequence {s}: {got} vs {want}"
                    );
                }
            }
        }
        // The state it returns is the last step's: carried on for one more step, the output is
        // that of a five-step sequence.
        let last = to_vec(h.clone());
        assert_eq!(last, out[(steps - 1) * batch * hidden..].to_vec());
        assert_eq!(c.dims(), [batch, hidden]);
        let x5: Vec<f32> = x
            .iter()
            .copied()
            .chain((0..batch * inputs).map(|i| i as f32 / 7.0))
            .collect();
        let next = Tensor::from_data(
            TensorData::new(x5[steps * batch * inputs..].to_vec(), [batch, inputs]),
            &device,
        );
        let (step5, _) = unroll(&p, 0, next, batch, 1, Some((h, c)), &device);
        let step5 = to_vec(step5);
        for s in 0..batch {
            let want = by_hand(&w, &x5, inputs, hidden, steps + 1, batch, s);
            for u in 0..hidden {
                assert!((step5[s * hidden + u] - want[steps * hidden + u]).abs() < 1e-5);
            }
        }
    }
}
