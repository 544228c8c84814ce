//! Schedules: the intensity of a shift as a pure function of the environment step.

/// When a shift is in force. Every step is the global environment step, 0-based, never reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Schedule {
    /// Off on `[0, p)`, on on `[p, 2p)`, off on `[2p, 3p)`, ...: on for `[k p, (k+1) p)` with k odd.
    /// The paper's abrupt reward inversions and its observation shifts.
    Toggle {
        /// p, in steps (> 0).
        period: u64,
    },
    /// On from step `at` on (the paper's "recover after" Colour-Swap: once at 1e6, kept).
    Once {
        /// First step in force.
        at: u64,
    },
    /// On for `start <= t < end` (injected shifts with a duration).
    Window {
        /// First step in force.
        start: u64,
        /// First step no longer in force (> start).
        end: u64,
    },
    /// A triangle wave: intensity `t'/n` for `t' = t mod 2n < n`, then `2 - t'/n`, so 0 at
    /// `2kn`, 1 at `(2k+1)n`. The paper's gradual reward inversion (weight `1 - 2 * intensity`)
    /// and its gradual CartPole force change.
    Gradual {
        /// n, in steps (> 0).
        period: u64,
    },
    /// Intensity `(t mod n) / n`: up over each period, then back to 0 at once. What the
    /// reference code's gradual CartPole force change actually does (a bug kept as an option).
    Sawtooth {
        /// n, in steps (> 0).
        period: u64,
    },
}

/// A schedule that cannot be followed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ScheduleError {
    /// A period of 0 steps.
    #[error("{schedule} schedule has period 0: expected at least 1 step")]
    ZeroPeriod {
        /// The schedule's name.
        schedule: &'static str,
    },
    /// A window that ends before it starts.
    #[error("window ends at step {end}, not after its start {start}: expected end > start")]
    EmptyWindow {
        /// First step.
        start: u64,
        /// End step.
        end: u64,
    },
}

impl Schedule {
    /// Every schedule's name, as in configs and `ScheduledShift.schedule_kind`.
    pub const NAMES: [&'static str; 5] = ["toggle", "once", "window", "gradual", "sawtooth"];

    /// The schedule's name.
    pub fn name(&self) -> &'static str {
        match self {
            Schedule::Toggle { .. } => "toggle",
            Schedule::Once { .. } => "once",
            Schedule::Window { .. } => "window",
            Schedule::Gradual { .. } => "gradual",
            Schedule::Sawtooth { .. } => "sawtooth",
        }
    }

    /// Checks periods and windows.
    pub fn validate(&self) -> Result<(), ScheduleError> {
        match *self {
            Schedule::Toggle { period }
            | Schedule::Gradual { period }
            | Schedule::Sawtooth { period }
                if period == 0 =>
            {
                Err(ScheduleError::ZeroPeriod {
                    schedule: self.name(),
                })
            }
            Schedule::Window { start, end } if end <= start => {
                Err(ScheduleError::EmptyWindow { start, end })
            }
            _ => Ok(()),
        }
    }

    /// The same schedule played `factor` times faster: every period and step divided by
    /// `factor` (rounded down), for quick looks at long experiments.
    pub fn compressed(&self, factor: u64) -> Result<Schedule, ScheduleError> {
        assert!(factor > 0, "a compression factor must be at least 1");
        let s = match *self {
            Schedule::Toggle { period } => Schedule::Toggle {
                period: period / factor,
            },
            Schedule::Gradual { period } => Schedule::Gradual {
                period: period / factor,
            },
            Schedule::Sawtooth { period } => Schedule::Sawtooth {
                period: period / factor,
            },
            Schedule::Once { at } => Schedule::Once { at: at / factor },
            Schedule::Window { start, end } => Schedule::Window {
                start: start / factor,
                end: end / factor,
            },
        };
        s.validate().map(|()| s)
    }

    /// Whether intensities strictly between 0 and 1 occur.
    pub fn is_continuous(&self) -> bool {
        matches!(self, Schedule::Gradual { .. } | Schedule::Sawtooth { .. })
    }

    /// The intensity in [0, 1] at step `t`.
    pub fn intensity(&self, t: u64) -> f64 {
        match *self {
            Schedule::Toggle { period } => ((t / period) % 2) as f64,
            Schedule::Once { at } => (t >= at) as u8 as f64,
            Schedule::Window { start, end } => (start <= t && t < end) as u8 as f64,
            Schedule::Gradual { period } => {
                let phase = t % (2 * period);
                if phase < period {
                    phase as f64 / period as f64
                } else {
                    2.0 - phase as f64 / period as f64
                }
            }
            Schedule::Sawtooth { period } => (t % period) as f64 / period as f64,
        }
    }

