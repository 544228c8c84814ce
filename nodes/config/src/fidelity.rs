//! Reference fidelity: the reference code's quirks that change learning, each a switch that
//! restores the reference's behaviour (the reference: github:ml-jku/reactive-exploration on
//! Stable-Baselines3 0.10 and Jelly Bean World). `docs/fidelity.md` lists every place where this
//! project knowingly differs from the reference or the paper, with the reference's file and line.
//!
//! The default is the corrected behaviour (every quirk off). `fidelity: reference` turns every
//! quirk on; a mapping sets them one by one:
//!
//! ```yaml
//! fidelity: reference
//! fidelity: {preset: reference, icm_reference_pairs: false}   # the scaling alone
//! fidelity: {vision_divisor: 16}                               # a smaller dose of it
//! ```

use crate::yaml::{Ctx, Node};
use serde_json::{Value, json};

/// Which of the reference code's quirks a run reproduces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fidelity {
    /// The policy, value and Q networks read JellyBean's vision divided by 255, so they see
    /// {0, 1/255} where the world gives {0, 1}. The reference declares the vision as a `uint8`
    /// image space (`custom_wrappers.py`, the vision wrapper's `observation_space`), and SB3 0.10
    /// divides image spaces by 255 before the network (`common/preprocessing.py`,
    /// `preprocess_obs` with `normalize_images=True`). The curiosity models get the raw {0, 1}
    /// arrays in the reference too, so they stay unscaled. JellyBean only: CartPole's vector
    /// observations are not an image space.
    pub vision_scaled_by_255: bool,
    /// The ICM (and every curiosity model trained on pairs) trains on each state with the next
    /// transition *in the shuffled minibatch*'s state as its successor, as the reference's
    /// minibatch loop builds them (docs/paper_setup.md section 4.1);
    /// `algorithm.curiosity.minibatches: reference_pairs`. Only runs with curiosity.
    pub icm_reference_pairs: bool,
    /// Not a quirk but its dose, to measure what the scaling does: the policy, value and
    /// Q-networks read JellyBean's vision divided by this (1: as the world gives it). 255 is
    /// `vision_scaled_by_255` (a config that says 255 gets that quirk, its label and its
    /// bytes), so this is 1 whenever the quirk is on. Between 1 and [`MAX_VISION_DIVISOR`].
    pub vision_divisor: u32,
}

/// The largest `vision_divisor`: 1/65535 of a {0, 1} input is already far below anything the
/// networks' first layer resolves at its initial scale.
pub const MAX_VISION_DIVISOR: u32 = 65_535;

impl Default for Fidelity {
    fn default() -> Self {
        Fidelity::CORRECTED
    }
}

/// The named starting points of a `fidelity` section.
pub const PRESETS: [(&str, Fidelity); 2] = [
    ("corrected", Fidelity::CORRECTED),
    ("reference", Fidelity::REFERENCE),
];

/// The quirks' names, as keys of a `fidelity` mapping and items of `--fidelity A,B`.
pub const QUIRKS: [&str; 2] = ["vision_scaled_by_255", "icm_reference_pairs"];

impl Fidelity {
    /// This project's behaviour: no quirk.
    pub const CORRECTED: Fidelity = Fidelity {
        vision_scaled_by_255: false,
        icm_reference_pairs: false,
        vision_divisor: 1,
    };
    /// Every quirk of the reference code.
    pub const REFERENCE: Fidelity = Fidelity {
        vision_scaled_by_255: true,
        icm_reference_pairs: true,
        vision_divisor: 1,
    };

    /// What the policy's networks divide JellyBean's vision by: 255 with the quirk, else
    /// `vision_divisor`.
    pub fn effective_vision_divisor(&self) -> u32 {
        if self.vision_scaled_by_255 {
            255
        } else {
            self.vision_divisor
        }
    }

    /// `vision_divisor` as the quirk where it is 255, and a check that both are not set.
    fn with_divisor(mut self, divisor: u32) -> Result<Fidelity, String> {
        if !(1..=MAX_VISION_DIVISOR).contains(&divisor) {
            return Err(format!(
                "found {divisor}: expected a whole number from 1 to {MAX_VISION_DIVISOR}"
            ));
        }
        match (self.vision_scaled_by_255, divisor) {
            (_, 255) => self.vision_scaled_by_255 = true,
            (true, 1) => {}
            (true, d) => {
                return Err(format!(
                    "found {d} with vision_scaled_by_255 on: expected one of them (the quirk is a divisor of 255)"
                ));
            }
            (false, d) => self.vision_divisor = d,
        }
        Ok(self)
    }

