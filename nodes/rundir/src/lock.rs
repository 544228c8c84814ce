//! One launcher per run directory.
//!
//! The lock is an advisory `flock` on `run.lock` in the directory, held by the launcher's open
//! file: the kernel lets it go when the process ends, however it ends (kill -9 included), so a
//! killed run never leaves a directory locked for good and `--resume` needs no clean-up.

use crate::{RunDirError, files, io};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock of a run directory, held until dropped (or the process ends).
#[derive(Debug)]
pub struct RunLock {
    dir: PathBuf,
    file: File,
}

impl RunLock {
    /// Takes the lock of `dir` (which must exist) and writes who holds it into the lock file.
    /// Refused with [`RunDirError::Locked`] while another process holds it.
    pub fn acquire(dir: &Path, holder: &str) -> Result<Self, RunDirError> {
        let path = dir.join(files::LOCK);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io(&path))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                return Err(RunDirError::Locked {
                    dir: dir.to_path_buf(),
                    holder: match text.trim() {
                        "" => "a launcher that has not said who it is yet".into(),
                        t => t.to_string(),
                    },
                });
            }
            Err(TryLockError::Error(reason)) => return Err(RunDirError::Io { path, reason }),
        }
        file.set_len(0).map_err(io(&path))?;
        file.rewind().map_err(io(&path))?;
        file.write_all(holder.as_bytes()).map_err(io(&path))?;
        file.flush().map_err(io(&path))?;
        Ok(RunLock {
            dir: dir.to_path_buf(),
            file,
        })
    }

    /// Whether a live process holds the lock of `dir`, and if so who (what it wrote). A
    /// directory without a lock file is free.
    pub fn holder(dir: &Path) -> Result<Option<String>, RunDirError> {
        let path = dir.join(files::LOCK);
        let mut file = match File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(reason) => return Err(RunDirError::Io { path, reason }),
        };
        match file.try_lock_shared() {
            Ok(()) => Ok(None),
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                Ok(Some(text.trim().to_string()))
            }
            Err(TryLockError::Error(reason)) => Err(RunDirError::Io { path, reason }),
        }
    }

    /// Whether the directory locked is still where it was: its lock file is the file this lock
    /// holds. A directory removed (`rm -rf`) or replaced by another while the run went on is
    /// [`RunDirError::Vanished`]: the run's files are gone, and nothing may be written into
    /// whatever is at that path now as if they were not.
    pub fn still_in_place(&self) -> Result<(), RunDirError> {
        use std::os::unix::fs::MetadataExt;
        let held = self.file.metadata().ok();
        let at_path = std::fs::metadata(self.dir.join(files::LOCK)).ok();
        match (held, at_path) {
            (Some(h), Some(p)) if h.nlink() > 0 && (h.dev(), h.ino()) == (p.dev(), p.ino()) => {
                Ok(())
            }
            _ => Err(RunDirError::Vanished {
                dir: self.dir.clone(),
            }),
        }
    }

    /// The directory locked.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_and_told_who_holds_it_until_the_first_lets_go() {
        let dir = crate::tests::scratch("lock");
        assert_eq!(RunLock::holder(&dir).unwrap(), None);
        let first = RunLock::acquire(&dir, "lifelong run, pid 1").unwrap();
        // flock locks belong to the open file: a second open in the same process is refused
        // as another process would be.
        let e = RunLock::acquire(&dir, "pid 2").unwrap_err();
        assert!(
            matches!(&e, RunDirError::Locked { holder, .. } if holder == "lifelong run, pid 1"),
            "{e}"
        );
        assert!(
            e.to_string()
                .contains("is in use by a run that is still going")
        );
        assert_eq!(
            RunLock::holder(&dir).unwrap().as_deref(),
            Some("lifelong run, pid 1")
        );
        first.still_in_place().unwrap();
        drop(first);
        assert_eq!(RunLock::holder(&dir).unwrap(), None);
        let second = RunLock::acquire(&dir, "pid 2").unwrap();
        assert_eq!(second.dir(), dir);
        assert_eq!(
            std::fs::read_to_string(dir.join(files::LOCK)).unwrap(),
            "pid 2"
        );
    }

    #[test]
    fn a_directory_removed_or_replaced_under_its_lock_is_said_to_have_vanished() {
        let dir = crate::tests::scratch("vanish");
        let lock = RunLock::acquire(&dir, "pid 1").unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let e = lock.still_in_place().unwrap_err().to_string();
        assert!(
            e.contains("was removed or replaced while the run went on"),
            "{e}"
        );
        // A new directory of the same name, even with a lock file, is not the run's.
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(files::LOCK), "pid 1").unwrap();
        assert!(lock.still_in_place().is_err());
    }
}
