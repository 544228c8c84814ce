//! The learner's checkpoint files in a run directory: `checkpoints/learner-<step>.ckpt`, written
//! atomically, the newest two kept, and the newest whole one found for `--resume`.

use crate::run::NodeError;
use lifelong_learner::checkpoint;
use lifelong_rundir::files;
use lifelong_rundir::seal::Seal;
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

/// The newest checkpoint at or before `last` whose file is whole (its seal, if it has one, and the
/// learner's magic bytes and checksum): what a resumed run can start from, with its seal (`None`
/// for a checkpoint of a build that did not seal them). A damaged one is renamed
/// `learner-<step>.ckpt.damaged` (kept, and no longer a candidate) and named in the returned
/// notes, and the one before it is tried.
pub fn newest_intact_checkpoint(
    run_dir: &Path,
    last: u64,
) -> (Option<(u64, Option<Seal>)>, Vec<String>) {
    let mut notes = Vec::new();
    for step in checkpoint_steps(run_dir).into_iter().rev() {
        if step > last {
            continue;
        }
        let path = checkpoint_path(run_dir, step);
        let problem = match std::fs::read(&path) {
            Ok(bytes) => match Seal::open(&bytes) {
                Ok((seal, inner)) => match checkpoint::verify(inner) {
                    Ok(()) => return (Some((step, seal)), notes),
                    Err(e) => e.to_string(),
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

/// Writes the checkpoint at `step` atomically (a reader never sees half a file) and keeps the
/// one before it, in case the action log of the newest is not complete.
pub fn save(run_dir: &Path, bytes: &[u8], step: u64) -> Result<(), NodeError> {
    let dir = run_dir.join(files::CHECKPOINTS);
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| NodeError::Io { path, source }
    };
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
    tracing::debug!(step, "checkpoint written: {}", path.display());
    Ok(())
}
