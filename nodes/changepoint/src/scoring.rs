//! How well detections match the true shifts: detection delay, false alarms per million steps,
//! missed shifts (what `detection.csv` of a run holds, one row per detector and component).
//!
//! A shift at step `s` is detected by the first detection in `[s, s + max_delay)` that comes
//! before the next shift; its delay is that detection's step minus `s`. Further detections in the
//! same window are repeats (neither hits nor false alarms). Every other detection is a false
//! alarm. Detections are stamped with the end of the window they were computed on, so a delay is
//! at least the part of that window after the shift.

/// One component's score against the true shifts.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionScore {
    /// True shifts in the run.
    pub shifts: usize,
    /// Shifts detected.
    pub detected: usize,
    /// Shifts not detected within the window.
    pub missed: usize,
    /// Delay of each detected shift, in steps.
    pub delays: Vec<u64>,
    /// Detections matching no shift.
    pub false_alarms: usize,
    /// False alarms per million steps of the run.
    pub false_alarms_per_million: f64,
}

impl DetectionScore {
    /// Mean delay in steps (NaN when nothing was detected).
    pub fn mean_delay(&self) -> f64 {
        if self.delays.is_empty() {
            return f64::NAN;
        }
        self.delays.iter().sum::<u64>() as f64 / self.delays.len() as f64
    }

    /// Median delay in steps (NaN when nothing was detected).
    pub fn median_delay(&self) -> f64 {
        let mut d = self.delays.clone();
        d.sort_unstable();
        match d.len() {
            0 => f64::NAN,
            n if n % 2 == 1 => d[n / 2] as f64,
            n => (d[n / 2 - 1] + d[n / 2]) as f64 / 2.0,
        }
    }
}

/// Scores `detections` (steps, any order) against the shift steps `shifts` of a run of
/// `total_steps` steps.
pub fn score(
    shifts: &[u64],
    detections: &[u64],
    total_steps: u64,
    max_delay: u64,
) -> DetectionScore {
    let mut shifts = shifts.to_vec();
    shifts.sort_unstable();
    shifts.dedup();
    let mut detections = detections.to_vec();
    detections.sort_unstable();
    let mut delays = Vec::new();
    let mut matched = vec![false; detections.len()];
    for (i, &s) in shifts.iter().enumerate() {
        let end = shifts
            .get(i + 1)
            .copied()
            .unwrap_or(u64::MAX)
            .min(s.saturating_add(max_delay));
        let mut first = true;
        for (j, &d) in detections.iter().enumerate() {
            if d >= s && d < end {
                matched[j] = true;
                if first {
                    delays.push(d - s);
                    first = false;
                }
            }
        }
    }
    let false_alarms = matched.iter().filter(|m| !**m).count();
    DetectionScore {
        shifts: shifts.len(),
        detected: delays.len(),
        missed: shifts.len() - delays.len(),
        delays,
        false_alarms,
        false_alarms_per_million: false_alarms as f64 * 1e6 / total_steps.max(1) as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_repeats_misses_and_false_alarms_by_hand() {
        // Shifts at 1000, 5000, 9000; window 2000.
        // 500: false alarm (before any shift). 1200: hit (delay 200). 1500: repeat.
        // 4000: false alarm (after 1000's window). 5000: hit (delay 0). 9000's window is empty.
        let s = score(
            &[9000, 1000, 5000],
            &[1500, 500, 1200, 4000, 5000],
            1_000_000,
            2000,
        );
        assert_eq!(s.shifts, 3);
        assert_eq!(s.delays, vec![200, 0]);
        assert_eq!((s.detected, s.missed, s.false_alarms), (2, 1, 2));
        assert_eq!(s.false_alarms_per_million, 2.0);
        assert_eq!(s.mean_delay(), 100.0);
        assert_eq!(s.median_delay(), 100.0);
    }

    #[test]
    fn the_next_shift_closes_a_window() {
        // Shifts 100 apart, window 1000: a detection at 150 belongs to the shift at 100.
        let s = score(&[0, 100], &[150], 200, 1000);
        assert_eq!(s.delays, vec![50]);
        assert_eq!(s.missed, 1);
        assert!(score(&[], &[], 10, 10).mean_delay().is_nan());
    }
}
