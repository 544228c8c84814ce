//! Learner state to bytes and back: parameters, Adam's moments and step count, the RNG, the
//! update count, and for DQN the target network and the environment step.
//!
//! Format: `LLCKPT01`, a kind tag, fixed fields, length-prefixed float vectors, then an FNV-1a
//! checksum of everything before it, so a truncated or damaged file is an error that says so,
//! never a learner that silently starts from garbage. The replay buffer is not part of it.

use crate::dqn::Dqn;
use crate::nets::NetSpec;
use crate::ppo::Ppo;
use lifelong_nn::adam::Adam;
use lifelong_nn::params::Params;
use lifelong_numerics::rng::Xoshiro256PlusPlus;

const MAGIC: &[u8; 8] = b"LLCKPT01";

/// Why a checkpoint could not be read.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CheckpointError {
    /// Not a checkpoint, or of another format version.
    #[error("not a lifelong checkpoint (expected the magic bytes {expected:?})")]
    Magic {
        /// What the file should start with.
        expected: String,
    },
    /// The file ends early or its checksum does not match.
    #[error("checkpoint is truncated or damaged: {0}")]
    Damaged(String),
    /// A checkpoint of another algorithm or network.
    #[error("checkpoint does not fit this learner: {0}")]
    Mismatch(String),
}

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn floats(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn finish(mut self) -> Vec<u8> {
        let sum = fnv1a(&self.0);
        self.u64(sum);
        self.0
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn new(all: &'a [u8]) -> Result<Self, CheckpointError> {
        if all.len() < MAGIC.len() || &all[..MAGIC.len()] != MAGIC {
            return Err(CheckpointError::Magic {
                expected: String::from_utf8_lossy(MAGIC).into(),
            });
        }
        if all.len() < MAGIC.len() + 8 {
            return Err(CheckpointError::Damaged("no checksum".into()));
        }
        let (body, sum) = all.split_at(all.len() - 8);
        let sum = u64::from_le_bytes(sum.try_into().expect("8 bytes"));
        if fnv1a(body) != sum {
            return Err(CheckpointError::Damaged(format!(
                "checksum mismatch over {} bytes",
                body.len()
            )));
        }
        Ok(Reader {
            bytes: body,
            at: MAGIC.len(),
        })
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], CheckpointError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| {
            CheckpointError::Damaged(format!("needs {n} more bytes at offset {}", self.at))
        })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, CheckpointError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8")))
    }
    fn f64(&mut self) -> Result<f64, CheckpointError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn floats(&mut self, want: usize, what: &str) -> Result<Vec<f32>, CheckpointError> {
        let n = self.u64()? as usize;
        if n != want {
            return Err(CheckpointError::Mismatch(format!(
                "{what} has {n} values, this network {want}"
            )));
        }
        let raw = self.take(
            n.checked_mul(4)
                .ok_or_else(|| CheckpointError::Damaged(format!("{what} length {n}")))?,
        )?;
        Ok(raw
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4")))
            .collect())
    }
    fn done(&self) -> Result<(), CheckpointError> {
        if self.at == self.bytes.len() {
            Ok(())
        } else {
            Err(CheckpointError::Damaged(format!(
                "{} unexpected trailing bytes",
                self.bytes.len() - self.at
            )))
        }
    }
}

/// The checkpoint of the uniform-random learner, which has no state: it only marks a rollout
/// boundary a resume may start from, in the format of the others so that `--resume` can check
/// it as it checks them. (Runs before this version wrote the bare bytes `random`: [`verify`]
/// takes those too.)
pub fn random_marker() -> Vec<u8> {
    let mut w = Writer(MAGIC.to_vec());
    w.u64(RANDOM);
    w.finish()
}

/// What an older version wrote as the random learner's checkpoint.
const OLD_RANDOM_MARKER: &[u8] = b"random";

