//! Config sections whose fields are each written once.
//!
//! A [`settings!`](macro@crate::settings) block states, per field, its name, type, default, check and
//! documentation. From it come the struct, its `Default`, its reader ([`Settings::apply`]) and
//! its rows in the configuration reference ([`Settings::reference`], rendered into
//! `docs/configuration.md` and checked against it by a test); the resolved-config writer is
//! serde's `Serialize`, derived on the same struct. Adding a knob is one line in one place.
//!
//! A declarative macro rather than serde on the read side: serde stops at the first error and
//! forgets positions, and a user fixing a config wants every problem at once with its
//! file:line:column (see [`crate::yaml`]).

use crate::yaml::{Ctx, Map, Node, Range, compact};
use serde::Serialize;
use serde_json::Value;

/// How one field's YAML value is read and checked.
pub trait Check<T> {
    /// Reads `node` into `target`; a value that does not fit is reported and `target` is kept.
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut T);
    /// What the field takes, in words: the reference's "takes" column.
    fn expected(&self) -> String;
}

/// A section of a config whose fields come from a [`settings!`](macro@crate::settings) block.
pub trait Settings: Default + Serialize {
    /// Reads the keys of `m` that name fields over `self`, in declaration order. Keys that are
    /// not fields are left for the caller (whose `finish` reports them as unknown).
    fn apply(&mut self, m: &mut Map<'_>, ctx: &mut Ctx);
    /// Every field's key, documentation, what it takes and its default, in declaration order.
    fn reference() -> Vec<FieldDoc>;
}

/// One row of the configuration reference.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDoc {
    /// The field's key.
    pub key: &'static str,
    /// Its documentation, as one line.
    pub doc: String,
    /// What it takes.
    pub expected: String,
    /// Its default, as a config would spell it (`absent` for an optional value or section).
    pub default: String,
}

/// The parts of a `///` comment as one line.
pub fn join_doc(lines: &[&str]) -> String {
    lines
        .iter()
        .map(|l| l.trim())
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

/// A default as a config spells it.
pub fn shown<T: Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(Value::Null) => "absent".into(),
        Ok(Value::String(s)) => s,
        Ok(Value::Number(n)) => match n.as_f64() {
            Some(f) if n.is_f64() => compact(f),
            _ => n.to_string(),
        },
        Ok(Value::Object(_)) => "on (its defaults)".into(),
        Ok(v) => v.to_string(),
        Err(e) => format!("(unshowable: {e})"),
    }
}

/// A name-to-value table for an enum a config names by word.
pub trait Choice: Copy + PartialEq + 'static {
    /// Every value with its name in configs.
    const CHOICES: &'static [(&'static str, Self)];

    /// The value's name in configs.
    fn choice_name(self) -> &'static str {
        Self::CHOICES
            .iter()
            .find(|(_, v)| *v == self)
            .map_or("(not in the table)", |(n, _)| n)
    }
}

/// A whole number >= the bound.
#[derive(Debug, Clone, Copy)]
pub struct AtLeast(pub u64);

/// A whole number in `[lo, hi]`.
#[derive(Debug, Clone, Copy)]
pub struct Whole(pub u64, pub u64);

/// true or false.
#[derive(Debug, Clone, Copy)]
pub struct Flag;

/// One of the names of a [`Choice`] enum.
#[derive(Debug, Clone, Copy)]
pub struct OneOf;

/// A nested [`Settings`] section that may be off: `false` or null turns it off, `true` turns it
/// on with its defaults, a mapping turns it on and sets fields over what was there (a preset's).
#[derive(Debug, Clone, Copy)]
pub struct Section;

/// A value that may be absent (`None` means "derived from another field"), checked by the inner
/// check when given.
#[derive(Debug, Clone, Copy)]
pub struct Given<C>(pub C);

impl Check<f64> for Range {
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut f64) {
        if let Some(v) = node.f64(ctx) {
            if self.contains(v) {
                *target = v;
            } else {
                ctx.problem(
                    node,
                    format!("found {}: expected {}", compact(v), Range::expected(*self)),
                );
            }
        }
    }

    fn expected(&self) -> String {
        Range::expected(*self)
    }
}