    /// Whether step `t` begins a new phase: a toggle flips, a window opens or closes, a gradual
    /// wave turns, a sawtooth drops. These are the steps a ShiftEvent is emitted for.
    pub fn changes_at(&self, t: u64) -> bool {
        match *self {
            Schedule::Toggle { period }
            | Schedule::Gradual { period }
            | Schedule::Sawtooth { period } => t > 0 && t.is_multiple_of(period),
            Schedule::Once { at } => t == at,
            Schedule::Window { start, end } => t == start || t == end,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toggle_at_its_boundaries() {
        let n = 100_000;
        let s = Schedule::Toggle { period: n };
        let at = |t| s.intensity(t);
        assert_eq!(
            [at(0), at(n - 1), at(n), at(2 * n - 1), at(2 * n), at(3 * n)],
            [0.0, 0.0, 1.0, 1.0, 0.0, 1.0]
        );
        assert!(!s.changes_at(0) && !s.changes_at(n - 1));
        assert!(s.changes_at(n) && s.changes_at(2 * n) && !s.changes_at(2 * n - 1));
    }

    #[test]
    fn reward_weight_of_abrupt_inversion_at_boundaries() {
        // docs/paper_setup.md section 2.2: [0, n) original, [n, 2n) inverted, [2n, 3n) original
        // again.
        let n = 500_000;
        let s = Schedule::Toggle { period: n };
        let weight = |t| 1.0 - 2.0 * s.intensity(t);
        assert_eq!(
            [weight(n - 1), weight(n), weight(2 * n - 1), weight(2 * n)],
            [1.0, -1.0, -1.0, 1.0]
        );
    }

    #[test]
    fn gradual_weight_at_0_half_n_n_three_halves_n() {
        let n = 1_000_000;
        let s = Schedule::Gradual { period: n };
        let weight = |t| 1.0 - 2.0 * s.intensity(t);
        assert_eq!(weight(0), 1.0);
        assert_eq!(weight(n / 2), 0.0);
        assert_eq!(weight(n), -1.0);
        assert_eq!(weight(3 * n / 2), 0.0);
        assert_eq!(weight(2 * n), 1.0);
        // The formulas of docs/paper_setup.md section 2.3, at a few odd steps.
        for t in [1, 12_345, n - 1, n + 1, 2 * n - 1, 5 * n + 777] {
            let tp = t % (2 * n);
            let spec = if tp < n {
                1.0 - 2.0 * tp as f64 / n as f64
            } else {
                2.0 * (tp - n) as f64 / n as f64 - 1.0
            };
            assert!((weight(t) - spec).abs() < 1e-12, "t = {t}");
        }
        assert!(s.changes_at(n) && s.changes_at(2 * n) && !s.changes_at(0));
    }

    #[test]
    fn sawtooth_once_and_window() {
        let s = Schedule::Sawtooth { period: 4 };
        let v: Vec<f64> = (0..6).map(|t| s.intensity(t)).collect();
        assert_eq!(v, [0.0, 0.25, 0.5, 0.75, 0.0, 0.25]);
        let s = Schedule::Once { at: 1_000_000 };
        assert_eq!(
            [
                s.intensity(999_999),
                s.intensity(1_000_000),
                s.intensity(u64::MAX)
            ],
            [0.0, 1.0, 1.0]
        );
        assert!(s.changes_at(1_000_000) && !s.changes_at(1_000_001));
        let s = Schedule::Window { start: 10, end: 20 };
        assert_eq!(
            [
                s.intensity(9),
                s.intensity(10),
                s.intensity(19),
                s.intensity(20)
            ],
            [0.0, 1.0, 1.0, 0.0]
        );
        assert!(s.changes_at(10) && s.changes_at(20) && !s.changes_at(15));
    }

    #[test]
    fn compression_divides_every_step() {
        assert_eq!(
            Schedule::Toggle { period: 500_000 }.compressed(100),
            Ok(Schedule::Toggle { period: 5_000 })
        );
        assert_eq!(
            Schedule::Once { at: 1_000_000 }.compressed(1000),
            Ok(Schedule::Once { at: 1000 })
        );
        assert_eq!(
            Schedule::Toggle { period: 50 }.compressed(100),
            Err(ScheduleError::ZeroPeriod { schedule: "toggle" })
        );
    }

    #[test]
    fn bad_schedules() {
        assert_eq!(
            Schedule::Toggle { period: 0 }.validate(),
            Err(ScheduleError::ZeroPeriod { schedule: "toggle" })
        );
        assert_eq!(
            Schedule::Window { start: 5, end: 5 }.validate(),
            Err(ScheduleError::EmptyWindow { start: 5, end: 5 })
        );
        assert_eq!(Schedule::Gradual { period: 1 }.validate(), Ok(()));
    }
}
