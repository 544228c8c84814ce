//! Property tests of the config loader: every experiment preset with its lines dropped,
//! doubled, cut short, or a value swapped for something hostile (huge numbers, NaN, anchors and
//! aliases, tags, nested collections), and random trees of the config's own keys: the loader
//! gives a config or an error, never a panic. A config that loads must survive what `run` does
//! next with it (its memory estimate, its JSON, and loading that JSON back).

use lifelong_config::{Overrides, load_str, presets};
use lifelong_numerics::rng::SplitMix64;

const HOSTILE: &[&str] = &[
    "-1",
    "0",
    "1e30",
    "-1e30",
    "1e400",
    "nan",
    ".nan",
    ".inf",
    "-.inf",
    "18446744073709551616",
    "99999999999999999999999",
    "~",
    "[]",
    "{}",
    "[1, [2, [3]]]",
    "{a: {b: {c: 1}}}",
    "\"\"",
    "\"..\"",
    "\"/abs/dir\"",
    "&x 1",
    "*x",
    "!!binary aGk=",
    "true",
    "'text with: colon'",
    "\"\\u0000\"",
    "0x10",
    "1_000",
    "[a, b",
    "{a: 1",
    "|\n  block",
];

const KEYS: &[&str] = &[
    "name",
    "description",
    "world",
    "kind",
    "shifts",
    "schedule",
    "period",
    "at",
    "degrees",
    "algorithm",
    "preset",
    "label",
    "curiosity",
    "total_steps",
    "seeds",
    "checkpoint_interval",
    "metrics_interval",
    "transport",
    "mode",
    "links",
    "ros",
    "namespace",
    "domain_id",
    "fidelity",
    "n_steps",
    "batch_size",
    "learning_rate",
    "buffer_size",
    "changepoint",
    "output_dir",
];

fn pick<'a>(g: &mut SplitMix64, from: &[&'a str]) -> &'a str {
    from[(g.next_u64() % from.len() as u64) as usize]
}

/// A preset's text changed in one of the ways a hand-edited file goes wrong.
fn mutate(g: &mut SplitMix64, text: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        return String::new();
    }
    let i = (g.next_u64() % lines.len() as u64) as usize;
    match g.next_u64() % 5 {
        0 => {
            lines.remove(i);
        }
        1 => {
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        2 => {
            // A value swapped: whatever follows the first ": " of the line.
            if let Some(at) = lines[i].find(": ") {
                let key = lines[i][..at + 2].to_string();
                lines[i] = format!("{key}{}", pick(g, HOSTILE));
            } else {
                lines[i] = format!("{}: {}", pick(g, KEYS), pick(g, HOSTILE));
            }
        }
        3 => {
            let joined = lines.join("\n");
            let mut cut = (g.next_u64() % (joined.len() as u64 + 1)) as usize;
            while !joined.is_char_boundary(cut) {
                cut -= 1;
            }
            return joined[..cut].to_string();
        }
        _ => lines.insert(i, format!("{}: {}", pick(g, KEYS), pick(g, HOSTILE))),
    }
    lines.join("\n")
}

/// A random mapping of the config's keys, `depth` levels deep.
fn tree(g: &mut SplitMix64, depth: u32, indent: usize) -> String {
    let mut out = String::new();
    for _ in 0..1 + g.next_u64() % 4 {
        let key = pick(g, KEYS);
        if depth > 0 && g.next_u64().is_multiple_of(2) {
            out.push_str(&format!("{:indent$}{key}:\n", ""));
            out.push_str(&tree(g, depth - 1, indent + 2));
        } else {
            out.push_str(&format!("{:indent$}{key}: {}\n", "", pick(g, HOSTILE)));
        }
    }
    out
}

fn loads_or_refuses(text: &str, case: usize) {
    let loaded = std::panic::catch_unwind(|| load_str(text, "p.yaml", "p", &Overrides::default()));
    let config = match loaded {
        Ok(Ok(c)) => c,
        Ok(Err(_)) => return,
        Err(_) => panic!("case {case}: the loader panicked on:\n{text}"),
    };
    let _ = config.memory_estimate();
    let json = config.to_json().to_string();
    if let Err(e) = load_str(&json, "resolved.json", "p", &Overrides::default()) {
        panic!("case {case}: a loaded config's JSON does not load back: {e}\n{text}");
    }
}

#[test]
fn no_hand_edited_preset_makes_the_loader_panic() {
    let mut g = SplitMix64::new(15);
    let mut case = 0;
    for _ in 0..20 {
        for (_, text) in presets::EXPERIMENTS {
            loads_or_refuses(&mutate(&mut g, text), case);
            case += 1;
        }
    }
}

#[test]
fn no_tree_of_the_configs_own_keys_makes_the_loader_panic() {
    let mut g = SplitMix64::new(16);
    for case in 0..3000 {
        loads_or_refuses(&tree(&mut g, 3, 0), case);
    }
}
