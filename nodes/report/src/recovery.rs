//! Lifelong metrics per shift, beyond the paper's curves: how long a run takes to regain its
//! level after a shift, how much reward that costs, how much of what it learned before carries
//! over, and how soon a detector noticed.
//!
//! Definitions (rows are metrics rows, 1000 steps by default; "smoothed" is the EMA of the
//! learning curves, weight [`crate::plots::EMA_ALPHA`]):
//! - pre-shift level `L`: mean raw reward per step over the `LEVEL_ROWS` rows before the shift
//!   (fewer when the previous shift is closer);
//! - recovery time: steps from the shift to the first row at which the smoothed reward is at
//!   least `0.9 L` again, after it first fell below; 0 when it never fell; `None` when it does not
//!   recover before the next shift or the end. Only defined for `L > 0`;
//! - reward lost: `sum (L - r) x steps per row` over the rows from the shift to the recovery (or
//!   to the next shift or the end), in reward units;
//! - forward transfer: mean reward per step over the first `TRANSFER_ROWS` rows after the shift
//!   minus the same over the run's first rows (positive: the run starts better than from
//!   scratch);
//! - detection delay: steps from the shift to the first detection of any signal (a row of
//!   `changepoints.csv`) before the next shift.

use crate::plots::EMA_ALPHA;
use crate::runs::RunData;
use crate::stats::ema;

/// Rows before a shift that set its pre-shift level.
pub const LEVEL_ROWS: usize = 20;
/// Rows compared for forward transfer.
pub const TRANSFER_ROWS: usize = 50;
/// Share of the pre-shift level that counts as recovered.
pub const RECOVERED: f64 = 0.9;

/// The metrics of one shift of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct ShiftRecovery {
    /// Step of the shift.
    pub step: u64,
    /// Pre-shift level, reward per step.
    pub level: f64,
    /// Steps until recovered (`None`: not within the interval; also when `level <= 0`).
    pub recovery_steps: Option<u64>,
    /// Reward lost until recovery (or the interval's end).
    pub reward_lost: f64,
    /// Mean reward after the shift minus at the run's start, over the same number of rows.
    pub forward_transfer: f64,
    /// Steps until the first detection (`None`: none in the interval).
    pub detection_delay: Option<u64>,
}

/// The metrics of every shift of a run.
pub fn recoveries(run: &RunData) -> Vec<ShiftRecovery> {
    let steps: Vec<u64> = run.rewards.iter().map(|r| r.0).collect();
    let raw: Vec<f64> = run.rewards.iter().map(|r| r.1).collect();
    let smooth = ema(&raw, EMA_ALPHA);
    let row_steps = match steps.as_slice() {
        [a, b, ..] => (b - a) as f64,
        [a] => *a as f64,
        [] => return Vec::new(),
    };
    let mut detections = run.changepoints.clone();
    detections.sort_unstable();
    // A row belongs after the shift when it ends after the shift's step.
    let first_row_after = |s: u64| steps.iter().position(|&t| t > s).unwrap_or(steps.len());
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let mut out = Vec::new();
    for (k, &s) in run.shifts.iter().enumerate() {
        let next = run.shifts.get(k + 1).copied().unwrap_or(u64::MAX);
        let start = first_row_after(s);
        let end = first_row_after(next.saturating_sub(1)).max(start);
        let previous = if k == 0 {
            0
        } else {
            first_row_after(run.shifts[k - 1])
        };
        let level = mean(&raw[start.saturating_sub(LEVEL_ROWS).max(previous)..start]);
        let mut recovery_steps = None;
        let mut stop = end;
        if level > 0.0 {
            let threshold = RECOVERED * level;
            let mut fell = false;
            let mut back = None;
            for (i, &v) in smooth.iter().enumerate().take(end).skip(start) {
                if v < threshold {
                    fell = true;
                } else if fell {
                    back = Some(i);
                    break;
                }
            }
            match (fell, back) {
                (false, _) => {
                    recovery_steps = Some(0);
                    stop = start;
                }
                (true, Some(i)) => {
                    recovery_steps = Some(steps[i] - s);
                    stop = i;
                }
                (true, None) => {}
            }
        }
        let reward_lost = if level.is_finite() {
            raw[start..stop]
                .iter()
                .map(|r| (level - r) * row_steps)
                .sum()
        } else {
            f64::NAN
        };
        let n = TRANSFER_ROWS.min(end - start).min(raw.len());
        let forward_transfer = mean(&raw[start..start + n]) - mean(&raw[..n]);
        let detection_delay = detections
            .iter()
            .find(|&&d| d >= s && d < next)
            .map(|d| d - s);
        out.push(ShiftRecovery {
            step: s,
            level,
            recovery_steps,
            reward_lost,
            forward_transfer,
            detection_delay,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(rewards: &[f64], shifts: &[u64], detections: &[u64]) -> RunData {
        RunData {
            changepoints: detections.to_vec(),
            ..RunData::for_test("a", 1, rewards, shifts)
        }
    }

    #[test]
    fn a_drop_and_a_recovery_by_hand() {
        // 30 rows at 1.0, a shift at 30,000, then 10 rows at 0 and 60 rows at 1.0.
        let mut r = vec![1.0; 30];
        r.extend([0.0; 10]);
        r.extend([1.0; 60]);
        let m = &recoveries(&run(&r, &[30_000], &[32_000, 50_000]))[0];
        assert_eq!(m.level, 1.0);
        // The EMA (weight 0.1) is 0.9 after the first 0 row (not below 0.9 x 1) and 0.81 after
        // the second; after the ten zeros it is 0.9^10 = 0.3487, and after k rows of 1 it is
        // 1 - 0.6513 x 0.9^k, at least 0.9 first for k = 18 (0.6513 x 0.9^18 = 0.0978; k = 17
        // gives 0.1086). Row 30 + 10 + 18 - 1 = 57 ends at step 58,000: 28,000 after the shift.
        assert_eq!(m.recovery_steps, Some(28_000));
        // Lost: 10 rows of (1 - 0) x 1000 steps; the rows of 1 lose nothing.
        assert_eq!(m.reward_lost, 10_000.0);
        // First 50 rows after the shift: 10 zeros and 40 ones (0.8) against the run's first 50
        // (30 ones, 10 zeros, 10 ones: 0.8).
        assert!(m.forward_transfer.abs() < 1e-12);
        assert_eq!(m.detection_delay, Some(2000));
    }

    #[test]
    fn no_drop_is_a_recovery_of_zero_and_no_return_is_none() {
        let r = vec![1.0; 50];
        let m = &recoveries(&run(&r, &[20_000], &[]))[0];
        assert_eq!((m.recovery_steps, m.reward_lost), (Some(0), 0.0));
        assert_eq!(m.detection_delay, None);
        let mut r = vec![1.0; 20];
        r.extend([0.0; 30]);
        let m = &recoveries(&run(&r, &[20_000], &[]))[0];
        assert_eq!(m.recovery_steps, None);
        assert_eq!(m.reward_lost, 30_000.0);
        // A level of 0 (a random walk) has no recovery to measure.
        let m = &recoveries(&run(&[0.0; 40], &[20_000], &[]))[0];
        assert_eq!(m.recovery_steps, None);
    }
}
