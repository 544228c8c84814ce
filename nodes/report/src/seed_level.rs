//! Comparisons a reviewer accepts: one sample per seed (its mean reward per step over the
//! compared span), exact tests over the seeds, the effect with intervals, runs that collapsed
//! before the first shift set apart by a stated rule, and the interaction of a 2x2 design of
//! agents and reference quirks.
//!
//! The paper pools every 10th per-1000-step reward of all seeds into one rank-sum test
//! ([`crate::report`] keeps it, labelled as the paper's method). Those samples are far from
//! independent (a run's reward moves slowly), so the pooled p-values overstate the evidence by
//! orders of magnitude; the seeds are the independent replicates.

use crate::runs::RunData;
use crate::stats::{
    Exactness, Interval, Welch, bootstrap, mann_whitney_exact, permutation_test, welch,
};

/// One pair of groups compared seed by seed.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedComparison {
    /// Seeds of the first group.
    pub n_a: usize,
    /// Seeds of the second group.
    pub n_b: usize,
    /// Mean of a minus mean of b, with the percentile bootstrap interval over seeds.
    pub bootstrap: Option<Interval>,
    /// Welch's t for the same difference.
    pub welch: Option<Welch>,
    /// Exact Mann-Whitney U of a and its two-sided p.
    pub mann_whitney: Option<(f64, f64)>,
    /// Two-sided permutation test of the difference of means.
    pub permutation: Option<(f64, Exactness)>,
}

/// A seed for the bootstrap and Monte Carlo draws of one comparison, from its names: the same
/// report every time, and a comparison's numbers do not change when another group is added.
pub fn draw_seed(names: &[&str]) -> u64 {
    // FNV-1a over the names, separated by a byte no label has.
    names
        .iter()
        .flat_map(|n| n.bytes().chain([0xff]))
        .fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
}

/// Compares the per-seed means `a` and `b`.
pub fn compare_seeds(a: &[f64], b: &[f64], seed: u64) -> SeedComparison {
    let contrast = [(a, 1.0), (b, -1.0)];
    SeedComparison {
        n_a: a.len(),
        n_b: b.len(),
        bootstrap: bootstrap(&contrast, seed),
        welch: welch(&contrast),
        mann_whitney: mann_whitney_exact(a, b),
        permutation: permutation_test(a, b, seed),
    }
}

/// A collapse is a fall to below this share of the run's best level ...
pub const COLLAPSE_SHARE: f64 = 0.25;
/// ... by more than this much reward per step (a random policy's tenths of a 5e5-step period
/// scatter by about 0.001 on JellyBean, so noise never flags a run).
pub const COLLAPSE_DROP: f64 = 0.02;

/// A run that collapsed before the first shift: its mean reward per step over the last tenth
/// of the period before the first shift (`last`) is below [`COLLAPSE_SHARE`] of its best tenth
/// of that period (`best`), and lower by more than [`COLLAPSE_DROP`]. A comparison of how agents
/// meet a shift says little about a run that had stopped earning before the shift came.
#[derive(Debug, Clone, PartialEq)]
pub struct Collapse {
    /// Seed.
    pub seed: u64,
    /// Mean reward per step over the last tenth before the first shift.
    pub last: f64,
    /// The best tenth's mean reward per step before the first shift.
    pub best: f64,
    /// Steps in a tenth.
    pub tenth_steps: u64,
}

/// Whether `run` collapsed before its first shift (see [`Collapse`]); `None` for runs without a
/// shift or with fewer than ten metrics rows before it.
pub fn collapsed_before_first_shift(run: &RunData) -> Option<Collapse> {
    let first = *run.shifts.first()?;
    let before: Vec<f64> = run
        .rewards
        .iter()
        .filter(|(step, _)| *step <= first)
        .map(|(_, r)| *r)
        .collect();
    let tenth = before.len() / 10;
    if tenth == 0 {
        return None;
    }
    // Tenths counted back from the shift, so the last one ends at it.
    let means: Vec<f64> = before
        .rchunks_exact(tenth)
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect();
    let last = means[0];
    let best = means.iter().copied().fold(f64::MIN, f64::max);
    let row_steps = first / before.len() as u64;
    (last < COLLAPSE_SHARE * best && best - last > COLLAPSE_DROP).then_some(Collapse {
        seed: run.seed,
        last,
        best,
        tenth_steps: row_steps * tenth as u64,
    })
}

/// One cell of a 2x2 design: a group of runs, by label, and its per-seed means.
#[derive(Debug, Clone, Copy)]
pub struct Cell<'g> {
    /// The group's label.
    pub label: &'g str,
    /// Per-seed means.
    pub means: &'g [f64],
}

/// The interaction of a 2x2 design: `(d - c) - (b - a)` for cells `a = (agent 1, fidelity 1)`,
/// `b = (agent 2, fidelity 1)`, `c = (agent 1, fidelity 2)`, `d = (agent 2, fidelity 2)`: how
/// much more agent 2 gains over agent 1 under fidelity 2 than under fidelity 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Interaction {
    /// The four labels a, b, c, d.
    pub labels: [String; 4],
    /// The difference of differences with its percentile bootstrap interval over seeds.
    pub bootstrap: Option<Interval>,
    /// Welch's t for the same contrast (Welch-Satterthwaite degrees of freedom).
    pub welch: Option<Welch>,
}