    fn quirk_mut(&mut self, name: &str) -> Option<&mut bool> {
        match name {
            "vision_scaled_by_255" => Some(&mut self.vision_scaled_by_255),
            "icm_reference_pairs" => Some(&mut self.icm_reference_pairs),
            _ => None,
        }
    }

    /// The quirks that are on, by name.
    pub fn on(&self) -> Vec<&'static str> {
        let mut on = Vec::new();
        if self.vision_scaled_by_255 {
            on.push(QUIRKS[0]);
        }
        if self.icm_reference_pairs {
            on.push(QUIRKS[1]);
        }
        on
    }

    /// What a run's label gains so that runs of another fidelity get curves (and directories)
    /// of their own: `_ref` when every quirk that applies to the run is on, `_scaled255` when the
    /// scaling is on without the rest, nothing otherwise. `jellybean`: whether the scaling
    /// applies; `curiosity`: whether the pairing does.
    /// A `vision_divisor` other than 1 and 255 gives `_div<N>`, followed by `_refpairs` when the
    /// pairing is on too.
    pub fn label_suffix(&self, jellybean: bool, curiosity: bool) -> String {
        let scaling = jellybean && self.vision_scaled_by_255;
        let pairs = curiosity && self.icm_reference_pairs;
        let divisor = match jellybean && self.vision_divisor != 1 {
            true => format!("_div{}", self.vision_divisor),
            false => String::new(),
        };
        let quirks = if !(scaling || pairs) {
            ""
        } else if scaling == jellybean && pairs == curiosity {
            "_ref"
        } else if scaling {
            "_scaled255"
        } else {
            "_refpairs"
        };
        divisor + quirks
    }

    /// The section as JSON (also YAML): loading it gives this value back.
    /// `vision_divisor` only when it is not 1, so the configs of runs without it read as before.
    pub fn to_json(&self) -> Value {
        let mut v = json!({
            "vision_scaled_by_255": self.vision_scaled_by_255,
            "icm_reference_pairs": self.icm_reference_pairs,
        });
        if self.vision_divisor != 1 {
            v["vision_divisor"] = json!(self.vision_divisor);
        }
        v
    }

    /// The `--fidelity` value that gives this fidelity back.
    pub fn flag_value(&self) -> String {
        match PRESETS.iter().find(|(_, f)| f == self) {
            Some((name, _)) => name.to_string(),
            None => {
                let mut items: Vec<String> = self.on().iter().map(|q| q.to_string()).collect();
                if self.vision_divisor != 1 {
                    items.push(format!("vision_divisor={}", self.vision_divisor));
                }
                items.join(",")
            }
        }
    }

    /// `--fidelity VALUE`: a preset name or quirk names separated by commas (each turned on over
    /// the corrected behaviour).
    pub fn parse_flag(value: &str) -> Result<Fidelity, String> {
        if let Some((_, f)) = PRESETS.iter().find(|(n, _)| *n == value) {
            return Ok(*f);
        }
        let mut f = Fidelity::CORRECTED;
        let mut divisor = None;
        for name in value.split(',').map(str::trim) {
            if let Some(d) = name.strip_prefix("vision_divisor=") {
                let d = d.parse::<u32>().map_err(|_| {
                    format!(
                        "--fidelity: vision_divisor={d}: expected a whole number from 1 to {MAX_VISION_DIVISOR}"
                    )
                })?;
                divisor = Some(d);
                continue;
            }
            match f.quirk_mut(name) {
                Some(q) => *q = true,
                None => {
                    let hint = crate::yaml::suggestion(
                        name,
                        PRESETS.iter().map(|(n, _)| *n).chain(QUIRKS),
                    );
                    return Err(format!(
                        "--fidelity: found {name:?}{hint}: expected corrected, reference, or quirk \
                         names separated by commas ({}), and vision_divisor=N",
                        QUIRKS.join(", ")
                    ));
                }
            }
        }
        match divisor {
            Some(d) => f
                .with_divisor(d)
                .map_err(|e| format!("--fidelity: vision_divisor: {e}")),
            None => Ok(f),
        }
    }
}

