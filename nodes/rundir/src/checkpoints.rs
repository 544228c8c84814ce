//! The learner's checkpoint files in a run directory, `checkpoints/learner-<step>.ckpt`, and
//! the one decision of `--resume`: which checkpoint a run continues from, or why it cannot.
//!
//! A checkpoint is written atomically and the newest two are kept (the action log of the newest
//! may be shorter than its step when the env was killed first). What is inside a checkpoint is
//! the learner's; this module asks only whether it is whole, through the check its caller
//! passes (`lifelong_learner::checkpoint::verify`), so the run directory depends on no learner.

use crate::seal::Seal;
use crate::{CsvTable, RunDirError, files, io};
use std::path::{Path, PathBuf};

/// The checkpoint of the learner at `step`: `<run>/checkpoints/learner-<step>.ckpt`.
pub fn checkpoint_path(run_dir: &Path, step: u64) -> PathBuf {
    run_dir
        .join(files::CHECKPOINTS)
        .join(files::checkpoint(step))
}

/// The steps of the learner checkpoints in a run directory, oldest first.
pub fn checkpoint_steps(run_dir: &Path) -> Vec<u64> {
    let mut steps: Vec<u64> = std::fs::read_dir(run_dir.join(files::CHECKPOINTS))
        .into_iter()
        .flatten()
        .filter_map(|e| files::checkpoint_step(e.ok()?.file_name().to_str()?))
        .collect();
    steps.sort_unstable();
    steps
}

/// Writes the checkpoint at `step` atomically (a reader never sees half a file) and keeps the
/// one before it, in case the action log of the newest is not complete.
pub fn save(run_dir: &Path, bytes: &[u8], step: u64) -> Result<(), RunDirError> {
    let dir = run_dir.join(files::CHECKPOINTS);
    // Not create_dir_all: a run directory removed while the run goes on is not made again
    // (the learner fails, and the launcher says the directory vanished).
    match std::fs::create_dir(&dir) {
        Err(e) if e.kind() != std::io::ErrorKind::AlreadyExists => return Err(io(&dir)(e)),
        _ => {}
    }
    let tmp = dir.join(files::CHECKPOINT_PARTIAL);
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    let path = checkpoint_path(run_dir, step);
    std::fs::rename(&tmp, &path).map_err(io(&path))?;
    let steps = checkpoint_steps(run_dir);
    for old in &steps[..steps.len().saturating_sub(2)] {
        let _ = std::fs::remove_file(checkpoint_path(run_dir, *old));
    }
    Ok(())
}

/// The newest checkpoint at or before `last` whose file is whole (its seal, if it has one, and
/// `whole` of the bytes inside it): what a resumed run can start from, with its seal (`None` for
/// a checkpoint of a build that did not seal them). A damaged one is renamed
/// `learner-<step>.ckpt.damaged` (kept, and no longer a candidate) and named in the returned
/// notes, and the one before it is tried.
pub fn newest_intact_checkpoint(
    run_dir: &Path,
    last: u64,
    whole: impl Fn(&[u8]) -> Result<(), String>,
) -> (Option<(u64, Option<Seal>)>, Vec<String>) {
    let mut notes = Vec::new();
    for step in checkpoint_steps(run_dir).into_iter().rev() {
        if step > last {
            continue;
        }
        let path = checkpoint_path(run_dir, step);
        let problem = match std::fs::read(&path) {
            Ok(bytes) => match Seal::open(&bytes) {
                Ok((seal, inner)) => match whole(inner) {
                    Ok(()) => return (Some((step, seal)), notes),
                    Err(e) => e,
                },
                Err(e) => e,
            },
            Err(e) => format!("cannot read it: {e}"),
        };
        let mut kept = path.clone().into_os_string();
        kept.push(files::DAMAGED_SUFFIX);
        let kept = PathBuf::from(kept);
        let fate = match std::fs::rename(&path, &kept) {
            Ok(()) => format!("kept as {}", kept.display()),
            Err(e) => format!("could not be set aside ({e})"),
        };
        notes.push(format!("{}: {problem}; {fate}", path.display()));
    }
    (None, notes)
}

/// Where a resumed run starts: its checkpoint, and what was set aside to find it.
#[derive(Debug)]
pub struct ResumePoint {
    /// The checkpoint's step.
    pub step: u64,
    /// Its seal (`None`: a build that did not seal checkpoints), for the caller to check against
    /// the run's identity ([`Seal::verify`]).
    pub seal: Option<Seal>,
    /// The damaged checkpoints set aside on the way, one line each, for warnings.
    pub notes: Vec<String>,
}

