//! Writes one sample of every message as JSON lines: `{"type", "value", "cdr_hex"}`, the bytes
//! being what `lifelong_msgs::to_cdr` produces. `tests/interop/msgs_roundtrip.py` compares them
//! with rclpy's serialisation of the same values, and writes rclpy's bytes back; with
//! `--check FILE` this program reads those bytes and checks that they decode to the samples.
//!
//!   cargo run -p lifelong-msgs --example cdr_samples > samples.jsonl
//!   cargo run -p lifelong-msgs --example cdr_samples -- --check rclpy.jsonl

use lifelong_msgs::*;
use serde::Serialize;
use std::collections::HashMap;

/// Values with every field set, non-ASCII text, empty and long sequences and NaN, so alignment,
/// string lengths and nesting are all exercised.
fn samples() -> Vec<(String, serde_json::Value, Vec<u8>)> {
    let mut out = Vec::new();
    fn push<M: RosMessage + Serialize>(out: &mut Vec<(String, serde_json::Value, Vec<u8>)>, m: M) {
        // JSON has no NaN: NaN fields travel as null and are rebuilt as NaN on the Python side.
        let value = serde_json::to_value(&m).expect("serialisable");
        out.push((M::type_name(), value, to_cdr(&m).expect("encodable")));
    }
    let cart = ShiftSpec::cartpole_params(Some(2.0), None, Some(-10.0));
    push(&mut out, ShiftSpec::rotation(270));
    push(&mut out, cart.clone());
    let scheduled = ScheduledShift {
        name: "inverted_dynamics".into(),
        shift: cart.clone(),
        schedule_kind: ScheduledShift::SCHEDULE_TOGGLE.into(),
        period_steps: 500_000,
        start_step: 0,
        end_step: 0,
    };
    push(&mut out, scheduled.clone());
    push(
        &mut out,
        ShiftSchedule {
            run: "/demo/1".into(),
            world: "cartpole".into(),
            shifts: vec![
                scheduled.clone(),
                ScheduledShift {
                    name: "w".into(),
                    schedule_kind: "window".into(),
                    start_step: 5,
                    end_step: 9,
                    ..scheduled
                },
            ],
        },
    );
    push(
        &mut out,
        ShiftSchedule {
            run: String::new(),
            world: "jellybean".into(),
            shifts: vec![],
        },
    );
    push(
        &mut out,
        ShiftCommand {
            request_id: "flip-é-1".into(),
            world: "jellybean".into(),
            shift: ShiftSpec::reward_inversion(),
            at_step: 1_000_001,
            duration_steps: 0,
        },
    );
    push(
        &mut out,
        ShiftEvent {
            stamp: Time::from_step(500_000),
            step: 500_000,
            name: "colour_swap".into(),
            shift: ShiftSpec::colour_swap(),
            intensity: 1.0,
            source: ShiftEvent::SOURCE_SCHEDULE.into(),
            request_id: String::new(),
        },
    );
    push(
        &mut out,
        CommandResult {
            request_id: "x".into(),
            accepted: false,
            effective_step: 0,
            reason: "rotation of 45 degrees".into(),
        },
    );
    push(
        &mut out,
        Changepoint {
            stamp: Time {
                sec: 7,
                nanosec: 999_999_999,
            },
            step: 7,
            detector: "page_hinkley".into(),
            component: "colour_histogram/green".into(),
            score: 12.5,
            threshold: 10.0,
            detected: true,
        },
    );
    push(
        &mut out,
        Metric {
            name: "rollout/reward_mean".into(),
            value: -0.125,
        },
    );
    push(
        &mut out,
        Progress {
            stamp: Time::from_step(3),
            run: "/demo/1".into(),
            node: "env".into(),
            step: 3,
            metrics: (0..5)
                .map(|i| Metric {
                    name: format!("m{i}"),
                    value: i as f64 / 3.0,
                })
                .collect(),
        },
    );
    push(
        &mut out,
        LinkFrame {
            sequence: 3,
            data: vec![0, 1, 2, 254, 255],
        },
    );
    push(
        &mut out,
        LinkFrame {
            sequence: 0,
            data: vec![],
        },
    );
    out
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

fn check(path: &str) -> Result<usize, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let expected: HashMap<String, Vec<(serde_json::Value, Vec<u8>)>> =
        samples()
            .into_iter()
            .fold(HashMap::new(), |mut m, (t, v, b)| {
                m.entry(t).or_default().push((v, b));
                m
            });
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut checked = 0;
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let row: serde_json::Value =
            serde_json::from_str(line).map_err(|e| format!("{line}: {e}"))?;
        let ty = row["type"].as_str().ok_or("row without type")?.to_string();
        let bytes = unhex(row["cdr_hex"].as_str().ok_or("row without cdr_hex")?);
        let k = seen.entry(ty.clone()).or_default();
        let (value, _) = &expected
            .get(&ty)
            .and_then(|v| v.get(*k))
            .ok_or(format!("unexpected {ty} #{k}"))?
            .clone();
        *k += 1;
        macro_rules! decode {
            ($t:ident) => {
                if ty == <$t as RosMessage>::type_name() {
                    let m: $t = from_cdr(&bytes)
                        .map_err(|e| format!("{ty}: rclpy's bytes do not decode: {e}"))?;
                    let back = serde_json::to_value(&m).unwrap();
                    if &back != value {
                        return Err(format!(
                            "{ty}: rclpy's bytes decode to {back}, expected {value}"
                        ));
                    }
                    checked += 1;
                }
            };
        }
        for_each_message!(decode);
    }
    Ok(checked)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 3 && args[1] == "--check" {
        match check(&args[2]) {
            Ok(n) => {
                println!("cdr_samples: {n} messages serialised by rclpy decode to the Rust samples")
            }
            Err(e) => {
                eprintln!("cdr_samples: {e}");
                std::process::exit(1);
            }
        }
        return;
    }
    for (ty, value, bytes) in samples() {
        println!(
            "{}",
            serde_json::json!({ "type": ty, "value": value, "cdr_hex": hex(&bytes) })
        );
    }
}