/// Reads a `fidelity` section: a preset name, or a mapping of an optional `preset` and quirks.
pub(crate) fn read(node: &Node<'_>, ctx: &mut Ctx) -> Option<Fidelity> {
    let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
    let preset = |n: &Node<'_>, ctx: &mut Ctx| {
        n.choice(ctx, &names)
            .and_then(|name| PRESETS.iter().find(|(p, _)| *p == name).map(|(_, f)| *f))
    };
    if !node.is_map() {
        return preset(node, ctx);
    }
    let mut m = node.map(ctx)?;
    let mut f = match m.take("preset") {
        Some(p) => preset(&p, ctx)?,
        None => Fidelity::CORRECTED,
    };
    for name in QUIRKS {
        m.bool_into(ctx, name, f.quirk_mut(name).expect("a quirk's name"));
    }
    if let Some(node) = m.take("vision_divisor")
        && let Some(d) = node.u64(ctx)
    {
        match f.with_divisor(u32::try_from(d).unwrap_or(u32::MAX)) {
            Ok(with) => f = with,
            Err(e) => ctx.problem(&node, e),
        }
    }
    m.finish(ctx);
    Some(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_takes_presets_and_quirk_lists() {
        assert_eq!(Fidelity::parse_flag("reference"), Ok(Fidelity::REFERENCE));
        assert_eq!(Fidelity::parse_flag("corrected"), Ok(Fidelity::CORRECTED));
        assert_eq!(
            Fidelity::parse_flag("vision_scaled_by_255"),
            Ok(Fidelity {
                vision_scaled_by_255: true,
                ..Fidelity::CORRECTED
            })
        );
        assert_eq!(
            Fidelity::parse_flag("icm_reference_pairs, vision_scaled_by_255"),
            Ok(Fidelity::REFERENCE)
        );
        for f in [
            Fidelity::CORRECTED,
            Fidelity::REFERENCE,
            Fidelity::parse_flag("icm_reference_pairs").unwrap(),
        ] {
            assert_eq!(Fidelity::parse_flag(&f.flag_value()), Ok(f));
        }
        let e = Fidelity::parse_flag("referense").unwrap_err();
        assert!(
            e.contains("\"referense\" (did you mean \"reference\"?)"),
            "{e}"
        );
    }

    #[test]
    fn labels_say_which_quirks_apply() {
        let r = Fidelity::REFERENCE;
        assert_eq!(r.label_suffix(true, true), "_ref");
        assert_eq!(r.label_suffix(true, false), "_ref");
        // On CartPole only the pairing applies.
        assert_eq!(r.label_suffix(false, true), "_ref");
        assert_eq!(r.label_suffix(false, false), "");
        let scaled = Fidelity::parse_flag("vision_scaled_by_255").unwrap();
        assert_eq!(scaled.label_suffix(true, true), "_scaled255");
        assert_eq!(scaled.label_suffix(true, false), "_ref");
        assert_eq!(scaled.label_suffix(false, true), "");
        let pairs = Fidelity::parse_flag("icm_reference_pairs").unwrap();
        assert_eq!(pairs.label_suffix(true, true), "_refpairs");
        assert_eq!(Fidelity::CORRECTED.label_suffix(true, true), "");
        let div = Fidelity::parse_flag("vision_divisor=16").unwrap();
        assert_eq!(div.label_suffix(true, false), "_div16");
        assert_eq!(div.label_suffix(false, false), "");
        let div_pairs = Fidelity::parse_flag("vision_divisor=16,icm_reference_pairs").unwrap();
        assert_eq!(div_pairs.label_suffix(true, true), "_div16_refpairs");
    }

    #[test]
    fn a_vision_divisor_of_255_is_the_quirk_and_others_are_doses_of_it() {
        assert_eq!(
            Fidelity::parse_flag("vision_divisor=255").unwrap(),
            Fidelity::parse_flag("vision_scaled_by_255").unwrap()
        );
        let d = Fidelity::parse_flag("vision_divisor=16").unwrap();
        assert_eq!((d.vision_divisor, d.effective_vision_divisor()), (16, 16));
        assert_eq!(d.to_json()["vision_divisor"], 16);
        assert!(
            Fidelity::CORRECTED
                .to_json()
                .get("vision_divisor")
                .is_none()
        );
        assert_eq!(Fidelity::parse_flag(&d.flag_value()), Ok(d));
        assert_eq!(Fidelity::REFERENCE.effective_vision_divisor(), 255);
        for (flag, want) in [
            (
                "vision_divisor=0",
                "found 0: expected a whole number from 1 to 65535",
            ),
            (
                "vision_divisor=x",
                "vision_divisor=x: expected a whole number from 1 to 65535",
            ),
            (
                "vision_scaled_by_255,vision_divisor=16",
                "found 16 with vision_scaled_by_255 on: expected one of them",
            ),
        ] {
            let e = Fidelity::parse_flag(flag).unwrap_err();
            assert!(e.contains(want), "{flag}: {e}");
        }
    }
}