impl Check<u64> for AtLeast {
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut u64) {
        if let Some(v) = node.u64_expecting(ctx, &self.expected()) {
            if v >= self.0 {
                *target = v;
            } else {
                ctx.problem(node, format!("found {v}: expected {}", self.expected()));
            }
        }
    }

    fn expected(&self) -> String {
        format!("a whole number >= {}", self.0)
    }
}

impl Check<u64> for Whole {
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut u64) {
        if let Some(v) = node.u64_expecting(ctx, &self.expected()) {
            if (self.0..=self.1).contains(&v) {
                *target = v;
            } else {
                ctx.problem(node, format!("found {v}: expected {}", self.expected()));
            }
        }
    }

    fn expected(&self) -> String {
        format!("a whole number from {} to {}", self.0, self.1)
    }
}

impl Check<bool> for Flag {
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut bool) {
        if let Some(v) = node.bool(ctx) {
            *target = v;
        }
    }

    fn expected(&self) -> String {
        "true or false".into()
    }
}

impl<T: Choice> Check<T> for OneOf {
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut T) {
        let names: Vec<&str> = T::CHOICES.iter().map(|(n, _)| *n).collect();
        if let Some(name) = node.choice(ctx, &names)
            && let Some((_, v)) = T::CHOICES.iter().find(|(n, _)| *n == name)
        {
            *target = *v;
        }
    }

    fn expected(&self) -> String {
        let names: Vec<&str> = T::CHOICES.iter().map(|(n, _)| *n).collect();
        format!("one of {}", names.join(", "))
    }
}

impl<T: Settings> Check<Option<T>> for Section {
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut Option<T>) {
        let current = target.take();
        *target = if node.is_map() {
            let mut section = current.unwrap_or_default();
            if let Some(mut m) = node.map(ctx) {
                section.apply(&mut m, ctx);
                m.finish(ctx);
            }
            Some(section)
        } else if node.describe() == "nothing (null)" {
            None
        } else {
            match node.bool(ctx) {
                Some(true) => Some(current.unwrap_or_default()),
                Some(false) => None,
                None => current,
            }
        };
    }

    fn expected(&self) -> String {
        "a mapping (its own table), true (on, with its defaults) or false (off)".into()
    }
}

impl<T, C: Check<T>> Check<Option<T>> for Given<C>
where
    T: Default,
{
    fn read(&self, node: &Node<'_>, ctx: &mut Ctx, target: &mut Option<T>) {
        let mut value = T::default();
        let before = ctx.problems().len();
        self.0.read(node, ctx, &mut value);
        if ctx.problems().len() == before {
            *target = Some(value);
        }
    }

    fn expected(&self) -> String {
        self.0.expected()
    }
}