/// Whether `bytes` are a whole checkpoint (magic bytes and checksum), without a learner to
/// load it into: what `--resume` asks before it touches anything else of the run.
pub fn verify(bytes: &[u8]) -> Result<(), CheckpointError> {
    if bytes == OLD_RANDOM_MARKER {
        return Ok(());
    }
    Reader::new(bytes).map(|_| ())
}

const RANDOM: u64 = 0;
const PPO: u64 = 1;
const DQN: u64 = 2;

fn write_common(
    w: &mut Writer,
    kind: u64,
    params: &Params,
    adam: &Adam,
    rng: &Xoshiro256PlusPlus,
    updates: u64,
) {
    w.0.extend_from_slice(MAGIC);
    w.u64(kind);
    w.u64(updates);
    w.u64(adam.steps);
    w.f64(adam.lr);
    w.f64(adam.eps);
    for s in rng.state() {
        w.u64(s);
    }
    w.floats(&params.values);
    w.floats(&adam.m);
    w.floats(&adam.v);
}

struct Common {
    updates: u64,
    params: Vec<f32>,
    adam: Adam,
    rng: Xoshiro256PlusPlus,
}

fn read_common(r: &mut Reader<'_>, kind: u64, net: &NetSpec) -> Result<Common, CheckpointError> {
    let k = r.u64()?;
    if k != kind {
        let name = |k| match k {
            PPO => "ppo".to_string(),
            DQN => "dqn".to_string(),
            other => format!("kind {other}"),
        };
        return Err(CheckpointError::Mismatch(format!(
            "a {} checkpoint where {} was expected",
            name(k),
            name(kind)
        )));
    }
    let updates = r.u64()?;
    let steps = r.u64()?;
    let (lr, eps) = (r.f64()?, r.f64()?);
    let state = [r.u64()?, r.u64()?, r.u64()?, r.u64()?];
    if state == [0; 4] {
        return Err(CheckpointError::Damaged("all-zero RNG state".into()));
    }
    let n: usize = net.layout().iter().map(|p| p.len()).sum();
    let params = r.floats(n, "parameters")?;
    let mut adam = Adam::new(n, lr, eps);
    adam.steps = steps;
    adam.m = r.floats(n, "Adam first moments")?;
    adam.v = r.floats(n, "Adam second moments")?;
    Ok(Common {
        updates,
        params,
        adam,
        rng: Xoshiro256PlusPlus::from_state(state),
    })
}

/// A PPO learner's state as bytes.
pub fn save_ppo(ppo: &Ppo) -> Vec<u8> {
    let mut w = Writer(Vec::new());
    write_common(&mut w, PPO, &ppo.params, &ppo.adam, &ppo.rng, ppo.updates);
    w.finish()
}

/// Restores a PPO learner's state into `ppo` (same config and network).
pub fn load_ppo(ppo: &mut Ppo, bytes: &[u8]) -> Result<(), CheckpointError> {
    let mut r = Reader::new(bytes)?;
    let c = read_common(&mut r, PPO, &ppo.net)?;
    r.done()?;
    ppo.params.values = c.params;
    ppo.adam = c.adam;
    ppo.rng = c.rng;
    ppo.updates = c.updates;
    Ok(())
}

/// A DQN learner's state as bytes (without its replay buffer).
pub fn save_dqn(dqn: &Dqn) -> Vec<u8> {
    let mut w = Writer(Vec::new());
    write_common(&mut w, DQN, &dqn.params, &dqn.adam, &dqn.rng, dqn.updates);
    w.u64(dqn.steps);
    w.floats(&dqn.target.values);
    w.finish()
}

