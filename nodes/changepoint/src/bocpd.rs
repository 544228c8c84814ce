//! Bayesian online changepoint detection (Adams & MacKay, 2007) with a Gaussian of unknown
//! mean and variance (Normal-Gamma conjugate prior, Student-t predictive) and a constant hazard.
//!
//! The detector keeps the posterior over the current run length (samples since the last change),
//! truncated at `max_run`. A change is declared when the posterior mass on runs of at most
//! `short_run` samples passes `threshold`: the data have become more probable under a segment
//! that began a few samples ago than under the long one before it. The prior comes from the first
//! `warmup` samples (their mean; twice their variance as predictive scale), so the detector needs
//! no units; after a detection it starts afresh, like [`crate::PageHinkley`].
//!
//! BOCPD looks for a new regime, so a lasting level shift (a colour histogram after a swap, the
//! reward per item colour after an inversion) is its case; a one-rollout spike that the models
//! learn away at once (the ICM's forward error after a swap back) can read as an outlier under
//! the Student-t's heavy tails. Page-Hinkley, the default, accumulates such spikes.

use crate::detector::Detection;
use lifelong_numerics::special::ln_gamma;

/// Settings of a [`Bocpd`] detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BocpdConfig {
    /// Prior probability of a change at each sample. Default 1/250.
    pub hazard: f64,
    /// Posterior mass on short runs at which a change is declared. Default 0.8 (on a stationary
    /// Gaussian stream about one false alarm per 8,000 samples; a 3 sd shift is found in about
    /// 2 samples, and missed in about 1-2% of streams).
    pub threshold: f64,
    /// Runs this short or shorter count as "just changed". Default 10: evidence for a change
    /// has ten samples to pass the threshold before the new regime counts as old.
    pub short_run: usize,
    /// Samples that set the prior after a (re)start. Default 5.
    pub warmup: usize,
    /// Longest run length tracked. Default 500.
    pub max_run: usize,
    /// Smallest standard deviation of the prior. Default 1e-3 (in stream units).
    pub min_std: f64,
    /// Declare only rises. Default false.
    pub rises_only: bool,
}

impl Default for BocpdConfig {
    fn default() -> Self {
        BocpdConfig {
            hazard: 1.0 / 250.0,
            threshold: 0.8,
            short_run: 10,
            warmup: 5,
            max_run: 500,
            min_std: 1e-3,
            rises_only: false,
        }
    }
}

/// Normal-Gamma posterior over (mean, precision).
#[derive(Debug, Clone, Copy, PartialEq)]
struct NormalGamma {
    mu: f64,
    kappa: f64,
    alpha: f64,
    beta: f64,
}

impl NormalGamma {
    /// Log density of the Student-t predictive at `x`.
    fn log_predictive(&self, x: f64) -> f64 {
        let nu = 2.0 * self.alpha;
        let scale2 = self.beta * (self.kappa + 1.0) / (self.alpha * self.kappa);
        let z2 = (x - self.mu).powi(2) / scale2;
        ln_gamma((nu + 1.0) / 2.0)
            - ln_gamma(nu / 2.0)
            - 0.5 * (nu * std::f64::consts::PI * scale2).ln()
            - (nu + 1.0) / 2.0 * (1.0 + z2 / nu).ln()
    }

    fn updated(&self, x: f64) -> Self {
        NormalGamma {
            mu: (self.kappa * self.mu + x) / (self.kappa + 1.0),
            kappa: self.kappa + 1.0,
            alpha: self.alpha + 0.5,
            beta: self.beta + self.kappa * (x - self.mu).powi(2) / (2.0 * (self.kappa + 1.0)),
        }
    }
}

