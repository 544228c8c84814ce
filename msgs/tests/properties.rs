//! Property tests of the CDR decoders: whatever bytes a stranger on the domain publishes (random,
//! a valid message cut short, with bytes flipped, with a huge length prefix), decoding returns
//! a message or an error, never a panic or an abort; and what decodes encodes back to a payload
//! that decodes to the same message.

use lifelong_msgs::*;

/// SplitMix64: a small seeded generator, so a failing case can be replayed from its seed.
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Bytes derived from `valid` (or made up) by one of the ways a message goes wrong.
fn mutate(g: &mut Gen, valid: &[u8]) -> Vec<u8> {
    let mut b = valid.to_vec();
    match g.below(6) {
        // Random bytes behind a valid header.
        0 => {
            let n = g.below(256);
            b.truncate(4);
            b.extend((0..n).map(|_| g.next() as u8));
        }
        // Cut short.
        1 => b.truncate(g.below(b.len() + 1)),
        // Bytes flipped.
        2 => {
            for _ in 0..1 + g.below(4) {
                if !b.is_empty() {
                    let i = g.below(b.len());
                    b[i] ^= 1 << g.below(8);
                }
            }
        }
        // A length prefix (a u32 at an aligned offset) made huge.
        3 => {
            if b.len() >= 8 {
                let at = 4 + 4 * g.below((b.len() - 4) / 4);
                if at + 4 <= b.len() {
                    b[at..at + 4].copy_from_slice(&(u32::MAX - g.below(16) as u32).to_le_bytes());
                }
            }
        }
        // Trailing garbage.
        4 => b.extend((0..g.below(64)).map(|_| g.next() as u8)),
        // Anything at all, header included.
        _ => {
            let n = g.below(64);
            b = (0..n).map(|_| g.next() as u8).collect();
        }
    }
    b
}

fn holds_for<T: RosMessage + WireEq>(samples: &[T], cases: usize, seed: u64) {
    let mut g = Gen(seed);
    for case in 0..cases {
        let valid = to_cdr(&samples[case % samples.len()]).unwrap();
        let bytes = mutate(&mut g, &valid);
        if let Ok(m) = from_cdr::<T>(&bytes) {
            let again = to_cdr(&m).unwrap();
            let back = from_cdr::<T>(&again).unwrap_or_else(|e| {
                panic!("{}: case {case}: re-encoded does not decode: {e}", T::NAME)
            });
            assert!(
                back.wire_eq(&m),
                "{}: case {case} (seed {seed}): {m:?} came back as {back:?}",
                T::NAME
            );
        }
    }
}

fn spec() -> ShiftSpec {
    ShiftSpec::cartpole_params(Some(2.0), None, Some(-10.0))
}

#[test]
fn no_bytes_make_a_decoder_panic() {
    const CASES: usize = 3000;
    holds_for(&[spec(), ShiftSpec::rotation(90)], CASES, 1);
    holds_for(
        &[ScheduledShift {
            name: "inversion".into(),
            shift: ShiftSpec::reward_inversion(),
            ..Default::default()
        }],
        CASES,
        2,
    );
    holds_for(
        &[ShiftSchedule {
            run: "/demo/seed1".into(),
            world: "jellybean".into(),
            shifts: vec![
                ScheduledShift {
                    name: "a".into(),
                    shift: spec(),
                    ..Default::default()
                },
                ScheduledShift::default(),
            ],
        }],
        CASES,
        3,
    );
    holds_for(
        &[ShiftCommand {
            request_id: "exp1,try2".into(),
            world: "cartpole".into(),
            shift: spec(),
            at_step: 1000,
            duration_steps: 500,
        }],
        CASES,
        4,
    );
    holds_for(&[ShiftEvent::default()], CASES, 5);
    holds_for(
        &[CommandResult {
            request_id: "r".into(),
            accepted: true,
            effective_step: 7,
            reason: String::new(),
        }],
        CASES,
        6,
    );
    holds_for(&[Changepoint::default()], CASES, 7);
    holds_for(&[Metric::default()], CASES, 8);
    holds_for(
        &[Progress {
            stamp: Time::from_step(5),
            run: "/r".into(),
            node: "env".into(),
            step: 5,
            metrics: vec![Metric {
                name: "m".into(),
                value: 1.0,
            }],
        }],
        CASES,
        9,
    );
    holds_for(
        &[LinkFrame {
            sequence: 3,
            data: vec![1, 2, 3, 4, 5],
        }],
        CASES,
        10,
    );
}
