//! What a checkpoint vouches for, so that `--resume` can tell a run directory whose parts belong
//! together from one that was edited, mixed with another run's files or damaged where no
//! checksum of its own would notice.
//!
//! Each learner checkpoint is wrapped in a [`Seal`]: the run's identity (its resolved config,
//! seed and length), the step it was taken at, how many actions the learner had taken in by then
//! and their running checksum ([`ActionDigest`], over the bytes `actions.u8` holds), and how many
//! rows `train.csv` had. [`Seal::verify`] checks a run directory against it before a resume
//! touches any file, and refuses with the file, the field and what differed:
//!
//! - a checkpoint renamed or swapped with another (its step is not its name's);
//! - a checkpoint of another run copied in (another seed, length or config);
//! - `config.resolved.json` edited after the run started (a field's value is not the one the
//!   run was learning under);
//! - `actions.u8` changed before the checkpoint's step (the replay would act otherwise);
//! - `train.csv` short of the rows the checkpoint covers (rows lost by a crash).
//!
//! ```
//! use lifelong_rundir::seal::{ActionDigest, Seal};
//! let mut actions = ActionDigest::default();
//! actions.push(&[0, 2, 1]);
//! let seal = Seal {
//!     step: 3,
//!     seed: 1,
//!     total_steps: 10,
//!     config: serde_json::json!({"name": "demo"}),
//!     actions,
//!     train_rows: 0,
//! };
//! let file = seal.wrap(b"the learner's bytes");
//! let (opened, inner) = Seal::open(&file).unwrap();
//! assert_eq!(opened.as_ref(), Some(&seal));
//! assert_eq!(inner, b"the learner's bytes");
//! # Ok::<(), lifelong_rundir::RunDirError>(())
//! ```

use crate::{RunDirError, files};
use serde_json::Value;
use std::path::Path;

/// The first line of a sealed checkpoint; the seal's JSON is the second.
const HEADER: &[u8] = b"LIFELONG-SEAL 1\n";

/// The running FNV-1a (64-bit) checksum of an action log's bytes, and how many it has taken in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActionDigest {
    /// Actions taken in.
    pub len: u64,
    /// Their checksum so far.
    pub fnv1a64: u64,
}

impl Default for ActionDigest {
    fn default() -> Self {
        ActionDigest {
            len: 0,
            fnv1a64: 0xcbf2_9ce4_8422_2325,
        }
    }
}

impl ActionDigest {
    /// Takes in the next actions, as the action log stores them (one byte each).
    pub fn push(&mut self, actions: &[u8]) {
        self.len += actions.len() as u64;
        self.fnv1a64 = actions.iter().fold(self.fnv1a64, |h, &b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        });
    }

    /// The digest of `actions`.
    pub fn of(actions: &[u8]) -> Self {
        let mut d = ActionDigest::default();
        d.push(actions);
        d
    }
}

/// What a checkpoint vouches for (see the module's documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct Seal {
    /// The step the checkpoint was taken at (its file is named after it).
    pub step: u64,
    /// The run's seed.
    pub seed: u64,
    /// The run's length in steps.
    pub total_steps: u64,
    /// The resolved config the run learned under (as `config.resolved.json` holds it, without
    /// its `run` section).
    pub config: Value,
    /// The actions the learner had taken in by then.
    pub actions: ActionDigest,
    /// The rows `train.csv` had when the checkpoint was written: the ones a resume keeps.
    pub train_rows: u64,
}

/// Who a run is, as `config.resolved.json` says now: what [`Seal::verify`] compares with.
#[derive(Debug, Clone, Copy)]
pub struct RunIdentity<'a> {
    /// The resolved config, without the `run` section.
    pub config: &'a Value,
    /// The seed.
    pub seed: u64,
    /// The length in steps.
    pub total_steps: u64,
}

