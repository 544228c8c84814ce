//! The environment node's shell: steps from the world to the actor in lock-step with its
//! actions, shifts at their exact step, injections from the scheduler answered, and the
//! world's files (`metrics.csv`, `shifts.csv`, `actions.u8`) written; the world is
//! `lifelong_shift::EnvCore`.

use super::wait;
use crate::fit::RunShape;
use crate::link_messages::{ActionMsg, ControlMsg, StepMsg};
use crate::links::Link;
use crate::links::NodeName;
use crate::node_context::{
    Csv, MaybePublisher, NodeContext, NodeError, let_readers_catch_up, topics,
};
use lifelong_bus::link::{Receiver, Sender};
use lifelong_bus::qos;
use lifelong_env::Env;
use lifelong_msgs as msgs;
use lifelong_rundir::files;
use lifelong_shift::{EnvCore, ShiftPlan};
use std::sync::atomic::Ordering;

/// How often the environment tells the scheduler it is still stepping.
pub const ALIVE_EVERY: std::time::Duration = std::time::Duration::from_secs(1);

/// The environment node's links. In every ports struct the receivers come first: fields drop
/// in order, and a DDS sender waits for its readers to leave when dropped.
pub struct EnvPorts {
    /// Actions in, one per step.
    pub actions: Box<dyn Receiver<ActionMsg>>,
    /// Injections in from the scheduler.
    pub control_in: Box<dyn Receiver<ControlMsg>>,
    /// Observations out, one per step.
    pub steps: Box<dyn Sender<StepMsg>>,
    /// Replies out to the scheduler.
    pub control_out: Box<dyn Sender<ControlMsg>>,
}

/// What the environment node reports at the end.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvReport {
    /// Steps taken.
    pub steps: u64,
    /// Sum of rewards.
    pub reward_sum: f64,
    /// Shift events logged (scheduled and injected).
    pub events: usize,
}