/// Why a run directory cannot be resumed.
#[derive(Debug, thiserror::Error)]
pub enum ResumeRefused {
    /// Its last checkpoint is at its last step.
    #[error("{} is complete ({total_steps} steps): nothing to resume", dir.display())]
    Complete {
        /// The run directory.
        dir: PathBuf,
        /// The run's length.
        total_steps: u64,
    },
    /// No checkpoint at or before the logged actions is whole.
    #[error(
        "{} has no intact checkpoint to resume from (checkpoints at {steps:?}, {logged} actions logged in {}){}{}",
        dir.display(),
        dir.join(files::ACTIONS).display(),
        if set_aside.is_empty() { "" } else { "; set aside as damaged: " },
        set_aside.join("; ")
    )]
    NoCheckpoint {
        /// The run directory.
        dir: PathBuf,
        /// The checkpoints there were.
        steps: Vec<u64>,
        /// The length of the action log.
        logged: u64,
        /// The damaged ones set aside, one line each.
        set_aside: Vec<String>,
    },
    /// Shifts were injected while it ran: a resumed run would not apply them again.
    #[error(
        "{} had shifts injected while it ran: resuming such a run is not supported yet",
        dir.display()
    )]
    Injected {
        /// The run directory.
        dir: PathBuf,
    },
    /// A file the resume keeps or reads cannot be read.
    #[error(transparent)]
    Files(#[from] RunDirError),
}

/// The steps the action log of the run in `run_dir` holds (one byte per step).
pub fn logged_steps(run_dir: &Path) -> u64 {
    std::fs::metadata(run_dir.join(files::ACTIONS)).map_or(0, |m| m.len())
}

