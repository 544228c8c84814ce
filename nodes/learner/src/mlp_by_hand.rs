//! SB3's MLP actor-critic (separate 64-64 tanh towers for policy and value, a linear head on
//! each) and PPO's loss on it, differentiated by hand: a CartPole minibatch is about a million
//! multiply-adds, which plain loops do in tens of microseconds, where a framework's graph spends
//! its time on per-operation bookkeeping (docs/speed.md). burn's autodiff stays the reference
//! ([`crate::ppo`] with `gradients: autodiff`); the tests hold the two within 1e-5.
//!
//! The layout is [`NetSpec::layout`]'s for `Body::Mlp` and `Head::ActorCritic`: `pi1`, `pi2`,
//! `vf1`, `vf2`, `action`, `value`, each weight `[in, out]` row-major and its bias.

use crate::nets::{Body, Head, NetSpec};
use crate::ppo::LossGradient;
use lifelong_nn::params::Params;

/// Whether `net` is the MLP actor-critic this module computes.
pub fn applies(net: &NetSpec) -> bool {
    matches!(net.body, Body::Mlp { .. })
        && net.head == Head::ActorCritic
        && net.memory.is_none()
        && net.input_scaling == crate::nets::InputScaling::AsIs
}

/// The hidden width, which [`accumulate`] keeps in registers.
const WIDE: usize = 64;

/// `acc += sum_j scalars[j] * m[j * stride..][..acc.len()]`, each element summed in the order of
/// `j`. For a width of 64 the accumulator stays in registers for the whole sum (a slice in
/// memory would go through a store and a load for every `j`).
#[inline(always)]
fn accumulate(acc: &mut [f32], scalars: &[f32], m: &[f32], stride: usize) {
    let n = acc.len();
    if let Ok(wide) = <&mut [f32; WIDE]>::try_from(&mut *acc) {
        let mut r = *wide;
        for (j, &s) in scalars.iter().enumerate() {
            let row: &[f32; WIDE] = m[j * stride..j * stride + WIDE]
                .try_into()
                .expect("a row of the width");
            for o in 0..WIDE {
                r[o] += s * row[o];
            }
        }
        *wide = r;
        return;
    }
    for (j, &s) in scalars.iter().enumerate() {
        for (a, &v) in acc.iter_mut().zip(&m[j * stride..j * stride + n]) {
            *a += s * v;
        }
    }
}

/// `y = x w + b` for `rows` rows of `x` (`[rows, inputs]`), `w` `[inputs, outputs]`.
#[inline(always)]
fn dense(x: &[f32], w: &[f32], b: &[f32], rows: usize, y: &mut Vec<f32>) {
    let (outputs, inputs) = (b.len(), w.len() / b.len());
    y.clear();
    y.reserve(rows * outputs);
    for i in 0..rows {
        let start = y.len();
        y.extend_from_slice(b);
        accumulate(
            &mut y[start..],
            &x[i * inputs..(i + 1) * inputs],
            w,
            outputs,
        );
    }
}

/// A tower's activations: the input, each hidden layer after tanh, the head's output.
struct Tower {
    h1: Vec<f32>,
    h2: Vec<f32>,
    out: Vec<f32>,
}

/// `e^x` in f32 arithmetic the compiler can vectorise (libm's is a call per value): Cephes'
/// `expf`, `x = n ln 2 + r` with `|r| <= ln 2 / 2`, a degree-5 polynomial for `e^r`, and `2^n`
/// put into the exponent bits. Within 2 ulp of libm on [-87, 88].
#[allow(clippy::excessive_precision)]
#[inline(always)]
fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let n = (x * std::f32::consts::LOG2_E + 0.5).floor();
    // ln 2 split in two so that n * ln 2 is exact enough.
    let r = x - n * 0.693_359_4 + n * 2.121_944_4e-4;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 0.5;
    let e_r = p * r * r + r + 1.0;
    e_r * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// `tanh` vectorisable: Cephes' `tanhf` (an odd polynomial below 0.625, else
/// `1 - 2 / (e^{2|x|} + 1)`), both sides computed and one chosen, so there is no branch.
// Cephes' coefficients as published, though f32 holds fewer digits.
#[allow(clippy::excessive_precision)]
#[inline(always)]
fn tanh(x: f32) -> f32 {
    let z = x * x;
    let small =
        ((((-5.704_988_7e-3 * z + 2.063_908_9e-2) * z - 5.373_971_6e-2) * z + 1.333_144_2e-1) * z
            - 3.333_328_2e-1)
            * z
            * x
            + x;
    let large = (1.0 - 2.0 / (exp(2.0 * x.abs()) + 1.0)).copysign(x);
    if x.abs() < 0.625 { small } else { large }
}

