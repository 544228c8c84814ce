//! The messages on a run's links, in one place for the wiring. Each type lives with the crate
//! that owns it: the actor's and the learner's in [`lifelong_learner::messages`], the scheduler's
//! link to the world in [`lifelong_shift::control`]. What every link message must do whatever its
//! home (round trip, and take any bytes a peer process writes as a message or an error, over a
//! real shared-memory link too) is tested here, where the links are.

pub use lifelong_learner::messages::{ActionMsg, IntrinsicMsg, PolicyMsg, RolloutMsg, StepMsg};
pub use lifelong_shift::control::ControlMsg;

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_bus::wire::{Decoder, Encoder, Wire, WireError};
    use lifelong_learner::{AgentPolicy, Body, Epsilon, Head, InputScaling, NetSpec, Selection};
    use lifelong_msgs::ShiftCommand;

    fn round_trip<T: Wire + PartialEq + std::fmt::Debug>(m: T) {
        let bytes = m.to_bytes();
        assert_eq!(bytes.len(), m.encoded_len());
        assert_eq!(T::from_bytes(&bytes).unwrap(), m);
        for cut in [0, 1, bytes.len() / 2, bytes.len().saturating_sub(1)] {
            if cut < bytes.len() {
                assert!(
                    T::from_bytes(&bytes[..cut]).is_err(),
                    "a {cut}-byte prefix decoded"
                );
            }
        }
        no_mutation_panics::<T>(&bytes);
    }

    /// The bytes a peer process could put on a link, made from a message's valid encoding: cut
    /// short, with bits flipped, with a length prefix made huge, with garbage behind it, or
    /// random; 2000 of them, the same for the same encoding length.
    fn mutations(valid: &[u8]) -> impl Iterator<Item = Vec<u8>> + '_ {
        let mut g = lifelong_numerics::rng::SplitMix64::new(valid.len() as u64);
        (0..2000).map(move |case| {
            let mut below = |n: usize| (g.next_u64() % n.max(1) as u64) as usize;
            let mut b = valid.to_vec();
            match case % 5 {
                0 => b.truncate(below(b.len() + 1)),
                1 => {
                    for _ in 0..1 + below(4) {
                        let i = below(b.len());
                        if i < b.len() {
                            b[i] ^= 1 << below(8);
                        }
                    }
                }
                2 => {
                    // Every field is 8-byte aligned or follows one: a u64 at any offset is a
                    // length prefix somewhere.
                    if b.len() >= 8 {
                        let at = below(b.len() - 7);
                        let huge = u64::MAX - below(1 << 20) as u64;
                        b[at..at + 8].copy_from_slice(&huge.to_le_bytes());
                    }
                }
                3 => b.extend((0..1 + below(64)).map(|_| below(256) as u8)),
                _ => b = (0..below(256)).map(|_| below(256) as u8).collect(),
            }
            b
        })
    }

    /// A property over [`mutations`]: decoding gives a message or an error, never a panic or an
    /// abort, and a message that decodes encodes to bytes that decode to it again.
    fn no_mutation_panics<T: Wire + PartialEq + std::fmt::Debug>(valid: &[u8]) {
        for (case, b) in mutations(valid).enumerate() {
            if let Ok(m) = T::from_bytes(&b) {
                // Not always the same bytes (CDR padding inside a control message is not read),
                // but a fixed point: the message's encoding decodes to the same encoding.
                let once = m.to_bytes();
                let twice = T::from_bytes(&once)
                    .unwrap_or_else(|e| {
                        panic!("case {case}: {m:?} re-encoded does not decode: {e}")
                    })
                    .to_bytes();
                assert_eq!(once, twice, "case {case}: {m:?}");
            }
        }
    }

    fn a_rollout() -> RolloutMsg {
        RolloutMsg {
            first_step: 2048,
            obs_len: 2,
            obs: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            actions: vec![0, 1],
            rewards: vec![0.5, -0.5],
            dones: vec![0, 1],
            policy_version: 3,
            last: true,
        }
    }

    fn an_injection() -> ControlMsg {
        ControlMsg::Inject(ShiftCommand {
            request_id: "x".into(),
            shift: lifelong_msgs::ShiftSpec::rotation(90),
            ..Default::default()
        })
    }

    #[test]
    fn every_link_message_round_trips_and_truncation_is_an_error() {
        round_trip(StepMsg {
            step: 7,
            obs: vec![0.0, 1.0, 0.5],
            reward: -1.0,
            horizon_end: true,
            last: false,
            replay_action: None,
        });
        round_trip(StepMsg {
            step: 8,
            obs: vec![1.0],
            reward: 0.0,
            horizon_end: false,
            last: false,
            replay_action: Some(2),
        });
        round_trip(PolicyMsg {
            version: 3,
            policy: None,
        });
        round_trip(ActionMsg { step: 9, action: 2 });
        round_trip(IntrinsicMsg {
            first_step: 4096,
            state: vec![0.5, 1.5],
            reward: vec![],
        });
        round_trip(IntrinsicMsg {
            first_step: 0,
            state: vec![0.5, 1.5],
            reward: vec![0.25, 2.0],
        });
        round_trip(a_rollout());
        round_trip(PolicyMsg {
            version: 4,
            policy: Some(AgentPolicy::Random { seed: 99 }),
        });
        let net = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::Q,
            n_actions: 2,
            input_scaling: InputScaling::AsIs,
            memory: None,
        };
        let n: usize = net.layout().iter().map(|p| p.len()).sum();
        for selection in [
            Selection::Sample,
            Selection::EpsilonGreedy {
                epsilon: Epsilon::Linear {
                    initial: 1.0,
                    last: 0.05,
                    fraction: 0.1,
                    total_steps: 1000,
                },
                learning_starts: 50,
            },
            Selection::EpsilonGreedy {
                epsilon: Epsilon::Informed {
                    period: 500,
                    last: 0.05,
                },
                learning_starts: 0,
            },
            Selection::Softmax {
                temperature: 0.1,
                learning_starts: 7,
            },
        ] {
            round_trip(PolicyMsg {
                version: 5,
                policy: Some(AgentPolicy::Net {
                    net,
                    selection,
                    params: (0..n).map(|i| i as f32).collect(),
                    by_hand: false,
                }),
            });
        }
        // Every input scaling: 255 keeps its one-word tag, other divisors carry theirs.
        let cnn = NetSpec {
            body: Body::Cnn { side: 11 },
            head: Head::ActorCritic,
            n_actions: 3,
            input_scaling: InputScaling::AsIs,
            memory: None,
        };
        let n_cnn: usize = cnn.layout().iter().map(|p| p.len()).sum();
        for input_scaling in [
            InputScaling::DividedBy(255),
            InputScaling::DividedBy(16),
            InputScaling::DividedBy(65_535),
        ] {
            round_trip(PolicyMsg {
                version: 6,
                policy: Some(AgentPolicy::Net {
                    net: NetSpec {
                        input_scaling,
                        memory: None,
                        ..cnn
                    },
                    selection: Selection::Sample,
                    params: vec![0.5; n_cnn],
                    by_hand: false,
                }),
            });
        }
        // PPO-LSTM's net: the memory's sizes travel with it (and its layout sizes the params).
        let lstm = NetSpec {
            memory: Some(lifelong_learner::Memory {
                hidden: 8,
                sequence_length: 8,
            }),
            ..cnn
        };
        round_trip(PolicyMsg {
            version: 7,
            policy: Some(AgentPolicy::Net {
                net: lstm,
                selection: Selection::Sample,
                params: vec![0.25; lstm.layout().iter().map(|p| p.len()).sum()],
                by_hand: false,
            }),
        });
        // A policy the actor computes by hand keeps its flag.
        let mlp = NetSpec {
            body: Body::Mlp { obs_len: 4 },
            head: Head::ActorCritic,
            n_actions: 2,
            input_scaling: InputScaling::AsIs,
            memory: None,
        };
        round_trip(PolicyMsg {
            version: 8,
            policy: Some(AgentPolicy::Net {
                net: mlp,
                selection: Selection::Sample,
                params: vec![0.125; mlp.layout().iter().map(|p| p.len()).sum()],
                by_hand: true,
            }),
        });
        round_trip(an_injection());
        round_trip(ControlMsg::InjectReply {
            request_id: "x".into(),
            result: Ok(100),
        });
        round_trip(ControlMsg::InjectReply {
            request_id: "y".into(),
            result: Err("no".into()),
        });
        round_trip(ControlMsg::Finished);
        round_trip(ControlMsg::Alive { step: 123_456 });
    }

    /// Bytes as they are: puts any bytes on a link.
    struct Raw(Vec<u8>);

    impl Wire for Raw {
        fn encoded_len(&self) -> usize {
            self.0.len()
        }
        fn encode(&self, out: &mut Encoder<'_>) {
            out.bytes(&self.0);
        }
        fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
            Ok(Raw(d.bytes(d.remaining())?.to_vec()))
        }
    }

    /// Over a real shared-memory link, each of `valid`'s [`mutations`] (and `valid` itself) is
    /// taken as [`Wire::from_bytes`] takes it: the same message, or a transport error naming the
    /// link (which fails the run), never a panic; and the link carries the next sample after an
    /// error as before.
    fn shm_link_takes_bytes_as_from_bytes<T>(
        node: &lifelong_bus::shm::ShmNode,
        link: &str,
        valid: &T,
    ) where
        T: Wire + PartialEq + std::fmt::Debug + Send,
    {
        use lifelong_bus::link::{LinkError, Receiver as _, Sender as _};
        let patience = std::time::Duration::from_secs(10);
        let mut to = node.sender::<Raw>(link, 1, patience).unwrap();
        // Declared after the sender, so dropped before it (a sender waits for its readers).
        let mut from = node
            .receiver::<T>(link, lifelong_bus::shm::Waiting::Eager)
            .unwrap();
        let valid = valid.to_bytes();
        for (case, b) in std::iter::once(valid.clone())
            .chain(mutations(&valid))
            .enumerate()
        {
            to.send(&Raw(b.clone())).unwrap();
            match (T::from_bytes(&b), from.recv_timeout(patience)) {
                // As encoded: a NaN the bits made is not equal to itself.
                (Ok(m), Ok(Some(n))) => {
                    assert_eq!(m.to_bytes(), n.to_bytes(), "{link} case {case}: {m:?}")
                }
                (Err(_), Err(LinkError::Transport { link: named, .. })) => {
                    assert_eq!(named, link)
                }
                (want, got) => panic!(
                    "{link} case {case}, {} bytes: from_bytes gives {want:?}, the link {got:?}",
                    b.len()
                ),
            }
        }
    }

    #[test]
    fn a_peers_bytes_on_a_real_shm_link_are_a_message_or_an_error_never_a_panic() {
        /// Removes the link's shared memory however the test ends.
        struct Removed(String);
        impl Drop for Removed {
            fn drop(&mut self) {
                let _ = lifelong_bus::shm::remove_run(&self.0);
            }
        }
        let prefix = lifelong_bus::shm::run_prefix(std::process::id(), 0x5eed_b17e);
        let _removed = Removed(prefix.clone());
        {
            let node = lifelong_bus::shm::ShmNode::new(&prefix, "prop").unwrap();
            let net = NetSpec {
                body: Body::Mlp { obs_len: 4 },
                head: Head::ActorCritic,
                n_actions: 2,
                input_scaling: InputScaling::AsIs,
                memory: None,
            };
            let n: usize = net.layout().iter().map(|p| p.len()).sum();
            shm_link_takes_bytes_as_from_bytes(
                &node,
                "steps",
                &StepMsg {
                    step: 7,
                    obs: vec![0.0, 1.0, 0.5],
                    reward: -1.0,
                    horizon_end: true,
                    last: false,
                    replay_action: Some(1),
                },
            );
            shm_link_takes_bytes_as_from_bytes(&node, "actions", &ActionMsg { step: 9, action: 2 });
            shm_link_takes_bytes_as_from_bytes(&node, "rollouts", &a_rollout());
            shm_link_takes_bytes_as_from_bytes(
                &node,
                "policy",
                &PolicyMsg {
                    version: 5,
                    policy: Some(AgentPolicy::Net {
                        net,
                        selection: Selection::Sample,
                        params: (0..n).map(|i| i as f32).collect(),
                        by_hand: false,
                    }),
                },
            );
            shm_link_takes_bytes_as_from_bytes(
                &node,
                "intrinsic",
                &IntrinsicMsg {
                    first_step: 0,
                    state: vec![0.5, 1.5],
                    reward: vec![0.25, 2.0],
                },
            );
            shm_link_takes_bytes_as_from_bytes(&node, "control", &an_injection());
        }
        lifelong_bus::shm::remove_run(&prefix).unwrap();
        assert_eq!(lifelong_bus::shm::nodes_left(&prefix).unwrap(), 0);
    }
}