/// The [`Interaction`] of cells a, b, c, d.
pub fn interaction(cells: [Cell; 4]) -> Interaction {
    let [a, b, c, d] = cells;
    let contrast = [
        (d.means, 1.0),
        (c.means, -1.0),
        (b.means, -1.0),
        (a.means, 1.0),
    ];
    Interaction {
        labels: cells.map(|c| c.label.to_string()),
        bootstrap: bootstrap(&contrast, draw_seed(&[a.label, b.label, c.label, d.label])),
        welch: welch(&contrast),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::mean;

    #[test]
    fn a_run_that_fell_to_nothing_before_the_shift_is_flagged_and_a_noisy_one_is_not() {
        // 100 rows before the shift at 100,000: learns to 0.15, falls to 0 over the last
        // tenth. Tenths of 10 rows (10,000 steps).
        let mut r: Vec<f64> = (0..90).map(|i| 0.15 * (i as f64 / 90.0).min(1.0)).collect();
        r.extend([0.0; 10]);
        r.extend([0.1; 50]);
        let run = RunData::for_test("ppo", 3, &r, &[100_000]);
        let c = collapsed_before_first_shift(&run).unwrap();
        assert_eq!((c.seed, c.last, c.tenth_steps), (3, 0.0, 10_000));
        // The best tenth is rows 80..90: 0.15 * (80..90)/90, mean 0.15 * 84.5 / 90.
        assert!((c.best - 0.15 * 84.5 / 90.0).abs() < 1e-12, "{c:?}");
        // A random policy's noise, and a run that learns to the end, are not collapses.
        let noise: Vec<f64> = (0..150)
            .map(|i| 0.004 * ((i * 7919) % 5) as f64 - 0.008)
            .collect();
        assert!(
            collapsed_before_first_shift(&RunData::for_test("r", 1, &noise, &[100_000])).is_none()
        );
        let learning: Vec<f64> = (0..150).map(|i| i as f64 / 1000.0).collect();
        assert!(
            collapsed_before_first_shift(&RunData::for_test("p", 1, &learning, &[100_000]))
                .is_none()
        );
        // A fall by half is no collapse, nor is any run without a shift.
        let mut half: Vec<f64> = vec![0.2; 90];
        half.extend([0.1; 60]);
        assert!(
            collapsed_before_first_shift(&RunData::for_test("p", 1, &half, &[100_000])).is_none()
        );
        assert!(collapsed_before_first_shift(&RunData::for_test("p", 1, &r, &[])).is_none());
    }

    #[test]
    fn the_interaction_is_the_difference_of_differences() {
        let (a, b, c, d) = (
            [0.10, 0.12, 0.11],
            [0.13, 0.14, 0.15],
            [0.05, 0.04, 0.06],
            [0.12, 0.10, 0.11],
        );
        let i = interaction([
            Cell {
                label: "ppo",
                means: &a,
            },
            Cell {
                label: "ppo_icm",
                means: &b,
            },
            Cell {
                label: "ppo_ref",
                means: &c,
            },
            Cell {
                label: "ppo_icm_ref",
                means: &d,
            },
        ]);
        // (0.11 - 0.05) - (0.14 - 0.11) = 0.03.
        let want = (mean(&d) - mean(&c)) - (mean(&b) - mean(&a));
        assert!((want - 0.03).abs() < 1e-12);
        let w = i.welch.unwrap();
        assert!((w.interval.estimate - want).abs() < 1e-12);
        // Every cell has variance 1e-4 over 3 seeds: se = sqrt(4 * 1e-4 / 3), df = 8.
        assert!((w.df - 8.0).abs() < 1e-9, "{w:?}");
        assert!(((w.interval.estimate / w.t) - (4e-4f64 / 3.0).sqrt()).abs() < 1e-12);
        let b = i.bootstrap.unwrap();
        assert!(b.low < want && want < b.high, "{b:?}");
        assert_eq!(i.labels[3], "ppo_icm_ref");
    }

    #[test]
    fn a_comparison_of_seeds_has_its_tests_and_intervals() {
        let c = compare_seeds(
            &[0.091, 0.070, 0.099, 0.105, 0.088],
            &[0.036, 0.032, 0.045, 0.041, 0.030],
            draw_seed(&["a", "b"]),
        );
        assert_eq!((c.n_a, c.n_b), (5, 5));
        assert!((c.mann_whitney.unwrap().1 - 2.0 / 252.0).abs() < 1e-12);
        let b = c.bootstrap.unwrap();
        assert!((b.estimate - 0.0538).abs() < 1e-12 && b.low > 0.0, "{b:?}");
        assert_ne!(draw_seed(&["a", "b"]), draw_seed(&["b", "a"]));
        assert_ne!(draw_seed(&["ab", ""]), draw_seed(&["a", "b"]));
    }
}