/// The tower whose first layer is tensor `at` of the layout.
#[inline(always)]
fn tower(p: &Params, at: usize, x: &[f32], rows: usize, head: usize) -> Tower {
    let (mut h1, mut h2, mut out) = (Vec::new(), Vec::new(), Vec::new());
    dense(x, p.slice(at), p.slice(at + 1), rows, &mut h1);
    h1.iter_mut().for_each(|v| *v = tanh(*v));
    dense(&h1, p.slice(at + 2), p.slice(at + 3), rows, &mut h2);
    h2.iter_mut().for_each(|v| *v = tanh(*v));
    dense(&h2, p.slice(head), p.slice(head + 1), rows, &mut out);
    Tower { h1, h2, out }
}

/// `pub fn $name(args) -> T` calling `$body(args)` compiled for AVX-512, for AVX2 or for the
/// baseline, whichever this CPU has: every loop of this module is element by element
/// (multiplies and adds kept apart, sums in order), so the vector width changes the speed and
/// not one bit of the result.
macro_rules! per_isa {
    ($(#[$doc:meta])* pub fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $body:ident) => {
        $(#[$doc])*
        pub fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2")]
                unsafe fn avx512($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has the features the function is compiled for.
                    return unsafe { avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: as above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}

per_isa! {
    /// Action logits (`[rows, n_actions]`) and state values (`[rows]`) of `rows` observations.
    pub fn forward(p: &Params, obs: &[f32], rows: usize) -> (Vec<f32>, Vec<f32>) = forward_any
}

#[inline(always)]
fn forward_any(p: &Params, obs: &[f32], rows: usize) -> (Vec<f32>, Vec<f32>) {
    (
        tower(p, 0, obs, rows, 8).out,
        tower(p, 4, obs, rows, 10).out,
    )
}

/// Adds the gradient of a tower whose head's output gradient is `d_out` into `g` (the flat
/// gradient, tensor offsets from `offsets`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn backward(
    p: &Params,
    offsets: &[usize],
    at: usize,
    head: usize,
    x: &[f32],
    t: &Tower,
    d_out: &[f32],
    rows: usize,
    g: &mut [f32],
) {
    // Through the head, then each tanh layer: d_pre = d_h * (1 - h^2).
    let d_h2 = linear_backward(p, offsets, head, &t.h2, d_out, rows, g, true);
    let d_pre2: Vec<f32> = d_h2
        .iter()
        .zip(&t.h2)
        .map(|(d, h)| d * (1.0 - h * h))
        .collect();
    let d_h1 = linear_backward(p, offsets, at + 2, &t.h1, &d_pre2, rows, g, true);
    let d_pre1: Vec<f32> = d_h1
        .iter()
        .zip(&t.h1)
        .map(|(d, h)| d * (1.0 - h * h))
        .collect();
    linear_backward(p, offsets, at, x, &d_pre1, rows, g, false);
}

/// For `y = x w + b` (tensors `at`, `at + 1`): adds `x^T dy` and the column sums of `dy` into
/// `g`, and returns `dy w^T` when `input_gradient` (empty otherwise). Every inner loop runs
/// along a contiguous row (`w^T` is made once), so each is a vectorised multiply-add.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn linear_backward(
    p: &Params,
    offsets: &[usize],
    at: usize,
    x: &[f32],
    dy: &[f32],
    rows: usize,
    g: &mut [f32],
    input_gradient: bool,
) -> Vec<f32> {
    let w = p.slice(at);
    let [inputs, outputs] = p.layout[at].shape;
    let (gw, rest) = g[offsets[at]..].split_at_mut(w.len());
    let gb = &mut rest[..outputs];
    for i in 0..rows {
        for (b, d) in gb.iter_mut().zip(&dy[i * outputs..(i + 1) * outputs]) {
            *b += d;
        }
    }
    // Row k of the weight gradient sums x[i][k] dy[i] over the rows in order.
    let mut column = vec![0.0f32; rows];
    for k in 0..inputs {
        for (c, i) in column.iter_mut().zip(0..rows) {
            *c = x[i * inputs + k];
        }
        accumulate(
            &mut gw[k * outputs..(k + 1) * outputs],
            &column,
            dy,
            outputs,
        );
    }
    if !input_gradient {
        return Vec::new();
    }
    let mut wt = vec![0.0f32; w.len()];
    for k in 0..inputs {
        for o in 0..outputs {
            wt[o * inputs + k] = w[k * outputs + o];
        }
    }
    let mut dx = vec![0.0f32; rows * inputs];
    for i in 0..rows {
        accumulate(
            &mut dx[i * inputs..(i + 1) * inputs],
            &dy[i * outputs..(i + 1) * outputs],
            &wt,
            inputs,
        );
    }
    dx
}

/// One minibatch of PPO on the MLP actor-critic.
pub struct Minibatch<'a> {
    /// Observations, `[rows, obs_len]`.
    pub obs: &'a [f32],
    /// Actions taken.
    pub actions: &'a [i64],
    /// Log-probabilities of the actions when they were collected.
    pub old_log_prob: &'a [f32],
    /// Advantages (normalised as the caller wants them).
    pub advantages: &'a [f32],
    /// Returns.
    pub returns: &'a [f32],
}

per_isa! {
    /// SB3's PPO loss (as [`crate::ppo::loss`] writes it) and its gradient with respect to
    /// every parameter.
    pub fn loss_and_gradient(
        net: &NetSpec,
        p: &Params,
        m: &Minibatch<'_>,
        clip_range: f64,
        ent_coef: f64,
        vf_coef: f64,
    ) -> LossGradient = gradient_any
}

#[inline(always)]
fn gradient_any(
    net: &NetSpec,
    p: &Params,
    m: &Minibatch<'_>,
    clip_range: f64,
    ent_coef: f64,
    vf_coef: f64,
) -> LossGradient {
    let rows = m.actions.len();
    let a = net.n_actions;
    let pi = tower(p, 0, m.obs, rows, 8);
    let vf = tower(p, 4, m.obs, rows, 10);
    let n = rows as f32;
    let (lo, hi) = ((1.0 - clip_range) as f32, (1.0 + clip_range) as f32);
    let mut d_logits = vec![0.0f32; rows * a];
    let mut d_values = vec![0.0f32; rows];
    let (mut policy, mut value, mut entropy) = (0.0f64, 0.0f64, 0.0f64);
    let mut log_prob = Vec::with_capacity(rows);
    let mut log_p = vec![0.0f32; a];
    for i in 0..rows {
        let z = &pi.out[i * a..(i + 1) * a];
        let max = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let sum: f32 = z.iter().map(|v| (v - max).exp()).sum();
        let log_sum = max + sum.ln();
        for (l, v) in log_p.iter_mut().zip(z) {
            *l = v - log_sum;
        }
        let act = m.actions[i] as usize;
        let lp = log_p[act];
        log_prob.push(lp);
        let h: f32 = -log_p.iter().map(|l| l.exp() * l).sum::<f32>();
        entropy += h as f64;
        let ratio = (lp - m.old_log_prob[i]).exp();
        let adv = m.advantages[i];
        let (surrogate, clipped) = (adv * ratio, adv * ratio.clamp(lo, hi));
        policy -= surrogate.min(clipped) as f64;
        // The minimum's gradient flows through the unclipped term when it is the smaller (or
        // the two are equal, which inside the clip range they are), else through the clipped
        // one, which is flat outside the range.
        let d_lp = if surrogate <= clipped || (lo..=hi).contains(&ratio) {
            -adv * ratio / n
        } else {
            0.0
        };
        let d = &mut d_logits[i * a..(i + 1) * a];
        for (j, dj) in d.iter_mut().enumerate() {
            let pj = log_p[j].exp();
            // d lp / dz_j = [j = act] - p_j; d H / dz_j = -p_j (log p_j + H).
            let from_policy = d_lp * (if j == act { 1.0 } else { 0.0 } - pj);
            let from_entropy = ent_coef as f32 / n * pj * (log_p[j] + h);
            *dj = from_policy + from_entropy;
        }
        let err = vf.out[i] - m.returns[i];
        value += (err * err) as f64;
        d_values[i] = vf_coef as f32 * 2.0 * err / n;
    }
    let mut offsets = Vec::with_capacity(p.layout.len());
    let mut total = 0;
    for spec in &p.layout {
        offsets.push(total);
        total += spec.len();
    }
    let mut grad = vec![0.0f32; total];
    backward(p, &offsets, 0, 8, m.obs, &pi, &d_logits, rows, &mut grad);
    backward(p, &offsets, 4, 10, m.obs, &vf, &d_values, rows, &mut grad);
    LossGradient {
        grad,
        policy: policy / rows as f64,
        value: value / rows as f64,
        entropy: entropy / rows as f64,
        log_prob,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::InputScaling;
    use crate::ppo::loss;
    use burn::tensor::{Device, Int, Tensor, TensorData};
    use lifelong_nn::params::{flat_grads, to_vec};
    use lifelong_numerics::rng::Xoshiro256PlusPlus;

    fn mlp(n_actions: usize) -> NetSpec {
        NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::ActorCritic,
            n_actions,
            input_scaling: InputScaling::AsIs,
            memory: None,
        }
    }

    #[test]
    fn the_vectorisable_exp_and_tanh_are_libms_within_float_precision() {
        let mut x = -20.0f32;
        while x < 20.0 {
            let (e, t) = (exp(x), tanh(x));
            assert!(
                (e - x.exp()).abs() <= 3e-7 * x.exp(),
                "exp({x}): {e} vs {}",
                x.exp()
            );
            assert!(
                (t - x.tanh()).abs() <= 3e-7,
                "tanh({x}): {t} vs {}",
                x.tanh()
            );
            x += 0.001_37;
        }
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(40.0), 1.0);
        assert_eq!(tanh(-40.0), -1.0);
        assert!(exp(-100.0) >= 0.0 && exp(100.0).is_finite());
    }

    #[test]
    fn the_gradient_by_hand_is_burns_autodiff_gradient() {
        for (n_actions, seed) in [(2, 1), (3, 2), (2, 3)] {
            let net = mlp(n_actions);
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            let mut params = net.init(&mut rng);
            // Livelier heads and biases than SB3's start, so every term matters.
            for v in params.values.iter_mut() {
                *v += rng.uniform(-0.3, 0.3) as f32;
            }
            let rows = 64;
            let obs: Vec<f32> = (0..rows * 4)
                .map(|_| rng.uniform(-2.0, 2.0) as f32)
                .collect();
            let actions: Vec<i64> = (0..rows)
                .map(|_| rng.below(n_actions as u64) as i64)
                .collect();
            // Old log-probabilities around the current ones, so ratios fall both inside and
            // outside the clip range.
            let (logits, _) = forward(&params, &obs, rows);
            let old: Vec<f32> = (0..rows)
                .map(|i| {
                    let z = &logits[i * n_actions..(i + 1) * n_actions];
                    lifelong_nn::math::log_softmax_at(z, actions[i] as usize)
                        + rng.uniform(-0.5, 0.5) as f32
                })
                .collect();
            let adv: Vec<f32> = (0..rows).map(|_| rng.uniform(-2.0, 2.0) as f32).collect();
            let ret: Vec<f32> = (0..rows).map(|_| rng.uniform(-1.0, 3.0) as f32).collect();
            let (clip, ent, vf) = (0.2, 0.01, 0.5);
            let hand = loss_and_gradient(
                &net,
                &params,
                &Minibatch {
                    obs: &obs,
                    actions: &actions,
                    old_log_prob: &old,
                    advantages: &adv,
                    returns: &ret,
                },
                clip,
                ent,
                vf,
            );
            let d = Device::flex().autodiff();
            let p = params.to_tensors(&d, true);
            let out = net.forward(&p, &obs, &d);
            let t = |v: &[f32]| Tensor::<1>::from_data(TensorData::new(v.to_vec(), [rows]), &d);
            let l = loss(
                out.actions,
                out.value.unwrap(),
                Tensor::<1, Int>::from_data(TensorData::new(actions.clone(), [rows]), &d),
                t(&old),
                t(&adv),
                t(&ret),
                clip,
                ent,
                vf,
            );
            let scalar = |x: Tensor<1>| to_vec(x.detach())[0] as f64;
            let (policy, value, entropy) = (
                scalar(l.policy.clone()),
                scalar(l.value.clone()),
                scalar(l.entropy.clone()),
            );
            let burn_lp = to_vec(l.log_prob.clone().detach());
            let grads = l.total.backward();
            let reference = flat_grads(&p, &params.layout, &grads);
            assert!(
                (hand.policy - policy).abs() < 1e-5,
                "{} vs {policy}",
                hand.policy
            );
            assert!((hand.value - value).abs() < 1e-5 * value.max(1.0));
            assert!((hand.entropy - entropy).abs() < 1e-5);
            for (x, y) in hand.log_prob.iter().zip(&burn_lp) {
                assert!((x - y).abs() < 1e-5);
            }
            // Every parameter's gradient within 1e-5 of burn's, relative to the largest
            // gradient of its tensor (a gradient near zero has no relative error to speak of).
            let mut start = 0;
            for spec in &params.layout {
                let (h, r) = (
                    &hand.grad[start..start + spec.len()],
                    &reference[start..start + spec.len()],
                );
                let scale = r.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-6);
                for (k, (x, y)) in h.iter().zip(r).enumerate() {
                    assert!(
                        (x - y).abs() <= 1e-5 * scale,
                        "{} [{k}]: by hand {x}, autodiff {y} (scale {scale})",
                        spec.name
                    );
                }
                start += spec.len();
            }
            // The forward pass is burn's too.
            let infer = Device::flex();
            let out = net.forward(&params.to_tensors(&infer, false), &obs, &infer);
            let (logits, values) = forward(&params, &obs, rows);
            for (x, y) in logits.iter().zip(to_vec(out.actions)) {
                assert!((x - y).abs() < 1e-5);
            }
            for (x, y) in values.iter().zip(to_vec(out.value.unwrap())) {
                assert!((x - y).abs() < 1e-5);
            }
        }
    }
}