/// Steps the world in lock-step with the actor, applies shifts at their exact steps, answers
/// injections, and writes `metrics.csv` and `shifts.csv`.
pub fn run_env(ctx: &NodeContext, mut ports: EnvPorts) -> Result<EnvReport, NodeError> {
    let spec = &ctx.spec;
    let config = &spec.config;
    let fit = RunShape::of(spec);
    let ros = ctx.ros_node(NodeName::Env)?;
    let events_out =
        MaybePublisher::<msgs::ShiftEvent>::new(&ros, topics::SHIFT_EVENTS, qos::signal_writer())?;
    let progress_out =
        MaybePublisher::<msgs::Progress>::new(&ros, topics::PROGRESS, qos::signal_writer())?;
    // Should `/clock` exist in this participant with another type (a user's node beside ours),
    // there is no sim time rather than a failed run.
    let clock_out = MaybePublisher::<msgs::Clock>::new(&ros, topics::CLOCK, qos::signal())
        .unwrap_or_else(|e| {
            tracing::warn!("no /clock: {e}");
            MaybePublisher::none()
        });

    let plan = ShiftPlan::new(config.world.kind(), config.shifts.clone())
        .expect("the config checked its shifts");
    let env = Env::new(&config.world, spec.seed)?;
    let mut core = EnvCore::new(
        env,
        plan,
        config.steps.soft_horizon,
        spec.total_steps,
        config.steps.metrics_interval,
    )
    .expect("plan and world come from one config");
    let mut metrics = ctx.csv(files::METRICS, core.metrics_header())?;
    let mut shifts = ctx.tailed_csv(files::SHIFTS, &files::SHIFTS_HEADER)?;
    let mut logged = 0;
    let mut log_events = |core: &mut EnvCore, shifts: &mut Csv| -> Result<(), NodeError> {
        for e in core.take_events() {
            logged += 1;
            shifts.text_row(&e.csv_fields())?;
            tracing::info!(
                step = e.step,
                "shift {} {} (intensity {})",
                e.name,
                e.kind.name(),
                e.intensity
            );
            events_out.publish(e.to_msg());
        }
        Ok(())
    };
    log_events(&mut core, &mut shifts)?;

    // The action log (one byte per step) is what a resumed run replays its first steps from.
    let log_path = spec.run_dir.join(files::ACTIONS);
    let replay: Vec<u8> = match spec.resume_step {
        Some(t) => {
            let mut log = std::fs::read(&log_path).map_err(|source| NodeError::Io {
                path: log_path.clone(),
                source,
            })?;
            if (log.len() as u64) < t {
                return Err(NodeError::Unsupported(format!(
                    "{} holds {} actions: resuming at step {t} needs that many",
                    log_path.display(),
                    log.len()
                )));
            }
            log.truncate(t as usize);
            log
        }
        None => Vec::new(),
    };
    let log_io = |source| NodeError::Io {
        path: log_path.clone(),
        source,
    };
    // On resume the log keeps its first t actions (the ones replayed, and rewritten unchanged as
    // the replay goes): a resume that fails later loses none of them.
    let log_file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(&log_path)
        .and_then(|f| f.set_len(replay.len() as u64).map(|()| f))
        .map_err(log_io)?;
    let mut action_log = std::io::BufWriter::new(log_file);

    let mut obs = vec![0.0f32; core.world().env().obs_len()];
    core.observe(&mut obs);
    let (mut reward, mut horizon_end) = (0.0f32, false);
    let mut alive_sent: Option<std::time::Instant> = None;
    for t in 0..spec.total_steps {
        // A sign of life for the scheduler about once a second (the clock read every 256
        // steps); it changes nothing the run computes or writes.
        if t % 256 == 0 && alive_sent.is_none_or(|at| at.elapsed() >= ALIVE_EVERY) {
            ports.control_out.send(&ControlMsg::Alive { step: t })?;
            alive_sent = Some(std::time::Instant::now());
        }
        while let Some(msg) = ports.control_in.try_recv()? {
            if let ControlMsg::Inject(command) = msg {
                let result = core.inject(&command).map_err(|e| e.to_string());
                ports.control_out.send(&ControlMsg::InjectReply {
                    request_id: command.request_id.clone(),
                    result,
                })?;
            }
        }
        let replay_action = replay.get(t as usize).map(|&a| a as u32);
        ports.steps.send(&StepMsg {
            step: t,
            obs: obs.clone(),
            reward,
            horizon_end,
            last: false,
            replay_action,
        })?;
        let action = wait(ports.actions.as_mut(), ctx, Link::Actions)?;
        fit.action_msg(&action)
            .map_err(|reason| NodeError::misfit(Link::Actions, reason))?;
        if action.step != t || replay_action.is_some_and(|a| a != action.action) {
            return Err(lifelong_bus::link::LinkError::Transport {
                link: Link::Actions.name().into(),
                reason: format!(
                    "action {} for step {} arrived at step {t} (replaying {replay_action:?})",
                    action.action, action.step
                ),
            }
            .into());
        }
        // Actions are indices below 256 (3 for JellyBean, 2 for CartPole; the world checks).
        std::io::Write::write_all(&mut action_log, &[action.action.min(255) as u8])
            .map_err(log_io)?;
        let stepped = core.step(action.action as usize, &mut obs)?;
        reward = stepped.transition.outcome.reward as f32;
        // A world's numbers out of range (a CartPole that integrated to infinities) stop the
        // run at the step, rather than feeding NaN to every node after it.
        if !reward.is_finite() || obs.iter().any(|v| !v.is_finite()) {
            return Err(NodeError::Diverged(format!(
                "the world's reward ({reward}) or observation is not finite after step {t}"
            )));
        }
        horizon_end = stepped.transition.horizon_end;
        if core.has_events() {
            log_events(&mut core, &mut shifts)?;
        }
        let done = t + 1;
        ctx.live.step.store(done, Ordering::Relaxed);
        if spec.is_checkpoint_boundary(done) {
            std::io::Write::flush(&mut action_log).map_err(log_io)?;
        }
        if let Some(row) = stepped.metrics {
            row.write(&mut metrics)?;
            ctx.live
                .reward_milli
                .store((row.reward_mean * 1000.0).round() as i64, Ordering::Relaxed);
            clock_out.publish(msgs::Clock {
                clock: msgs::Time::from_step(done),
            });
            progress_out.publish(msgs::Progress {
                stamp: msgs::Time::from_step(done),
                run: spec.namespace.clone(),
                node: "env".into(),
                step: done,
                metrics: vec![msgs::Metric {
                    name: "rollout/reward_mean".into(),
                    value: row.reward_mean,
                }],
            });
        }
    }
    std::io::Write::flush(&mut action_log).map_err(log_io)?;
    ports.steps.send(&StepMsg {
        step: spec.total_steps,
        obs,
        reward,
        horizon_end,
        last: true,
        replay_action: None,
    })?;
    ports.control_out.send(&ControlMsg::Finished)?;
    metrics.flush()?;
    shifts.flush()?;
    let_readers_catch_up(&[&events_out, &progress_out, &clock_out]);
    Ok(EnvReport {
        steps: spec.total_steps,
        reward_sum: core.reward_sum(),
        events: logged,
    })
}
