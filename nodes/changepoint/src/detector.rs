//! Online changepoint detection: a two-sided Page-Hinkley test on standardised samples.
//!
//! Each sample is standardised by the mean and standard deviation of the samples seen since the
//! last detection (Welford's running moments, with a floor on the deviation so a stream that is
//! exactly constant, such as a motion-model error of 0 in a stationary world, still has a
//! scale). The test accumulates `z - delta` (for rises) and `-z - delta` (for falls) and declares
//! a change when either sum climbs `threshold` above its running minimum (Page 1954, Hinkley
//! 1971). After a detection the statistics start afresh, so the next change is measured against
//! the new regime (in rise-only mode, for prediction errors, without the spike that set it off).

/// Settings of a [`PageHinkley`] detector. Units are standard deviations of the stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PageHinkleyConfig {
    /// Drift allowed per sample before it counts as change. Default 0.5.
    pub delta: f64,
    /// Score at which a change is declared. Default 10: a shift of 3 sd is found in 4 samples,
    /// and a stationary Gaussian stream raises a false alarm about once per 10^4 samples or less.
    pub threshold: f64,
    /// Samples after a (re)start before any detection, to estimate the regime. Default 5.
    pub warmup: u32,
    /// Smallest standard deviation used for standardising. Default 1e-3 (in stream units).
    pub min_std: f64,
    /// Declare only rises (prediction errors, where a fall is a model learning, not a shift).
    /// Default false: both directions.
    pub rises_only: bool,
}

impl Default for PageHinkleyConfig {
    fn default() -> Self {
        PageHinkleyConfig {
            delta: 0.5,
            threshold: 10.0,
            warmup: 5,
            min_std: 1e-3,
            rises_only: false,
        }
    }
}

/// What one sample did to the detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// The larger of the two cumulative scores after this sample.
    pub score: f64,
    /// The threshold it is compared against.
    pub threshold: f64,
    /// Whether a change was declared at this sample.
    pub detected: bool,
}

/// A two-sided Page-Hinkley detector over one stream.
#[derive(Debug, Clone)]
pub struct PageHinkley {
    config: PageHinkleyConfig,
    n: u32,
    mean: f64,
    m2: f64,
    up: f64,
    up_min: f64,
    down: f64,
    down_min: f64,
}

impl PageHinkley {
    /// A detector with `config`.
    pub fn new(config: PageHinkleyConfig) -> Self {
        PageHinkley {
            config,
            n: 0,
            mean: 0.0,
            m2: 0.0,
            up: 0.0,
            up_min: 0.0,
            down: 0.0,
            down_min: 0.0,
        }
    }

    /// Starts afresh (after a detection, or when told the world changed).
    pub fn reset(&mut self) {
        *self = PageHinkley::new(self.config);
    }

    /// Feeds one sample; non-finite samples are ignored (reported as no detection).
    pub fn update(&mut self, x: f64) -> Detection {
        let threshold = self.config.threshold;
        if !x.is_finite() {
            return Detection {
                score: self.score(),
                threshold,
                detected: false,
            };
        }
        if self.n >= self.config.warmup {
            let std = (self.m2 / (self.n as f64 - 1.0).max(1.0))
                .sqrt()
                .max(self.config.min_std);
            let z = (x - self.mean) / std;
            self.up += z - self.config.delta;
            self.up_min = self.up_min.min(self.up);
            self.down += -z - self.config.delta;
            self.down_min = self.down_min.min(self.down);
            let score = self.score();
            if score > threshold {
                self.reset();
                // On a level stream the sample that revealed the change is the first of the new
                // regime. A prediction error's spike is not: it is a model meeting a world it
                // has not learned, and falls as the model learns it; counted in, one spike of
                // 1000 against errors near 1 would set the deviation for the whole next regime
                // and hide the next shift (measured: a swap back with the error 1 -> 19 went
                // unseen).
                if !self.config.rises_only {
                    self.learn(x);
                }
                return Detection {
                    score,
                    threshold,
                    detected: true,
                };
            }
        }
        self.learn(x);
        Detection {
            score: self.score(),
            threshold,
            detected: false,
        }
    }

