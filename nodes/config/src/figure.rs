//! Figure presets (`launch_configs/figures/`): which experiments, algorithms and seeds make one
//! figure of the paper, so that `lifelong sweep FIGURE` runs all of it and `lifelong report`
//! draws it.
//!
//! ```
//! use lifelong_config::figure::load_figure_str;
//!
//! let yaml = "
//! paper: Figure 4
//! experiments: [jbw_rotation, jbw_colour_swap]
//! algorithms: [ppo, ppo_icm]
//! seeds: 1..5
//! ";
//! let figure = load_figure_str(yaml, "f.yaml", "observation_shifts").unwrap();
//! assert_eq!(figure.runs(), 20);
//! ```

use crate::experiment::{ConfigError, read_seeds};
use crate::presets;
use crate::yaml::{Ctx, Node, parse_document, root, suggestion};

/// One figure of the paper as a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The preset's name (`fig_...`).
    pub name: String,
    /// Where it is in the paper, e.g. `Figure 3 (fig:reward-functions)`.
    pub paper: String,
    /// What it shows.
    pub description: String,
    /// Experiment presets, one panel each.
    pub experiments: Vec<String>,
    /// Algorithm presets, one curve each.
    pub algorithms: Vec<String>,
    /// Seeds per (experiment, algorithm).
    pub seeds: Vec<u64>,
    /// Steps per run instead of each experiment's `total_steps` (the paper runs some longer).
    pub total_steps: Option<u64>,
}

impl Figure {
    /// Runs in the sweep.
    pub fn runs(&self) -> usize {
        self.experiments.len() * self.algorithms.len() * self.seeds.len()
    }
}

/// Reads a list of preset names, each checked against `known`.
fn read_names(
    node: &Node<'_>,
    ctx: &mut Ctx,
    what: &str,
    known: &[(&str, &str)],
) -> Option<Vec<String>> {
    let items = node.seq(ctx)?;
    if items.is_empty() {
        ctx.problem(
            node,
            format!("found an empty list: expected at least one {what} preset"),
        );
        return None;
    }
    let names: Vec<&str> = known.iter().map(|(n, _)| *n).collect();
    let mut out = Vec::with_capacity(items.len());
    for item in &items {
        let name = item.str(ctx)?;
        if !names.contains(&name.as_str()) {
            let hint = suggestion(&name, names.iter().copied());
            ctx.problem(
                item,
                format!(
                    "no {what} preset is named {name:?}{hint}: expected one of {}",
                    names.join(", ")
                ),
            );
            return None;
        }
        if out.contains(&name) {
            ctx.problem(
                item,
                format!("{name:?} appears twice: expected distinct names"),
            );
            return None;
        }
        out.push(name);
    }
    Some(out)
}

/// Loads and checks a figure preset from YAML text. `file` names it in problems; `default_name`
/// is its name when the text gives none.
pub fn load_figure_str(text: &str, file: &str, default_name: &str) -> Result<Figure, ConfigError> {
    let mut ctx = Ctx::new(file);
    let figure = parse_document(text, &mut ctx).and_then(|doc| {
        let node = root(&doc);
        let mut m = node.map(&mut ctx)?;
        let name = m
            .take("name")
            .and_then(|n| n.str(&mut ctx))
            .unwrap_or_else(|| default_name.to_string());
        let paper = m
            .take("paper")
            .and_then(|n| n.str(&mut ctx))
            .unwrap_or_default();
        let description = m
            .take("description")
            .and_then(|n| n.str(&mut ctx))
            .unwrap_or_default();
        let mut required = |key: &'static str, what: &str, known: &[(&str, &str)]| match m.take(key)
        {
            Some(n) => read_names(&n, &mut ctx, what, known),
            None => {
                ctx.problem(
                    &node,
                    format!("missing key {key:?}: expected a list of {what} preset names"),
                );
                None
            }
        };
        let experiments = required("experiments", "experiment", presets::EXPERIMENTS);
        let algorithms = required("algorithms", "algorithm", presets::ALGORITHMS);
        let seeds = match m.take("seeds") {
            Some(n) => read_seeds(&n, &mut ctx),
            None => Some((1..=5).collect()),
        };
        let total_steps = match m.take("total_steps") {
            Some(n) => Some(n.u64(&mut ctx)?),
            None => None,
        };
        m.finish(&mut ctx);
        Some(Figure {
            name,
            paper,
            description,
            experiments: experiments?,
            algorithms: algorithms?,
            seeds: seeds?,
            total_steps,
        })
    });
    let problems = ctx.into_problems();
    match figure {
        Some(f) if problems.is_empty() => Ok(f),
        _ => Err(ConfigError::Invalid(problems)),
    }
}

/// The figure preset `name`, if there is one.
pub fn figure_preset(name: &str) -> Option<Result<Figure, ConfigError>> {
    let text = presets::figure(name)?;
    Some(load_figure_str(
        text,
        &format!("launch_configs/figures/{name}.yaml"),
        name,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problems(yaml: &str) -> Vec<String> {
        match load_figure_str(yaml, "f.yaml", "f") {
            Err(ConfigError::Invalid(p)) => p.iter().map(|p| p.to_string()).collect(),
            other => panic!("expected problems, got {other:?}"),
        }
    }

    #[test]
    fn every_figure_preset_loads() {
        for (name, _) in presets::FIGURES {
            let f = figure_preset(name)
                .expect("listed")
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&f.name, name);
            assert!(f.paper.starts_with("Figure"), "{name}: paper {:?}", f.paper);
            assert!(f.runs() > 0);
        }
    }

    #[test]
    fn bad_figures_name_the_field_and_what_was_expected() {
        assert_eq!(
            problems("experiments: [jbw_rotaton]\nalgorithms: [ppo]\n"),
            [format!(
                "f.yaml:1:15: experiments[0]: no experiment preset is named \"jbw_rotaton\" (did you mean \"jbw_rotation\"?): expected one of {}",
                presets::EXPERIMENTS
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", ")
            )]
        );
        let p = problems("experiments: [jbw_rotation]\nalgorithms: []\nseeds: [1, 1]\nsteps: 5\n");
        assert_eq!(p.len(), 3, "{p:?}");
        assert!(p[0].contains("algorithms: found an empty list"), "{p:?}");
        assert!(p[1].contains("seeds: seed 1 appears twice"), "{p:?}");
        assert!(p[2].contains("unknown key \"steps\""), "{p:?}");
        let p = problems("experiments: [jbw_rotation]\n");
        assert_eq!(
            p,
            [
                "f.yaml:1:1: (document): missing key \"algorithms\": expected a list of algorithm preset names"
            ]
        );
    }
}
