//! `detection.csv`: how each detector and signal of a run did against the true shifts, from the
//! run directory alone (`shifts.csv`, `changepoints.csv`, `detector_signals.csv`).

use lifelong_changepoint::scoring::{DetectionScore, score};
use lifelong_rundir::{CsvTable, CsvWriter, files};
use std::collections::BTreeMap;
use std::path::Path;

/// One row of `detection.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionRow {
    /// Detector name.
    pub detector: String,
    /// Signal name.
    pub component: String,
    /// Its score.
    pub score: DetectionScore,
}

/// The header of `detection.csv`.
pub const HEADER: [&str; 10] = [
    "detector",
    "component",
    "shifts",
    "detected",
    "missed",
    "mean_delay",
    "median_delay",
    "false_alarms",
    "false_alarms_per_million",
    "delays",
];

/// The named columns of a run file, header-based (the file's own column order does not matter).
fn table<const N: usize>(path: &Path, names: [&str; N]) -> Result<(CsvTable, [usize; N]), String> {
    CsvTable::read_columns(path, names).map_err(|e| e.to_string())
}

/// Scores every (detector, signal) of the run in `run_dir`. A detection counts for a shift when
/// it comes within `max_delay` steps after it (and before the next shift).
pub fn evaluate(
    run_dir: &Path,
    total_steps: u64,
    max_delay: u64,
) -> Result<Vec<DetectionRow>, String> {
    let (shifts, [step]) = table(&run_dir.join(files::SHIFTS), ["step"])?;
    let shifts: Vec<u64> = (0..shifts.len())
        .map(|r| shifts.number(r, step).map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    let mut found: BTreeMap<(String, String), Vec<u64>> = BTreeMap::new();
    let (signals, [detector, component]) = table(
        &run_dir.join(files::DETECTOR_SIGNALS),
        ["detector", "component"],
    )?;
    for r in 0..signals.len() {
        let key = (signals.text(r, detector), signals.text(r, component));
        found.entry((key.0.into(), key.1.into())).or_default();
    }
    let (found_csv, [step, detector, component]) = table(
        &run_dir.join(files::CHANGEPOINTS),
        ["step", "detector", "component"],
    )?;
    for r in 0..found_csv.len() {
        let s = found_csv.number(r, step).map_err(|e| e.to_string())?;
        let key = (found_csv.text(r, detector), found_csv.text(r, component));
        found
            .entry((key.0.into(), key.1.into()))
            .or_default()
            .push(s);
    }
    Ok(found
        .into_iter()
        .map(|((detector, component), steps)| DetectionRow {
            detector,
            component,
            score: score(&shifts, &steps, total_steps, max_delay),
        })
        .collect())
}

/// Writes `detection.csv` into the run directory and returns its rows.
pub fn write(
    run_dir: &Path,
    total_steps: u64,
    max_delay: u64,
) -> Result<Vec<DetectionRow>, String> {
    let rows = evaluate(run_dir, total_steps, max_delay)?;
    let path = run_dir.join(files::DETECTION);
    let mut csv = CsvWriter::create(&path, &HEADER).map_err(|e| e.to_string())?;
    for r in &rows {
        let s = &r.score;
        let delays: Vec<String> = s.delays.iter().map(u64::to_string).collect();
        csv.row(&[
            &r.detector,
            &r.component,
            &s.shifts,
            &s.detected,
            &s.missed,
            &s.mean_delay(),
            &s.median_delay(),
            &s.false_alarms,
            &s.false_alarms_per_million,
            &delays.join(" "),
        ])
        .map_err(|e| e.to_string())?;
    }
    csv.flush().map_err(|e| e.to_string())?;
    Ok(rows)
}

/// The row that found the most shifts, soonest (the smaller median delay among equals), for a
/// run's one-line summary; `None` when no signal found any.
pub fn best(rows: &[DetectionRow]) -> Option<&DetectionRow> {
    rows.iter()
        .filter(|r| r.score.shifts > 0 && r.score.detected > 0)
        .max_by(|a, b| {
            (a.score.detected, -a.score.median_delay())
                .partial_cmp(&(b.score.detected, -b.score.median_delay()))
                .unwrap_or(std::cmp::Ordering::Equal)
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(component: &str, shifts: usize, delays: &[u64]) -> DetectionRow {
        DetectionRow {
            detector: "page_hinkley".into(),
            component: component.into(),
            score: DetectionScore {
                shifts,
                detected: delays.len(),
                missed: shifts - delays.len(),
                delays: delays.to_vec(),
                false_alarms: 0,
                false_alarms_per_million: 0.0,
            },
        }
    }

    #[test]
    fn the_best_signal_finds_the_most_shifts_and_then_the_soonest() {
        let rows = [
            row("icm", 3, &[5000, 7000]),
            row("colour_histogram", 3, &[2048, 2048]),
            row("reward_per_item", 3, &[9000]),
            row("nothing", 3, &[]),
        ];
        assert_eq!(best(&rows).unwrap().component, "colour_histogram");
        assert_eq!(best(&rows[2..]).unwrap().component, "reward_per_item");
        assert!(best(&rows[3..]).is_none());
        assert!(best(&[row("no shifts", 0, &[])]).is_none());
    }

    #[test]
    fn a_run_directory_scored_by_hand() {
        let dir = std::env::temp_dir().join(format!("lifelong-detection-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("shifts.csv"),
            "step,name,kind,intensity,source,request_id\n10000,s,colour_swap,1,schedule,\n20000,s,colour_swap,0,schedule,\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("detector_signals.csv"),
            "step,detector,component,value,score,threshold,detected\n2048,page_hinkley,a,1,0,10,0\n2048,page_hinkley,b,1,0,10,0\n",
        )
        .unwrap();
        std::fs::write(
            dir.join("changepoints.csv"),
            "step,detector,component,value,score,threshold\n4096,page_hinkley,a,1,11,10\n12288,page_hinkley,a,1,11,10\n22528,page_hinkley,a,1,11,10\n",
        )
        .unwrap();
        let rows = write(&dir, 40_000, 5000).unwrap();
        assert_eq!(rows.len(), 2);
        let a = &rows[0].score;
        // 4096: false alarm; 12288: 2288 after 10000; 22528: 2528 after 20000.
        assert_eq!(a.delays, vec![2288, 2528]);
        assert_eq!((a.missed, a.false_alarms), (0, 1));
        assert_eq!(a.false_alarms_per_million, 25.0);
        // b never fired: both shifts missed.
        assert_eq!((rows[1].score.missed, rows[1].score.false_alarms), (2, 0));
        let text = std::fs::read_to_string(dir.join("detection.csv")).unwrap();
        assert!(
            text.contains("page_hinkley,a,2,2,0,2408,2408,1,25,2288 2528\n"),
            "{text}"
        );
        std::fs::write(
            dir.join("changepoints.csv"),
            "step,detector,component\nx,a,b\n",
        )
        .unwrap();
        let e = evaluate(&dir, 1, 1).unwrap_err();
        assert!(
            e.contains("column \"step\": \"x\" is not a finite number"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