/// Declares a config section with each field written once:
///
/// ```text
/// settings! {
///     /// Section documentation.
///     #[derive(Debug, Clone, PartialEq, Serialize)]
///     pub struct Name {
///         /// Field documentation.
///         key: Type = default, check;
///         /// A field left out of the resolved config at its default.
///         other: Type = default, check, omit_if "path::to::predicate";
///     }
/// }
/// ```
///
/// It makes the struct (public fields, the documentation on each), `Default`, and
/// [`Settings`](crate::settings::Settings) (the reader, the reference rows). `check` is a
/// [`Check`](crate::settings::Check) of the field's type.
#[macro_export]
macro_rules! settings {
    (
        $(#[$attr:meta])*
        pub struct $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $ty:ty = $default:expr, $check:expr $(, omit_if $omit:literal)? ;
            )*
        }
    ) => {
        $(#[$attr])*
        pub struct $name {
            $(
                $(#[doc = $doc])*
                $(#[serde(skip_serializing_if = $omit)])?
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $($field: $default,)* }
            }
        }

        impl $crate::settings::Settings for $name {
            fn apply(&mut self, m: &mut $crate::yaml::Map<'_>, ctx: &mut $crate::yaml::Ctx) {
                $(
                    if let Some(node) = m.take(stringify!($field)) {
                        $crate::settings::Check::<$ty>::read(&$check, &node, ctx, &mut self.$field);
                    }
                )*
            }

            fn reference() -> Vec<$crate::settings::FieldDoc> {
                let defaults = Self::default();
                vec![$(
                    $crate::settings::FieldDoc {
                        key: stringify!($field),
                        doc: $crate::settings::join_doc(&[$($doc),*]),
                        expected: $crate::settings::Check::<$ty>::expected(&$check),
                        default: $crate::settings::shown(&defaults.$field),
                    },
                )*]
            }
        }
    };
}

/// Reads a whole [`Settings`] section from `node` (a mapping) over `section`.
pub fn read_section<T: Settings>(node: &Node<'_>, ctx: &mut Ctx, section: &mut T) {
    if let Some(mut m) = node.map(ctx) {
        section.apply(&mut m, ctx);
        m.finish(ctx);
    }
}

/// The configuration reference: every section declared with [`settings!`](macro@crate::settings),
/// each field with what it takes, its default and its documentation, as Markdown
/// (`docs/configuration.md` is this text; a test keeps the two equal).
pub fn reference_markdown() -> String {
    use crate::algorithm::{
        CuriosityConfig, DqnConfig, LstmConfig, PpoConfig, PrioritizedReplayConfig, SoftQConfig,
    };
    use crate::{ChangepointConfig, RosConfig, StepSettings};
    let sections: [(&str, &str, Vec<FieldDoc>); 9] = [
        (
            "(top level): steps",
            "How long a run is and how often it writes: keys at the top of an experiment config.",
            StepSettings::reference(),
        ),
        (
            "algorithm (kind: ppo)",
            "PPO with Stable-Baselines3 0.10's defaults.",
            PpoConfig::reference(),
        ),
        (
            "algorithm.lstm",
            "PPO-LSTM's recurrent layer (a section of a PPO algorithm).",
            LstmConfig::reference(),
        ),
        (
            "algorithm.curiosity",
            "Reactive Exploration's intrinsic rewards (a section of a PPO algorithm).",
            CuriosityConfig::reference(),
        ),
        (
            "algorithm (kind: dqn)",
            "DQN with Stable-Baselines3 0.10's defaults.",
            DqnConfig::reference(),
        ),
        (
            "algorithm.prioritized_replay",
            "Prioritised replay (a section of a DQN algorithm).",
            PrioritizedReplayConfig::reference(),
        ),
        (
            "algorithm.soft_q",
            "Soft Q-learning (a section of a DQN algorithm).",
            SoftQConfig::reference(),
        ),
        (
            "changepoint",
            "The online changepoint detectors of the curiosity node.",
            ChangepointConfig::reference(),
        ),
        (
            "ros",
            "ROS 2 and DDS settings of a run.",
            RosConfig::reference(),
        ),
    ];
    let mut out = String::from(
        "# Configuration reference\n\n\
         Generated from the `settings!` declarations in `nodes/config/src/` (`algorithm.rs`, \
         `experiment.rs`), the one place each of these fields' name, type, default, check and \
         documentation is written. `cargo test --workspace --test configs` fails when this file \
         and the code differ; `LIFELONG_BLESS=1` with the same command rewrites it.\n\n\
         An algorithm preset (`launch_configs/algorithms/`) states only what differs from these \
         defaults, and a config's `algorithm:` mapping sets fields over its preset. A section \
         (`lstm`, `curiosity`, `prioritized_replay`, `soft_q`) takes a mapping, `true` (on, with \
         its defaults) or `false` (off); `absent` means the key is left out. Every \
         problem in a config is reported at once with its file, line, column and field path. The \
         other top-level keys are read by hand in `experiment.rs` and `fidelity.rs`, each for a \
         reason: `world`'s fields are the structs of `lifelong-env` (JellyBean-Base's \
         `vision_range`, `banana_probability`, `onion_probability`; CartPole's physical \
         parameters), a crate that knows no YAML; `shifts` is a list of kinds whose checks need \
         the world; `transport`'s `links` default from its `mode`; `fidelity` is a preset name \
         or quirks over one; `seeds` is a list or a range (`1..5`); `name` becomes a directory \
         name; `description` and `output_dir` are free text and a path. `lifelong validate \
         --print CONFIG` prints every key of a config resolved, and `launch_configs/experiments/` \
         shows them in use.\n",
    );
    for (name, about, rows) in sections {
        out.push_str(&format!("\n## `{name}`\n\n{about}\n\n| key | takes | default | what it is |\n|---|---|---|---|\n"));
        for r in rows {
            let cell = |s: &str| s.replace('|', "\\|");
            out.push_str(&format!(
                "| `{}` | {} | `{}` | {} |\n",
                r.key,
                cell(&r.expected),
                cell(&r.default),
                cell(&r.doc)
            ));
        }
    }
    out
}