/// Decides where the run in `dir`, of `total_steps`, resumes: the newest whole checkpoint that
/// its action log covers (damaged newer ones set aside), or why it cannot resume (complete,
/// no whole checkpoint, shifts injected, a damaged `commands.csv`, `shifts.csv` or
/// `train.csv`). Decided before any node starts, so before the env rewrites the files it
/// replays. `whole` says whether a checkpoint's bytes are whole.
pub fn resume_point(
    dir: &Path,
    total_steps: u64,
    whole: impl Fn(&[u8]) -> Result<(), String>,
) -> Result<ResumePoint, ResumeRefused> {
    let steps = checkpoint_steps(dir);
    if steps.last() == Some(&total_steps) {
        return Err(ResumeRefused::Complete {
            dir: dir.to_path_buf(),
            total_steps,
        });
    }
    let logged = logged_steps(dir);
    let last = logged.min(total_steps.saturating_sub(1));
    let (found, notes) = newest_intact_checkpoint(dir, last, whole);
    let Some((step, seal)) = found else {
        return Err(ResumeRefused::NoCheckpoint {
            dir: dir.to_path_buf(),
            steps,
            logged,
            set_aside: notes,
        });
    };
    // Injected shifts are not replayed yet: a resumed run would miss them. Either file tells:
    // the scheduler's accepted commands, or the env's shifts that took effect (so a scheduler
    // killed before it logged its answer does not hide one). A file a crash left without its
    // header holds no row either; one that cannot be read refuses, as it cannot tell.
    let column_is = |file: &str, column: &str, value: &str| -> Result<bool, RunDirError> {
        let path = dir.join(file);
        if std::fs::metadata(&path).map_or(true, |m| m.len() == 0) {
            return Ok(false);
        }
        let table = CsvTable::read(&path)?;
        let [c] = table.columns([column])?;
        Ok(table.texts(c).any(|v| v == value))
    };
    if column_is(files::COMMANDS, "accepted", "1")?
        || column_is(files::SHIFTS, "source", "injected")?
    {
        return Err(ResumeRefused::Injected {
            dir: dir.to_path_buf(),
        });
    }
    // The learner keeps train.csv's rows before the checkpoint: read whole first, so a damaged
    // file refuses with its line.
    let train = dir.join(files::TRAIN);
    if std::fs::metadata(&train).is_ok_and(|m| m.len() > 0) {
        CsvTable::read(&train)?;
    }
    Ok(ResumePoint { step, seal, notes })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A checkpoint is whole here when it is not `b"torn"`.
    fn whole(bytes: &[u8]) -> Result<(), String> {
        if bytes == b"torn" {
            Err("checksum does not match".into())
        } else {
            Ok(())
        }
    }

    fn run_dir(name: &str, logged: u64, checkpoints: &[(u64, &[u8])]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("rundir-resume-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(files::ACTIONS), vec![0u8; logged as usize]).unwrap();
        for &(step, bytes) in checkpoints {
            // Older checkpoints than the newest two are removed by `save`: write them directly.
            std::fs::create_dir_all(dir.join(files::CHECKPOINTS)).unwrap();
            std::fs::write(checkpoint_path(&dir, step), bytes).unwrap();
        }
        dir
    }

    #[test]
    fn save_keeps_the_newest_two_and_steps_are_read_back_in_order() {
        let dir = run_dir("save", 0, &[]);
        for step in [2048, 4096, 6144] {
            save(&dir, b"ckpt", step).unwrap();
        }
        assert_eq!(checkpoint_steps(&dir), [4096, 6144]);
        assert!(
            !dir.join(files::CHECKPOINTS)
                .join(files::CHECKPOINT_PARTIAL)
                .exists()
        );
        std::fs::remove_dir_all(&dir).unwrap();
        // A run directory removed under a running run is not made again.
        assert!(matches!(
            save(&dir, b"ckpt", 8192),
            Err(RunDirError::Io { .. })
        ));
    }

    #[test]
    fn a_resume_takes_the_newest_whole_checkpoint_the_action_log_covers() {
        // The newest (6144) is beyond the 5000 logged actions; 4096 is torn and set aside.
        let dir = run_dir(
            "newest",
            5000,
            &[(2048, b"a"), (4096, b"torn"), (6144, b"b")],
        );
        let point = resume_point(&dir, 10_000, whole).unwrap();
        assert_eq!(point.step, 2048);
        assert!(
            point.seal.is_none(),
            "an unsealed checkpoint resumes without a seal"
        );
        assert_eq!(point.notes.len(), 1);
        assert!(point.notes[0].contains("learner-4096.ckpt: checksum does not match; kept as"));
        assert!(
            checkpoint_path(&dir, 4096)
                .with_extension("ckpt.damaged")
                .exists()
        );
        assert_eq!(checkpoint_steps(&dir), [2048, 6144]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_complete_run_a_run_without_a_whole_checkpoint_and_an_injected_one_are_refused() {
        let complete = run_dir("complete", 8192, &[(8192, b"a")]);
        let e = resume_point(&complete, 8192, whole).unwrap_err();
        assert!(
            matches!(
                e,
                ResumeRefused::Complete {
                    total_steps: 8192,
                    ..
                }
            ),
            "{e}"
        );
        assert!(
            e.to_string()
                .ends_with("is complete (8192 steps): nothing to resume")
        );
        std::fs::remove_dir_all(&complete).unwrap();

        let torn = run_dir("torn", 8192, &[(4096, b"torn")]);
        let e = resume_point(&torn, 10_000, whole).unwrap_err().to_string();
        assert!(
            e.contains("has no intact checkpoint to resume from (checkpoints at [4096], 8192 actions logged in")
                && e.contains("; set aside as damaged: ")
                && e.contains("learner-4096.ckpt: checksum does not match; kept as"),
            "{e}"
        );
        std::fs::remove_dir_all(&torn).unwrap();

        for (file, text) in [
            (
                files::COMMANDS,
                "request_id,kind,at_step,duration,accepted,effective_step,reason\nx,rotation,0,0,1,300,\n",
            ),
            (
                files::SHIFTS,
                "step,name,kind,intensity,source,request_id\n300,x,rotation,1,injected,x\n",
            ),
        ] {
            let dir = run_dir("injected", 8192, &[(4096, b"a")]);
            std::fs::write(dir.join(file), text).unwrap();
            let e = resume_point(&dir, 10_000, whole).unwrap_err();
            assert!(matches!(e, ResumeRefused::Injected { .. }), "{file}: {e}");
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }

    #[test]
    fn a_damaged_file_the_resume_reads_refuses_it_with_its_line() {
        let dir = run_dir("damaged", 8192, &[(4096, b"a")]);
        std::fs::write(dir.join(files::TRAIN), "policy_version,first_step\n0,0\n1").unwrap();
        let e = resume_point(&dir, 10_000, whole).unwrap_err();
        assert!(matches!(e, ResumeRefused::Files(_)), "{e}");
        assert!(e.to_string().contains("train.csv: line 3"), "{e}");
        // A commands.csv a crash left without its header holds no command: no refusal.
        std::fs::write(dir.join(files::TRAIN), "policy_version,first_step\n0,0\n").unwrap();
        std::fs::write(dir.join(files::COMMANDS), "").unwrap();
        assert_eq!(resume_point(&dir, 10_000, whole).unwrap().step, 4096);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
