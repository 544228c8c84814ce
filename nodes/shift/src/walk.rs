//! A walk: a world stepped under its shift plan by a scripted policy, with no learning, what
//! it saw written as a run's files are (`metrics.csv` by the environment node's core, every
//! event to `shifts.csv`) and summed per phase between events. `lifelong walk` shows the
//! worlds and the shifts with it.

use crate::env_core::EnvCore;
use crate::plan::ShiftEvent;
use lifelong_env::scripted::{GreenSeeker, PoleBalancer, RandomPolicy};
use lifelong_env::{EnvError, WorldConfig, WorldKind};
use lifelong_rundir::{CsvWriter, RunDirError};
use std::fmt::Write as _;

/// The scripted policy that walks.
pub enum Walker {
    /// JellyBean: towards the nearest green cell in view.
    Seeker(GreenSeeker),
    /// CartPole: a PD controller.
    Balancer(PoleBalancer),
    /// Uniformly random actions.
    Random(RandomPolicy),
}

impl Walker {
    /// The scripted policy of `world` (the seeker or the balancer), or a random one, drawing
    /// from `seed`.
    pub fn for_world(world: &WorldConfig, random: bool, n_actions: usize, seed: u64) -> Self {
        match (random, world) {
            (true, _) => Walker::Random(RandomPolicy::new(n_actions, seed)),
            (false, WorldConfig::JellyBean(c)) => {
                Walker::Seeker(GreenSeeker::new(c.view_side(), seed))
            }
            (false, WorldConfig::CartPole(_)) => Walker::Balancer(PoleBalancer),
        }
    }

    fn act(&mut self, obs: &[f32]) -> usize {
        match self {
            Walker::Seeker(p) => p.act(obs),
            Walker::Balancer(p) => p.act(obs),
            Walker::Random(p) => p.act(),
        }
    }
}

/// Rewards and items between two shift events.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Phase {
    /// The step the phase starts at.
    pub from: u64,
    /// What changed there (`start` for the first), e.g. `reward_inversion on`.
    pub label: String,
    /// Steps walked in the phase.
    pub steps: u64,
    /// Reward summed over them.
    pub reward: f64,
    /// Green items collected.
    pub bananas: u64,
    /// Red items collected.
    pub onions: u64,
}

/// What a walk saw.
#[derive(Debug, Default)]
pub struct WalkRecord {
    /// One phase per run of steps between events, the empty ones included.
    pub phases: Vec<Phase>,
    /// JellyBean's view just before and just after each shift of its observations or items,
    /// as text (the first few, about 8,000 characters); empty for CartPole.
    pub views: String,
}