/// Restores a DQN learner's state into `dqn` (same config and network); its replay buffer is
/// left as it is.
pub fn load_dqn(dqn: &mut Dqn, bytes: &[u8]) -> Result<(), CheckpointError> {
    let mut r = Reader::new(bytes)?;
    let c = read_common(&mut r, DQN, &dqn.net)?;
    let steps = r.u64()?;
    let target = r.floats(c.params.len(), "target parameters")?;
    r.done()?;
    dqn.params.values = c.params;
    dqn.adam = c.adam;
    dqn.rng = c.rng;
    dqn.updates = c.updates;
    dqn.steps = steps;
    dqn.target.values = target;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::{Body, Head};
    use crate::ppo::Rollout;
    use lifelong_config::algorithm::{DqnConfig, PpoConfig};

    fn small_ppo() -> Ppo {
        let net = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::ActorCritic,
            n_actions: 2,
            input_scaling: crate::nets::InputScaling::AsIs,
            memory: None,
        };
        let config = PpoConfig {
            n_steps: 64,
            n_epochs: 2,
            ..Default::default()
        };
        Ppo::new(config, net, 3)
    }

    #[test]
    fn the_random_learners_marker_verifies_and_a_cut_one_does_not() {
        let marker = random_marker();
        assert_eq!(&marker[..8], b"LLCKPT01");
        assert_eq!(verify(&marker), Ok(()));
        assert_eq!(
            verify(b"random"),
            Ok(()),
            "as runs before this version wrote it"
        );
        assert!(matches!(
            verify(&marker[..marker.len() - 1]),
            Err(CheckpointError::Damaged(_))
        ));
    }

    fn rollout(seed: u64) -> (Vec<f32>, Vec<u32>, Vec<f32>, Vec<u8>) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let obs = (0..65 * 4).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        let actions = (0..64).map(|_| rng.below(2) as u32).collect();
        let rewards = (0..64).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        (obs, actions, rewards, vec![0; 64])
    }

    fn learn(ppo: &mut Ppo, seed: u64) {
        let (o, a, r, d) = rollout(seed);
        ppo.learn(&Rollout {
            first_step: 0,
            obs: &o,
            actions: &a,
            rewards: &r,
            dones: &d,
        });
    }

    #[test]
    fn a_restored_ppo_learner_continues_exactly() {
        let mut a = small_ppo();
        learn(&mut a, 1);
        let bytes = save_ppo(&a);
        let mut b = small_ppo();
        load_ppo(&mut b, &bytes).unwrap();
        learn(&mut a, 2);
        learn(&mut b, 2);
        assert_eq!(a.params, b.params);
        assert_eq!(a.adam, b.adam);
        assert_eq!(a.updates, 2);
        assert_eq!(b.updates, 2);
    }

    #[test]
    fn truncated_damaged_or_foreign_checkpoints_are_refused() {
        let mut a = small_ppo();
        learn(&mut a, 1);
        let bytes = save_ppo(&a);
        let mut b = small_ppo();
        let e = load_ppo(&mut b, &bytes[..bytes.len() / 2]).unwrap_err();
        assert!(matches!(e, CheckpointError::Damaged(_)), "{e}");
        let mut flipped = bytes.clone();
        flipped[100] ^= 1;
        assert!(matches!(
            load_ppo(&mut b, &flipped),
            Err(CheckpointError::Damaged(_))
        ));
        assert!(matches!(
            load_ppo(&mut b, b"hello"),
            Err(CheckpointError::Magic { .. })
        ));
        // Nothing was changed by the refused loads.
        assert_eq!(b.params, small_ppo().params);
        // A DQN learner does not take a PPO checkpoint.
        let net = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::Q,
            n_actions: 2,
            input_scaling: crate::nets::InputScaling::AsIs,
            memory: None,
        };
        let mut d = Dqn::new(
            DqnConfig {
                buffer_size: 10,
                ..Default::default()
            },
            net,
            crate::replay::ObsStorage::F32,
            1,
        );
        let e = load_dqn(&mut d, &bytes).unwrap_err();
        assert!(e.to_string().contains("a ppo checkpoint"), "{e}");
        let again = save_dqn(&d);
        let mut d2 = d.clone();
        d2.steps = 5;
        load_dqn(&mut d2, &again).unwrap();
        assert_eq!(d2.steps, 0);
        assert_eq!(d2.target, d.target);
    }
}