    fn learn(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    fn score(&self) -> f64 {
        let up = self.up - self.up_min;
        if self.config.rises_only {
            up
        } else {
            up.max(self.down - self.down_min)
        }
    }
}

/// One of the detectors, as a config chooses.
#[derive(Debug, Clone)]
pub enum Detector {
    /// Page-Hinkley.
    PageHinkley(PageHinkley),
    /// Bayesian online changepoint detection.
    Bocpd(crate::bocpd::Bocpd),
}

impl Detector {
    /// The configured detector, at the config's threshold and drift or hazard (the rest at the
    /// detector's defaults); `rises_only` for prediction-error streams.
    pub fn new(config: &lifelong_config::ChangepointConfig, rises_only: bool) -> Self {
        use lifelong_config::DetectorKind;
        let threshold = config.threshold();
        match config.detector {
            DetectorKind::PageHinkley => {
                Detector::PageHinkley(PageHinkley::new(PageHinkleyConfig {
                    threshold,
                    delta: config.drift,
                    rises_only,
                    ..PageHinkleyConfig::default()
                }))
            }
            DetectorKind::Bocpd => {
                Detector::Bocpd(crate::bocpd::Bocpd::new(crate::bocpd::BocpdConfig {
                    threshold,
                    hazard: config.hazard,
                    rises_only,
                    ..crate::bocpd::BocpdConfig::default()
                }))
            }
        }
    }

    /// Changes a live setting (`changepoint.threshold`, `.drift` or `.hazard`, see
    /// `lifelong_config::live`) from the next sample on; what the detector has learned of the
    /// stream stays. Says why not for a setting this detector does not have.
    pub fn retune(&mut self, name: &str, value: f64) -> Result<(), String> {
        use lifelong_config::live::{DRIFT, HAZARD, THRESHOLD};
        match (self, name) {
            (Detector::PageHinkley(d), THRESHOLD) => d.config.threshold = value,
            (Detector::PageHinkley(d), DRIFT) => d.config.delta = value,
            (Detector::Bocpd(d), THRESHOLD) => d.config_mut().threshold = value,
            (Detector::Bocpd(d), HAZARD) => d.config_mut().hazard = value,
            (d, _) => {
                return Err(format!(
                    "{name}: not a setting of the {} detector",
                    d.name()
                ));
            }
        }
        Ok(())
    }

    /// Its name in `changepoints.csv` and on the Changepoint topic.
    pub fn name(&self) -> &'static str {
        match self {
            Detector::PageHinkley(_) => "page_hinkley",
            Detector::Bocpd(_) => "bocpd",
        }
    }