/// Why a walk stopped.
#[derive(Debug, thiserror::Error)]
pub enum WalkError {
    /// The world refused a step.
    #[error("the world: {0}")]
    World(#[from] EnvError),
    /// A file could not be written.
    #[error(transparent)]
    File(#[from] RunDirError),
}

/// The views kept stop growing past this many characters.
const VIEWS_LIMIT: usize = 8_000;

/// Walks `steps` steps of `core`'s world with `policy`, writing its metrics rows to `metrics`
/// and every event to `shifts` (the run's `metrics.csv` and `shifts.csv`), and telling
/// `on_shift` each step where something changed and what.
pub fn walk(
    core: &mut EnvCore,
    policy: &mut Walker,
    steps: u64,
    metrics: &mut CsvWriter,
    shifts: &mut CsvWriter,
    mut on_shift: impl FnMut(u64, &str),
) -> Result<WalkRecord, WalkError> {
    let side = match core.world().env() {
        lifelong_env::Env::JellyBean(w, _) => Some(w.config().view_side()),
        _ => None,
    };
    let mut record = WalkRecord {
        phases: vec![Phase {
            label: "start".into(),
            ..Default::default()
        }],
        views: String::new(),
    };
    let mut obs = vec![0.0f32; core.world().env().obs_len()];
    core.observe(&mut obs);
    record.log(&core.take_events(), shifts, &mut on_shift)?;
    for _ in 0..steps {
        let action = policy.act(&obs);
        // Keep the view before a step only when that step brings a shift (the world renders the
        // next step's state): copying every view would cost more than the step.
        let world = core.world();
        let before = (side.is_some() && world.plan().changes_at(world.step_count() + 1))
            .then(|| obs.clone());
        let stepped = core.step(action, &mut obs)?;
        let t = stepped.transition;
        let phase = record.phases.last_mut().expect("one phase at least");
        phase.steps += 1;
        phase.reward += t.outcome.reward;
        phase.bananas += t.outcome.bananas as u64;
        phase.onions += t.outcome.onions as u64;
        if let Some(row) = stepped.metrics {
            row.write(metrics)?;
        }
        if core.has_events() {
            let events = core.take_events();
            if let (Some(before), Some(side)) = (before, side)
                && events
                    .iter()
                    .any(|e| e.kind.world() == WorldKind::JellyBean)
                && record.views.len() < VIEWS_LIMIT
            {
                let _ = writeln!(
                    record.views,
                    "step {}: the view before and after {}\n",
                    t.step + 1,
                    describe(&events)
                );
                record.views.push_str(&side_by_side(
                    &render_ascii(&before, side),
                    &render_ascii(&obs, side),
                ));
                record.views.push('\n');
            }
            record.log(&events, shifts, &mut on_shift)?;
            record.phases.last_mut().expect("pushed").from = t.step + 1;
        }
    }
    metrics.flush()?;
    shifts.flush()?;
    Ok(record)
}

impl WalkRecord {
    fn log(
        &mut self,
        events: &[ShiftEvent],
        out: &mut CsvWriter,
        on_shift: &mut impl FnMut(u64, &str),
    ) -> Result<(), RunDirError> {
        if events.is_empty() {
            return Ok(());
        }
        for e in events {
            out.text_row(&e.csv_fields())?;
        }
        let label = describe(events);
        on_shift(events[0].step, &label);
        self.phases.push(Phase {
            from: events[0].step,
            label,
            ..Default::default()
        });
        Ok(())
    }
}

/// What events say, in a phrase: `reward_inversion on`, `rotation at 0.50`, joined by commas.
fn describe(events: &[ShiftEvent]) -> String {
    events
        .iter()
        .map(|e| {
            let state = if e.intensity == 0.0 {
                "off".to_string()
            } else if e.intensity == 1.0 {
                "on".to_string()
            } else {
                format!("at {:.2}", e.intensity)
            };
            format!("{} {state}", e.name)
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The view as text, front at the top: `A` agent, `g` green, `r` red, `.` empty, and the shifted
/// colours `w` white, `c` cyan, `y` yellow, `m` magenta.
pub fn render_ascii(obs: &[f32], side: usize) -> Vec<String> {
    (0..side)
        .rev()
        .map(|j| {
            (0..side)
                .map(|i| {
                    let k = (i * side + j) * 3;
                    match [obs[k], obs[k + 1], obs[k + 2]].map(|v| v > 0.5) {
                        [false, false, false] => '.',
                        [false, true, false] => 'g',
                        [true, false, false] => 'r',
                        [false, false, true] => 'A',
                        [true, true, true] => 'w',
                        [false, true, true] => 'c',
                        [true, true, false] => 'y',
                        [true, false, true] => 'm',
                    }
                })
                .flat_map(|c| [c, ' '])
                .collect()
        })
        .collect()
}

fn side_by_side(a: &[String], b: &[String]) -> String {
    let mut s = String::new();
    for (l, r) in a.iter().zip(b) {
        let _ = writeln!(s, "  {l}   ->   {r}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Schedule, ScheduledShift, ShiftPlan};
    use lifelong_env::Env;
    use lifelong_env::jellybean::JellyBeanConfig;
    use lifelong_env::shift::ShiftKind;
    use lifelong_rundir::files;

    fn walk_jellybean(
        kind: ShiftKind,
        name: &str,
        steps: u64,
    ) -> (WalkRecord, Vec<(u64, String)>, String) {
        let dir = std::env::temp_dir().join(format!("lifelong-walk-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let world = WorldConfig::JellyBean(JellyBeanConfig::default());
        let shift = ScheduledShift {
            name: name.into(),
            kind,
            schedule: Schedule::Toggle { period: 100 },
        };
        let plan = ShiftPlan::new(WorldKind::JellyBean, vec![shift]).unwrap();
        let env = Env::new(&world, 3).unwrap();
        let mut core = EnvCore::new(env, plan, crate::SOFT_HORIZON, steps, 50).unwrap();
        let mut policy = Walker::for_world(&world, false, 3, 3 ^ 0x5EED);
        let mut metrics =
            CsvWriter::create(&dir.join(files::METRICS), core.metrics_header()).unwrap();
        let mut shifts =
            CsvWriter::create(&dir.join(files::SHIFTS), &files::SHIFTS_HEADER).unwrap();
        let mut said = Vec::new();
        let record = walk(
            &mut core,
            &mut policy,
            steps,
            &mut metrics,
            &mut shifts,
            |step, what| said.push((step, what.to_string())),
        )
        .unwrap();
        let shifts_csv = std::fs::read_to_string(dir.join(files::SHIFTS)).unwrap();
        let metrics_rows = std::fs::read_to_string(dir.join(files::METRICS))
            .unwrap()
            .lines()
            .count();
        assert_eq!(
            metrics_rows,
            1 + (steps / 50) as usize,
            "header and a row per 50 steps"
        );
        std::fs::remove_dir_all(&dir).unwrap();
        (record, said, shifts_csv)
    }

    #[test]
    fn phases_split_at_each_event_and_an_inversion_turns_the_items_rewards_round() {
        let (record, said, shifts_csv) =
            walk_jellybean(ShiftKind::RewardInversion, "reward_inversion", 250);
        assert_eq!(
            said,
            [
                (100, "reward_inversion on".to_string()),
                (200, "reward_inversion off".to_string())
            ]
        );
        let spans: Vec<_> = record
            .phases
            .iter()
            .map(|p| (p.from, p.steps, p.label.as_str()))
            .collect();
        assert_eq!(
            spans,
            [
                (0, 100, "start"),
                (100, 100, "reward_inversion on"),
                (200, 50, "reward_inversion off")
            ]
        );
        // JellyBean-Base's only rewards are its items': green +1 and red -1, the other way
        // round while inverted.
        let [before, inverted, after] = &record.phases[..] else {
            panic!()
        };
        assert!(
            before.bananas > 0 && inverted.bananas > 0,
            "{:?}",
            record.phases
        );
        for p in [before, after] {
            assert_eq!(p.reward, p.bananas as f64 - p.onions as f64, "{p:?}");
        }
        assert_eq!(
            inverted.reward,
            inverted.onions as f64 - inverted.bananas as f64,
            "{inverted:?}"
        );
        assert_eq!(shifts_csv.lines().count(), 3, "{shifts_csv}");
        assert!(
            record
                .views
                .starts_with("step 100: the view before and after reward_inversion on\n"),
            "{}",
            record.views
        );
    }

    #[test]
    fn an_observation_shift_keeps_the_view_before_and_after() {
        let (record, _, _) = walk_jellybean(ShiftKind::ColourSwap, "colour_swap", 150);
        let first = record.views.lines().next().unwrap();
        assert_eq!(first, "step 100: the view before and after colour_swap on");
        // The agent's own cell, and the 11 rows of 11 cells side by side.
        let rows: Vec<_> = record.views.lines().skip(2).take(11).collect();
        assert!(
            rows.iter().all(|r| r.contains("   ->   ")),
            "{}",
            record.views
        );
        assert_eq!(record.views.matches('A').count(), 2, "{}", record.views);
    }

    #[test]
    fn the_view_is_drawn_front_at_the_top() {
        // A 2x2 view: cell (i, j) at (i * 2 + j) * 3; j = 1 is the front row.
        let cell = |i: usize, j: usize| (i * 2 + j) * 3;
        let mut obs = vec![0.0; 12];
        obs[cell(0, 1) + 1] = 1.0; // green, front left
        obs[cell(1, 0) + 2] = 1.0; // agent, back right
        assert_eq!(render_ascii(&obs, 2), ["g . ", ". A "]);
    }
}