impl Seal {
    /// The file of a sealed checkpoint: the header line, the seal as one line of JSON, then the
    /// learner's own bytes (which carry their own checksum).
    pub fn wrap(&self, checkpoint: &[u8]) -> Vec<u8> {
        let json = serde_json::json!({
            "step": self.step,
            "seed": self.seed,
            "total_steps": self.total_steps,
            "config": self.config,
            "actions": {"len": self.actions.len, "fnv1a64": format!("{:016x}", self.actions.fnv1a64)},
            "train_rows": self.train_rows,
        });
        let mut out = HEADER.to_vec();
        out.extend_from_slice(json.to_string().as_bytes());
        out.push(b'\n');
        out.extend_from_slice(checkpoint);
        out
    }

    /// The seal of a checkpoint file and the learner's bytes inside it. A checkpoint written
    /// before checkpoints were sealed has no seal (`None`) and is all learner bytes; a seal
    /// that does not parse is an error (the file is damaged).
    pub fn open(bytes: &[u8]) -> Result<(Option<Seal>, &[u8]), String> {
        let Some(rest) = bytes.strip_prefix(HEADER) else {
            return Ok((None, bytes));
        };
        let end = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or("the seal's line is cut short")?;
        let json: Value = serde_json::from_slice(&rest[..end])
            .map_err(|e| format!("the seal is not JSON: {e}"))?;
        let number = |v: &Value, key: &str| {
            v.get(key)
                .and_then(Value::as_u64)
                .ok_or_else(|| format!("the seal's {key} is missing or not a whole number"))
        };
        let actions = json.get("actions").ok_or("the seal has no actions")?;
        let fnv1a64 = actions
            .get("fnv1a64")
            .and_then(Value::as_str)
            .and_then(|h| u64::from_str_radix(h, 16).ok())
            .ok_or("the seal's actions.fnv1a64 is not a hexadecimal checksum")?;
        let seal = Seal {
            step: number(&json, "step")?,
            seed: number(&json, "seed")?,
            total_steps: number(&json, "total_steps")?,
            config: json
                .get("config")
                .cloned()
                .ok_or("the seal has no config")?,
            actions: ActionDigest {
                len: number(actions, "len")?,
                fnv1a64,
            },
            train_rows: number(&json, "train_rows")?,
        };
        Ok((Some(seal), &rest[end + 1..]))
    }

    /// Checks the run directory `run_dir` against this seal, the seal of the checkpoint file
    /// `checkpoint` (named for step `step`): the identity `config.resolved.json` gives now, the
    /// first actions of `actions.u8`, and the rows of `train.csv`. Reads, never writes.
    pub fn verify(
        &self,
        run_dir: &Path,
        checkpoint: &Path,
        step: u64,
        now: RunIdentity<'_>,
    ) -> Result<(), RunDirError> {
        let name = checkpoint
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let at = |path: &Path, reason: String| RunDirError::Format {
            path: path.to_path_buf(),
            reason,
        };
        if self.step != step {
            return Err(at(
                checkpoint,
                format!(
                    "holds the learner at step {}, not at the step {step} its name says: renamed, or swapped with another checkpoint",
                    self.step
                ),
            ));
        }
        let resolved = run_dir.join(files::CONFIG_RESOLVED);
        for (field, sealed, now) in [
            ("run.seed", self.seed, now.seed),
            ("run.total_steps", self.total_steps, now.total_steps),
        ] {
            if sealed != now {
                return Err(at(
                    &resolved,
                    format!(
                        "{field} is {now}, but the checkpoint {name} was written by a run with {sealed}: a checkpoint of another run, or an edited config"
                    ),
                ));
            }
        }
        if let Some((field, sealed, now)) = first_difference(&self.config, now.config, "") {
            return Err(at(
                &resolved,
                format!(
                    "{field} is {now}, but the run learned under {sealed} up to its checkpoint {name}: the config was edited after the run started, or the checkpoint is another run's"
                ),
            ));
        }
        let log = run_dir.join(files::ACTIONS);
        let actions = std::fs::read(&log).map_err(crate::io(&log))?;
        let Some(first) = actions.get(..self.actions.len as usize) else {
            return Err(at(
                &log,
                format!(
                    "holds {} actions, but the checkpoint {name} was written after {}",
                    actions.len(),
                    self.actions.len
                ),
            ));
        };
        let digest = ActionDigest::of(first);
        if digest != self.actions {
            return Err(at(
                &log,
                format!(
                    "its first {} actions are not those the checkpoint {name} was written after (checksum {:016x}, expected {:016x}): the action log was changed",
                    self.actions.len, digest.fnv1a64, self.actions.fnv1a64
                ),
            ));
        }
        let train = run_dir.join(files::TRAIN);
        let rows = if self.train_rows == 0 && !train.exists() {
            0
        } else {
            crate::CsvTable::read(&train)?.len() as u64
        };
        if rows < self.train_rows {
            return Err(at(
                &train,
                format!(
                    "holds {rows} rows, but the checkpoint {name} was written after {}: rows were lost",
                    self.train_rows
                ),
            ));
        }
        Ok(())
    }
}

