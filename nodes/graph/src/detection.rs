//! `detection.csv`: how each detector and signal of a run did against the true shifts, from the
//! run directory alone (`shifts.csv`, `changepoints.csv`, `detector_signals.csv`).

use lifelong_curiosity::evaluation::{DetectionScore, score};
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
pub const HEADER: &str = "detector,component,shifts,detected,missed,mean_delay,median_delay,false_alarms,false_alarms_per_million,delays";

fn read(path: &Path) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))
}

/// Rows of a CSV file as fields, header skipped; a row with fewer than `min_fields` fields is
/// an error naming the file and line.
fn rows(path: &Path, min_fields: usize) -> Result<Vec<Vec<String>>, String> {
    let text = read(path)?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        if line.is_empty() {
            continue;
        }
        let f: Vec<String> = line.split(',').map(str::to_string).collect();
        if f.len() < min_fields {
            return Err(format!(
                "{}:{}: {} fields, expected at least {min_fields}",
                path.display(),
                i + 1,
                f.len()
            ));
        }
        out.push(f);
    }
    Ok(out)
}

fn step(field: &str, path: &Path) -> Result<u64, String> {
    field
        .parse()
        .map_err(|_| format!("{}: step {field:?} is not a whole number", path.display()))
}

/// Scores every (detector, signal) of the run in `run_dir`. A detection counts for a shift when
/// it comes within `max_delay` steps after it (and before the next shift).
pub fn evaluate(
    run_dir: &Path,
    total_steps: u64,
    max_delay: u64,
) -> Result<Vec<DetectionRow>, String> {
    let shifts_path = run_dir.join("shifts.csv");
    let shifts: Vec<u64> = rows(&shifts_path, 1)?
        .iter()
        .map(|f| step(&f[0], &shifts_path))
        .collect::<Result<_, _>>()?;
    let mut found: BTreeMap<(String, String), Vec<u64>> = BTreeMap::new();
    let signals_path = run_dir.join("detector_signals.csv");
    for f in rows(&signals_path, 3)? {
        found.entry((f[1].clone(), f[2].clone())).or_default();
    }
    let cp_path = run_dir.join("changepoints.csv");
    for f in rows(&cp_path, 3)? {
        let s = step(&f[0], &cp_path)?;
        found
            .entry((f[1].clone(), f[2].clone()))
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
    let mut text = format!("{HEADER}\n");
    for r in &rows {
        let s = &r.score;
        let delays: Vec<String> = s.delays.iter().map(u64::to_string).collect();
        text.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            r.detector,
            r.component,
            s.shifts,
            s.detected,
            s.missed,
            s.mean_delay(),
            s.median_delay(),
            s.false_alarms,
            s.false_alarms_per_million,
            delays.join(" ")
        ));
    }
    let path = run_dir.join("detection.csv");
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert!(evaluate(&dir, 1, 1).unwrap_err().contains("step \"x\""));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
