//! The shift scheduler node's shell: the plan published, commands taken from ROS, forwarded to
//! the environment and answered; the core is `lifelong_shift::SchedulerCore`.

use crate::link_messages::ControlMsg;
use crate::links::NodeName;
use crate::node_context::{MaybePublisher, NodeContext, NodeError, let_readers_catch_up, topics};
use lifelong_bus::link::{Receiver, Sender};
use lifelong_bus::qos;
use lifelong_msgs as msgs;
use lifelong_rundir::files;
use lifelong_shift::{Answer, SchedulerCore, ShiftPlan};
use std::time::Duration;

/// How long each turn of the scheduler's loop waits for the environment.
const POLL: Duration = Duration::from_millis(5);

/// The shift scheduler's links.
pub struct SchedulerPorts {
    /// Replies in from the environment.
    pub control_in: Box<dyn Receiver<ControlMsg>>,
    /// Injections out to the environment.
    pub control_out: Box<dyn Sender<ControlMsg>>,
    /// Commands from inside the process (tests, the launcher), besides the ROS topic.
    pub local_commands: Option<Box<dyn Receiver<msgs::ShiftCommand>>>,
}

/// Publishes the shift plan, takes ShiftCommands on `<ns>/shift/inject`, has the environment
/// apply them at an exact step, answers each with a CommandResult on `<ns>/shift/result`, and
/// writes `commands.csv`.
pub fn run_scheduler(ctx: &NodeContext, mut ports: SchedulerPorts) -> Result<usize, NodeError> {
    let spec = &ctx.spec;
    let ros = ctx.ros_node(NodeName::ShiftScheduler)?;
    let schedule_out =
        MaybePublisher::<msgs::ShiftSchedule>::new(&ros, topics::SHIFT_SCHEDULE, qos::state())?;
    let results_out =
        MaybePublisher::<msgs::CommandResult>::new(&ros, topics::SHIFT_RESULT, qos::control())?;
    let commands_in = match &ros {
        Some(n) => Some(
            n.lock()
                .unwrap_or_else(|e| e.into_inner())
                .subscription::<msgs::ShiftCommand>(topics::SHIFT_INJECT, qos::inject())?,
        ),
        None => None,
    };
    let plan = ShiftPlan::new(spec.config.world.kind(), spec.config.shifts.clone())
        .expect("the config checked its shifts");
    let mut core = SchedulerCore::new(plan, &spec.namespace);
    schedule_out.publish(core.schedule());
    let mut log = ctx.tailed_csv(files::COMMANDS, &files::COMMANDS_HEADER)?;
    let mut answer = |a: Answer| -> Result<(), NodeError> {
        if a.repeat {
            tracing::info!(
                "shift command {:?} came again: answered again as before",
                a.command.request_id
            );
            results_out.publish(a.result);
            return Ok(());
        }
        if let Some(schedule) = &a.schedule {
            schedule_out.publish(schedule.clone());
        }
        if a.result.accepted {
            tracing::info!(
                "shift command {:?} accepted: takes effect at step {}",
                a.command.request_id,
                a.result.effective_step
            );
        } else {
            tracing::warn!(
                "shift command {:?} rejected: {}",
                a.command.request_id,
                a.result.reason
            );
        }
        if a.result.accepted {
            crate::fault::point(crate::fault::SCHEDULER_ACCEPTED_UNLOGGED);
        }
        // On disk before the answer goes out: a scheduler killed in between leaves the row, so
        // a resume still sees the accepted command.
        a.write(&mut log)?;
        results_out.publish(a.result);
        Ok(())
    };
    // The environment says it is alive every second while it steps, and waits at most the
    // patience for any one message itself; silence for twice that means it is gone (on another
    // host, nothing else would tell this node).
    let silence_limit = 2 * spec.patience;
    let mut silence = super::Silence::new(silence_limit);
    loop {
        if ctx.live.stopped() {
            return Err(NodeError::Stopped);
        }
        if silence.exceeded(POLL) {
            return Err(NodeError::Silent {
                link: crate::links::Link::ControlToScheduler,
                peer: NodeName::Env,
                seconds: silence_limit.as_secs(),
            });
        }
        let mut incoming = Vec::new();
        if let Some(sub) = &commands_in {
            while let Some(c) = sub.try_take() {
                incoming.push(c);
            }
        }
        if let Some(local) = &mut ports.local_commands {
            while let Some(c) = local.try_recv()? {
                incoming.push(c);
            }
        }
        for command in incoming {
            tracing::info!(
                "shift command {:?}: {} at step {}",
                command.request_id,
                command.shift.kind,
                command.at_step
            );
            if let Some(at_once) = core.submit(command) {
                answer(at_once)?;
            }
        }
        while let Some(command) = core.next_to_send() {
            ports.control_out.send(&ControlMsg::Inject(command))?;
        }
        let message = ports.control_in.recv_timeout(POLL)?;
        if message.is_some() {
            silence.heard();
        }
        match message {
            Some(ControlMsg::InjectReply { request_id, result }) => {
                if let Some(a) = core.reply(&request_id, result) {
                    answer(a)?;
                }
            }
            Some(ControlMsg::Finished) => {
                for a in core.finish() {
                    answer(a)?;
                }
                log.flush()?;
                let_readers_catch_up(&[&schedule_out, &results_out]);
                return Ok(core.answered());
            }
            Some(ControlMsg::Inject(_) | ControlMsg::Alive { .. }) | None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node_context::{Live, RunSpec};
    use lifelong_bus::link::mem_link;
    use std::sync::Arc;
    use std::time::Instant;

    fn context(name: &str) -> NodeContext {
        let config = lifelong_config::load_str(
            "world: {kind: cartpole}\nalgorithm: random\n",
            "t.yaml",
            name,
            &lifelong_config::Overrides::default(),
        )
        .unwrap();
        let dir = std::env::temp_dir().join(format!("lifelong-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let spec = RunSpec {
            namespace: RunSpec::default_namespace(&config.name, 1),
            seed: 1,
            total_steps: 100,
            run_dir: dir,
            patience: Duration::from_secs(1),
            resume_step: None,
            config,
        };
        NodeContext::for_process(spec, None, Arc::new(Live::default()))
    }

    #[test]
    fn a_silent_environment_ends_the_scheduler_naming_it_and_a_live_one_does_not() {
        // Nothing from the environment: after twice the patience (2 s) the scheduler stops and
        // names the node it waited for.
        let ctx = context("silent-env");
        let (_env_side, mut from_env) = mem_link::<ControlMsg>("control_to_scheduler", 1);
        let (to_env, _env_reads) = mem_link::<ControlMsg>("control_to_env", 1);
        let ports = SchedulerPorts {
            control_in: Box::new(from_env.remove(0)),
            control_out: Box::new(to_env),
            local_commands: None,
        };
        let started = Instant::now();
        let e = run_scheduler(&ctx, ports).unwrap_err();
        let waited = started.elapsed();
        assert!(
            matches!(
                e,
                NodeError::Silent {
                    peer: NodeName::Env,
                    seconds: 2,
                    ..
                }
            ),
            "{e}"
        );
        assert!(
            e.to_string()
                .contains("nothing arrived from the env node for 2 s: it has stopped"),
            "{e}"
        );
        assert!(waited >= Duration::from_secs(2) && waited < Duration::from_secs(10));
        // An environment that says it is alive every half second for 3 s, then finishes: the
        // scheduler waits it out and ends cleanly.
        let ctx = context("live-env");
        let (mut env_side, mut from_env) = mem_link::<ControlMsg>("control_to_scheduler", 1);
        let (to_env, _env_reads) = mem_link::<ControlMsg>("control_to_env", 1);
        let env = std::thread::spawn(move || {
            for step in 0..6 {
                env_side.send(&ControlMsg::Alive { step }).unwrap();
                std::thread::sleep(Duration::from_millis(500));
            }
            env_side.send(&ControlMsg::Finished).unwrap();
        });
        let ports = SchedulerPorts {
            control_in: Box::new(from_env.remove(0)),
            control_out: Box::new(to_env),
            local_commands: None,
        };
        assert_eq!(run_scheduler(&ctx, ports).unwrap(), 0);
        env.join().unwrap();
        for c in [context("silent-env"), ctx] {
            let _ = std::fs::remove_dir_all(&c.spec.run_dir);
        }
    }
}