/// The first field (a dotted path) whose value differs between `sealed` and `now`, with both
/// values. A field `sealed` lacks is a setting added by a later build, whose default keeps the
/// earlier behaviour: not a difference.
fn first_difference(sealed: &Value, now: &Value, path: &str) -> Option<(String, String, String)> {
    let join = |key: &str| {
        if path.is_empty() {
            key.to_string()
        } else {
            format!("{path}.{key}")
        }
    };
    match (sealed, now) {
        (Value::Object(a), Value::Object(b)) => a.iter().find_map(|(key, va)| match b.get(key) {
            Some(vb) => first_difference(va, vb, &join(key)),
            None => Some((join(key), va.to_string(), "missing".into())),
        }),
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => a
            .iter()
            .zip(b)
            .enumerate()
            .find_map(|(i, (va, vb))| first_difference(va, vb, &format!("{path}[{i}]"))),
        (a, b) if a == b => None,
        (a, b) => Some((path.to_string(), a.to_string(), b.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::scratch;

    fn sealed_run(name: &str) -> (std::path::PathBuf, Seal) {
        let dir = scratch(name);
        let actions = [0u8, 1, 2, 1, 0, 2];
        std::fs::write(dir.join(files::ACTIONS), actions).unwrap();
        std::fs::write(dir.join(files::TRAIN), "step,loss\n0,0.5\n2,0.25\n4,0.1\n").unwrap();
        let seal = Seal {
            step: 4,
            seed: 1,
            total_steps: 6,
            config: serde_json::json!({"algorithm": {"learning_rate": 0.0003, "n_steps": 2}, "shifts": [{"kind": "rotation"}]}),
            actions: ActionDigest::of(&actions[..4]),
            train_rows: 2,
        };
        (dir, seal)
    }

    #[test]
    fn the_fnv1a_digest_is_the_published_one_and_runs_on_across_pushes() {
        // FNV-1a 64 of "a" is 0xaf63dc4c8601ec8c (the FNV authors' test vectors).
        assert_eq!(ActionDigest::of(b"a").fnv1a64, 0xaf63_dc4c_8601_ec8c);
        let mut d = ActionDigest::default();
        d.push(b"foo");
        d.push(b"bar");
        assert_eq!(d, ActionDigest::of(b"foobar"));
        assert_eq!(d.fnv1a64, 0x8594_4171_f739_67e8);
        assert_eq!(d.len, 6);
    }

    #[test]
    fn an_unsealed_checkpoint_opens_as_it_is_and_a_cut_seal_is_an_error() {
        let (_, seal) = sealed_run("seal-open");
        assert_eq!(
            Seal::open(b"LLCKPT01...").unwrap(),
            (None, &b"LLCKPT01..."[..])
        );
        let file = seal.wrap(b"LLCKPT01");
        let cut = &file[..HEADER.len() + 10];
        assert_eq!(Seal::open(cut).unwrap_err(), "the seal's line is cut short");
        let mut bad = file.clone();
        bad[HEADER.len()] = b'x';
        assert!(
            Seal::open(&bad)
                .unwrap_err()
                .starts_with("the seal is not JSON")
        );
    }

    #[test]
    fn a_run_directory_that_belongs_to_its_checkpoint_passes_and_each_mismatch_is_named() {
        let (dir, seal) = sealed_run("seal-verify");
        let ckpt = dir.join("learner-4.ckpt");
        let config = seal.config.clone();
        let now = RunIdentity {
            config: &config,
            seed: 1,
            total_steps: 6,
        };
        seal.verify(&dir, &ckpt, 4, now).unwrap();
        // Actions after the checkpoint's step are not its business; train rows beyond its
        // count are the rows of the rollouts after it.
        std::fs::write(dir.join(files::ACTIONS), [0u8, 1, 2, 1, 2, 2, 2]).unwrap();
        seal.verify(&dir, &ckpt, 4, now).unwrap();

        let err = |step: u64, now: RunIdentity<'_>| {
            seal.verify(&dir, &ckpt, step, now).unwrap_err().to_string()
        };
        let e = err(8, now);
        assert!(
            e.contains("learner-4.ckpt: holds the learner at step 4, not at the step 8"),
            "{e}"
        );
        let e = err(4, RunIdentity { seed: 2, ..now });
        assert!(
            e.contains("config.resolved.json: run.seed is 2, but the checkpoint learner-4.ckpt was written by a run with 1"),
            "{e}"
        );
        let edited = serde_json::json!({"algorithm": {"learning_rate": 0.5, "n_steps": 2}, "shifts": [{"kind": "rotation"}]});
        let e = err(
            4,
            RunIdentity {
                config: &edited,
                ..now
            },
        );
        assert!(
            e.contains("config.resolved.json: algorithm.learning_rate is 0.5, but the run learned under 0.0003"),
            "{e}"
        );
        let edited = serde_json::json!({"algorithm": {"learning_rate": 0.0003, "n_steps": 2}, "shifts": [{"kind": "swap"}]});
        let e = err(
            4,
            RunIdentity {
                config: &edited,
                ..now
            },
        );
        assert!(e.contains("shifts[0].kind is \"swap\""), "{e}");
        // A setting a later build added is not a difference.
        let added = serde_json::json!({"algorithm": {"learning_rate": 0.0003, "n_steps": 2, "new": 1}, "shifts": [{"kind": "rotation"}]});
        seal.verify(
            &dir,
            &ckpt,
            4,
            RunIdentity {
                config: &added,
                ..now
            },
        )
        .unwrap();

        // One action flipped before the checkpoint's step.
        std::fs::write(dir.join(files::ACTIONS), [0u8, 1, 1, 1, 0, 2]).unwrap();
        let e = err(4, now);
        assert!(
            e.contains("actions.u8: its first 4 actions are not those the checkpoint learner-4.ckpt was written after"),
            "{e}"
        );
        std::fs::write(dir.join(files::ACTIONS), [0u8, 1, 2]).unwrap();
        assert!(err(4, now).contains(
            "actions.u8: holds 3 actions, but the checkpoint learner-4.ckpt was written after 4"
        ));
        std::fs::write(dir.join(files::ACTIONS), [0u8, 1, 2, 1]).unwrap();
        // train.csv of fewer rows than the checkpoint covers.
        std::fs::write(dir.join(files::TRAIN), "step,loss\n0,0.5\n").unwrap();
        let e = err(4, now);
        assert!(
            e.contains("train.csv: holds 1 rows, but the checkpoint learner-4.ckpt was written after 2: rows were lost"),
            "{e}"
        );
    }
}