fn log_sum_exp(v: &[f64]) -> f64 {
    let m = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

/// A Bayesian online changepoint detector over one stream.
#[derive(Debug, Clone)]
pub struct Bocpd {
    config: BocpdConfig,
    warm: Vec<f64>,
    prior: Option<NormalGamma>,
    /// log P(run length = i | data), i = 0..
    log_runs: Vec<f64>,
    /// Posterior of the segment of each run length.
    stats: Vec<NormalGamma>,
    seen: usize,
}

impl Bocpd {
    /// A detector with `config`.
    pub fn new(config: BocpdConfig) -> Self {
        Bocpd {
            config,
            warm: Vec::new(),
            prior: None,
            log_runs: Vec::new(),
            stats: Vec::new(),
            seen: 0,
        }
    }

    /// Starts afresh.
    pub fn reset(&mut self) {
        *self = Bocpd::new(self.config);
    }

    /// Its settings, to change from the next sample on (the live ROS parameters).
    pub fn config_mut(&mut self) -> &mut BocpdConfig {
        &mut self.config
    }

    /// The posterior mass on runs of at most `short_run` samples that began after the (re)start
    /// (the run that began with it, `seen` samples long, is no change).
    fn short_mass(&self) -> f64 {
        self.log_runs
            .iter()
            .take((self.config.short_run + 1).min(self.seen))
            .map(|l| l.exp())
            .sum()
    }

    /// Feeds one sample; non-finite samples are ignored.
    pub fn update(&mut self, x: f64) -> Detection {
        let threshold = self.config.threshold;
        let quiet = |score| Detection {
            score,
            threshold,
            detected: false,
        };
        if !x.is_finite() {
            return quiet(self.short_mass());
        }
        let Some(prior) = self.prior else {
            self.warm.push(x);
            if self.warm.len() >= self.config.warmup.max(1) {
                let n = self.warm.len() as f64;
                let mean = self.warm.iter().sum::<f64>() / n;
                let var =
                    self.warm.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
                let prior = NormalGamma {
                    mu: mean,
                    kappa: 1.0,
                    alpha: 1.0,
                    beta: var.max(self.config.min_std.powi(2)),
                };
                self.prior = Some(prior);
                self.log_runs = vec![0.0];
                self.stats = vec![prior];
            }
            return quiet(0.0);
        };
        let h = self.config.hazard;
        let joint: Vec<f64> = self
            .log_runs
            .iter()
            .zip(&self.stats)
            .map(|(lr, s)| lr + s.log_predictive(x))
            .collect();
        let mut next = Vec::with_capacity(joint.len() + 1);
        next.push(log_sum_exp(&joint) + h.ln());
        next.extend(joint.iter().map(|j| j + (1.0 - h).ln()));
        let mut stats = Vec::with_capacity(self.stats.len() + 1);
        stats.push(prior);
        stats.extend(self.stats.iter().map(|s| s.updated(x)));
        next.truncate(self.config.max_run);
        stats.truncate(self.config.max_run);
        let z = log_sum_exp(&next);
        next.iter_mut().for_each(|l| *l -= z);
        // The regime before: the most probable long run, as it was before this sample.
        let before = self
            .log_runs
            .iter()
            .enumerate()
            .skip(self.config.short_run)
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| self.stats[i].mu);
        self.log_runs = next;
        self.stats = stats;
        self.seen += 1;
        let score = self.short_mass();
        let rise_ok = !self.config.rises_only || before.is_none_or(|mu| x > mu);
        if score > threshold && rise_ok {
            self.reset();
            self.update(x);
            return Detection {
                score,
                threshold,
                detected: true,
            };
        }
        quiet(score)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_numerics::rng::Xoshiro256PlusPlus;

    #[test]
    fn student_t_with_two_degrees_of_freedom_by_hand() {
        // alpha 1, kappa 1, beta 0.5: nu 2, scale^2 = 0.5 * 2 / 1 = 1; t_2 density at 0 is
        // Gamma(1.5) / (Gamma(1) sqrt(2 pi)) = 1 / (2 sqrt 2).
        let ng = NormalGamma {
            mu: 0.0,
            kappa: 1.0,
            alpha: 1.0,
            beta: 0.5,
        };
        let want = (1.0 / (2.0 * 2f64.sqrt())).ln();
        assert!((ng.log_predictive(0.0) - want).abs() < 1e-12);
    }

    fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
        let u1 = rng.next_f64().max(1e-300);
        let u2 = rng.next_f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    #[test]
    fn mean_shifts_of_three_sd_are_found_within_a_few_samples() {
        for shift in [3.0, -3.0] {
            let (mut delays, mut false_alarms, mut missed) = (Vec::new(), 0, 0);
            for seed in 0..200 {
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
                let mut d = Bocpd::new(BocpdConfig::default());
                let mut found = None;
                for t in 0..300u32 {
                    let x = 5.0 + 2.0 * normal(&mut rng) + if t >= 200 { 2.0 * shift } else { 0.0 };
                    if d.update(x).detected {
                        if t < 200 {
                            false_alarms += 1;
                        } else if found.is_none() {
                            found = Some(t - 200);
                        }
                    }
                }
                match found {
                    Some(t) => delays.push(t),
                    None => missed += 1,
                }
            }
            let mean = delays.iter().sum::<u32>() as f64 / delays.len().max(1) as f64;
            assert!(missed <= 6, "shift {shift}: missed {missed} of 200");
            assert!(mean <= 4.0, "shift {shift}: mean delay {mean}");
            // 200 streams x 200 stationary samples.
            assert!(
                false_alarms <= 10,
                "shift {shift}: {false_alarms} false alarms in 40,000 samples"
            );
        }
    }

    #[test]
    fn rises_only_ignores_a_fall() {
        let config = BocpdConfig {
            rises_only: true,
            ..BocpdConfig::default()
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let mut d = Bocpd::new(config);
        for t in 0..200 {
            let x = if t < 100 { 10.0 } else { 0.0 } + normal(&mut rng);
            assert!(!d.update(x).detected, "t {t}");
        }
    }
}