    /// Feeds one sample.
    pub fn update(&mut self, x: f64) -> Detection {
        match self {
            Detector::PageHinkley(d) => d.update(x),
            Detector::Bocpd(d) => d.update(x),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_numerics::rng::Xoshiro256PlusPlus;

    /// A standard normal sample (Box-Muller).
    fn normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
        let u1 = rng.next_f64().max(1e-300);
        let u2 = rng.next_f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Detection delays and false alarms over many synthetic streams with a mean shift of
    /// `shift` sd at sample 200.
    fn trial(shift: f64, seeds: u64) -> (Vec<u32>, u32, u32) {
        let mut delays = Vec::new();
        let (mut false_alarms, mut missed) = (0, 0);
        for seed in 0..seeds {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            let mut ph = PageHinkley::new(PageHinkleyConfig::default());
            let mut found = None;
            for t in 0..300u32 {
                let x = 5.0 + 2.0 * normal(&mut rng) + if t >= 200 { shift * 2.0 } else { 0.0 };
                if ph.update(x).detected {
                    if t < 200 {
                        false_alarms += 1;
                    } else if found.is_none() {
                        found = Some(t - 200);
                    }
                }
            }
            match found {
                Some(d) => delays.push(d),
                None => missed += 1,
            }
        }
        (delays, false_alarms, missed)
    }

    #[test]
    fn rises_and_falls_of_three_sd_are_found_within_a_few_samples() {
        for shift in [3.0, -3.0] {
            let (delays, false_alarms, missed) = trial(shift, 200);
            assert_eq!(missed, 0, "shift {shift}");
            let mean_delay = delays.iter().sum::<u32>() as f64 / delays.len() as f64;
            // Expected about threshold / (|shift| - delta) = 10 / 2.5 = 4 samples.
            assert!(mean_delay <= 6.0, "shift {shift}: mean delay {mean_delay}");
            assert!(
                *delays.iter().max().unwrap() <= 12,
                "shift {shift}: {delays:?}"
            );
            // 200 streams x 200 stationary samples = 40,000 samples.
            assert!(
                false_alarms <= 8,
                "shift {shift}: {false_alarms} false alarms in 40,000 samples"
            );
        }
    }

    #[test]
    fn a_constant_stream_that_jumps_is_found_at_once() {
        // A fixed motion model's error is exactly 0 until the view rotates.
        let mut ph = PageHinkley::new(PageHinkleyConfig::default());
        for _ in 0..50 {
            assert!(!ph.update(0.0).detected);
        }
        let d = ph.update(0.3);
        assert!(d.detected && d.score > 100.0, "{d:?}");
        // The new regime is learned from scratch: no alarm while it holds.
        for _ in 0..50 {
            assert!(!ph.update(0.3).detected);
        }
        assert!(ph.update(0.0).detected, "and the way back is a change too");
    }

    #[test]
    fn a_retuned_threshold_holds_from_the_next_sample() {
        use lifelong_config::{ChangepointConfig, DetectorKind, live};
        // A jump of 0.3 on a constant stream scores far above 100 standard deviations (the
        // deviation is floored at 1e-3): at threshold 10 it is a change, at 1e9 it is not.
        let feed = |d: &mut Detector| {
            (0..50).for_each(|_| assert!(!d.update(0.0).detected));
            d.update(0.3)
        };
        let config = ChangepointConfig::default();
        let mut d = Detector::new(&config, false);
        assert!(feed(&mut d).detected);
        let mut d = Detector::new(&config, false);
        d.retune(live::THRESHOLD, 1e9).unwrap();
        let quiet = feed(&mut d);
        assert!(!quiet.detected && quiet.threshold == 1e9, "{quiet:?}");
        assert!(
            d.retune(live::HAZARD, 0.1).is_err(),
            "Page-Hinkley has no hazard"
        );

        let bocpd = ChangepointConfig {
            detector: DetectorKind::Bocpd,
            threshold: Some(0.5),
            ..config
        };
        let mut d = Detector::new(&bocpd, false);
        assert_eq!(d.update(1.0).threshold, 0.5);
        d.retune(live::THRESHOLD, 0.9).unwrap();
        assert_eq!(d.update(1.0).threshold, 0.9);
        assert!(d.retune(live::DRIFT, 0.1).is_err(), "BOCPD has no drift");
    }

    #[test]
    fn rises_only_ignores_falls() {
        let config = PageHinkleyConfig {
            rises_only: true,
            ..PageHinkleyConfig::default()
        };
        let mut ph = PageHinkley::new(config);
        for t in 0..60 {
            assert!(!ph.update(if t < 30 { 1.0 } else { 0.0 }).detected, "t {t}");
        }
        // Mean 0.5, sd 0.5 by now: 10 is 19 sd up.
        assert!(ph.update(10.0).detected);
    }

    #[test]
    fn a_prediction_error_spike_does_not_hide_the_next_shift() {
        // The shape of a PPO+ICM run's forward error per rollout on Colour-Swap (seed 1, paper
        // scale): about 6 before the swap at 5e5, 1048 at it, near 0 for 50 rollouts while the
        // policy is lost, up to about 3.5 as it recovers, down to about 1.1 by 1e6, and 19 when
        // the colours come back.
        let config = PageHinkleyConfig {
            rises_only: true,
            ..PageHinkleyConfig::default()
        };
        let mut ph = PageHinkley::new(config);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        for _ in 0..240 {
            assert!(!ph.update(6.2 + 0.2 * normal(&mut rng)).detected);
        }
        assert!(ph.update(1048.0).detected);
        let mut stream: Vec<f64> = vec![0.44, 0.05, 0.004, 0.0002];
        stream.extend((0..46).map(|t| 0.0002 * t as f64));
        stream.extend((0..10).map(|t| 0.35 * t as f64));
        stream.extend((0..180).map(|t| 3.5 - 2.4 * t as f64 / 180.0));
        let mut alarms = 0;
        for x in stream {
            alarms += ph.update((x + 0.3 * normal(&mut rng)).max(0.0)).detected as u32;
        }
        // The run itself had 2 (the error's climb out of the collapse).
        assert!(alarms <= 3, "{alarms} alarms before the swap back");
        assert!(ph.update(19.0).detected, "the swap back");
    }

    #[test]
    fn warmup_and_non_finite_samples() {
        let mut ph = PageHinkley::new(PageHinkleyConfig::default());
        for x in [0.0, 100.0, -100.0, 50.0, 1e6] {
            assert!(!ph.update(x).detected, "no detection during warm-up");
        }
        assert!(!ph.update(f64::NAN).detected);
        assert!(!ph.update(f64::INFINITY).detected);
    }
}
