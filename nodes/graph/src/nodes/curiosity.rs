//! The curiosity node's shell: rollouts in, changepoint detections published and logged,
//! and with Reactive Exploration the intrinsic rewards sent to the learner; the core is
//! [`lifelong_curiosity::CuriosityCore`].

use super::wait;
use crate::fit::RunShape;
use crate::link_messages::{IntrinsicMsg, RolloutMsg};
use crate::links::Link;
use crate::links::NodeName;
use crate::live_settings::LiveKnobs;
use crate::node_context::{
    Csv, MaybePublisher, NodeContext, NodeError, let_readers_catch_up, topics,
};
use lifelong_bus::link::{Receiver, Sender};
use lifelong_bus::qos;
use lifelong_curiosity::world_stats::{self, RolloutView};
use lifelong_curiosity::{CuriosityCore, Rollout, Signal};
use lifelong_msgs as msgs;
use lifelong_rundir::files;

/// The curiosity node's links.
pub struct CuriosityPorts {
    /// Rollouts in.
    pub rollouts: Box<dyn Receiver<RolloutMsg>>,
    /// Intrinsic rewards out to the learner (runs with Reactive Exploration only).
    pub intrinsic: Option<Box<dyn Sender<IntrinsicMsg>>>,
}

/// Where each detector evaluation goes: `detector_signals.csv` (all), `changepoints.csv`
/// (detections), the Changepoint topic (all), and the launcher's progress line.
struct Signals<'a> {
    ctx: &'a NodeContext,
    all: Csv,
    found: Csv,
    out: MaybePublisher<msgs::Changepoint>,
    detections: usize,
}

impl Signals<'_> {
    fn report(&mut self, signals: &[Signal]) -> Result<(), NodeError> {
        for s in signals {
            let (step, name, component, value, d) =
                (s.step, s.detector, &s.component, s.value, s.detection);
            self.all.row(&[
                &step,
                &name,
                component,
                &value,
                &d.score,
                &d.threshold,
                &(d.detected as u8),
            ])?;
            if d.detected {
                self.detections += 1;
                self.found
                    .row(&[&step, &name, component, &value, &d.score, &d.threshold])?;
                tracing::info!(step, "changepoint in {component} (score {:.2})", d.score);
                *self.ctx.live.last_changepoint.lock().expect("not poisoned") =
                    Some((step, component.clone()));
            }
            self.out.publish(msgs::Changepoint {
                stamp: msgs::Time::from_step(step),
                step,
                detector: name.into(),
                component: component.clone(),
                score: d.score,
                threshold: d.threshold,
                detected: d.detected,
            });
        }
        Ok(())
    }
}

/// Runs the changepoint detectors, and with Reactive Exploration the curiosity models
/// ([`CuriosityCore`]): per rollout, with curiosity, the intrinsic rewards go to the learner
/// (it waits for them) before anything else, and the models train while the learner updates
/// the policy. Writes `detector_signals.csv`, `changepoints.csv` and, with curiosity,
/// `curiosity.csv`.
pub fn run_curiosity(ctx: &NodeContext, mut ports: CuriosityPorts) -> Result<usize, NodeError> {
    let ros = ctx.ros_node(NodeName::Curiosity)?;
    let config = &ctx.spec.config;
    let fit = RunShape::of(&ctx.spec);
    // The curiosity models train with Adam too: without this their updates slow down by a
    // third once the second moments turn subnormal (measured in the node: Adam 26% of its time).
    lifelong_nn::cpu::flush_subnormals();
    let mut core = CuriosityCore::new(
        world_stats::for_world(&config.world),
        &config.changepoint,
        lifelong_curiosity::Reactive::for_run(config, ctx.spec.seed),
    );
    let mut curiosity_csv = match core.curiosity_header() {
        Some(header) => Some(ctx.csv(files::CURIOSITY, &header)?),
        None => None,
    };
    let mut signals = Signals {
        ctx,
        all: ctx.csv(files::DETECTOR_SIGNALS, &files::DETECTOR_SIGNALS_HEADER)?,
        found: ctx.tailed_csv(files::CHANGEPOINTS, &files::CHANGEPOINTS_HEADER)?,
        out: MaybePublisher::<msgs::Changepoint>::new(
            &ros,
            topics::CHANGEPOINT,
            qos::signal_writer(),
        )?,
        detections: 0,
    };
    let mut knobs = LiveKnobs::new(ctx, NodeName::Curiosity, ros.clone())?;
    loop {
        let next = wait(ports.rollouts.as_mut(), ctx, Link::Rollouts)?;
        fit.rollout(&next)
            .map_err(|reason| NodeError::misfit(Link::Rollouts, reason))?;
        for (name, value) in knobs.at(next.first_step)? {
            if let Err(reason) = core.retune(&name, value) {
                tracing::warn!("live setting not changed: {reason}");
            }
        }
        let rollout = Rollout {
            first_step: next.first_step,
            view: RolloutView {
                obs: &next.obs,
                obs_len: next.obs_len,
                actions: &next.actions,
                rewards: &next.rewards,
            },
            last: next.last,
        };
        if let Some(mut scored) = core.score(&rollout) {
            // The learner waits for these: sent before anything else. Training needs only their
            // means, which the core took when it scored, so the rewards move into the message.
            if !next.last
                && let Some(tx) = ports.intrinsic.as_mut()
            {
                tx.send(&IntrinsicMsg {
                    first_step: next.first_step,
                    state: std::mem::take(&mut scored.scores.state),
                    reward: std::mem::take(&mut scored.scores.reward),
                })?;
            }
            signals.report(&scored.signals)?;
            if !next.last
                && let Some(row) = core.train(&rollout, &scored)
                && let Some(csv) = curiosity_csv.as_mut()
            {
                row.write(csv)?;
            }
        }
        signals.report(&core.watch(&rollout))?;
        if next.last {
            signals.all.flush()?;
            signals.found.flush()?;
            if let Some(csv) = curiosity_csv.as_mut() {
                csv.flush()?;
            }
            let_readers_catch_up(&[&signals.out]);
            return Ok(signals.detections);
        }
    }
}
