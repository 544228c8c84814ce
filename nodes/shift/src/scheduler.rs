//! The shift scheduler node's core: ShiftCommands in, forwarded to the environment a few at a
//! time, and one answer for each, with the plan as it stands after an accepted one. It opens no
//! link and no topic: the node shell feeds it commands and the environment's replies, and
//! writes and publishes the answers it returns.
//!
//! A command sent again, the same in every field, is taken once: senders re-send until an
//! answer comes (a command written while the scheduler's reader is still matching the writer
//! can be lost on the way, as DDS keeps no history for a volatile reader), so a copy that
//! arrives while the first waits is dropped, and one that arrives after the answer gets that
//! answer again, neither logged nor applied twice.

use crate::plan::ShiftPlan;
use lifelong_msgs as msgs;
use lifelong_rundir::{CsvWriter, RunDirError};
use std::collections::VecDeque;

/// Commands sent to the environment and not answered yet, at most: fewer than a control link's
/// buffer (16 samples over shared memory), so a burst can fill neither control link and neither
/// side ever waits for the other to drain (a burst used to stop the run).
pub const IN_FLIGHT: usize = 8;
/// Commands waiting in the scheduler, at most; more are refused at once with the reason.
pub const MAX_QUEUED: usize = 4096;
/// Answered commands remembered for re-sends, at most (the oldest are forgotten first).
pub const REMEMBERED: usize = 4096;

/// The answer to one command: the row of `commands.csv`, the CommandResult to publish, and the
/// plan to publish again when the command was accepted.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// The command as it came in.
    pub command: msgs::ShiftCommand,
    /// What the sender is told.
    pub result: msgs::CommandResult,
    /// The plan, the accepted shift included, for late readers of the schedule topic.
    pub schedule: Option<msgs::ShiftSchedule>,
    /// The answer given before to the same command, sent again for a copy of it: published
    /// only, neither logged nor counted again.
    pub repeat: bool,
}

impl Answer {
    /// Writes the `commands.csv` row (`files::COMMANDS_HEADER`).
    pub fn write(&self, csv: &mut CsvWriter) -> Result<(), RunDirError> {
        let (c, r) = (&self.command, &self.result);
        csv.row(&[
            &c.request_id,
            &c.shift.kind,
            &c.at_step,
            &c.duration_steps,
            &(r.accepted as u8),
            &r.effective_step,
            &r.reason,
        ])
    }
}

/// Commands queued, in flight and answered, and the plan that accepted ones join.
#[derive(Debug, Clone)]
pub struct SchedulerCore {
    plan: ShiftPlan,
    run: String,
    in_flight: Vec<msgs::ShiftCommand>,
    queued: VecDeque<msgs::ShiftCommand>,
    answered: usize,
    /// The last [`REMEMBERED`] commands answered, as they came in, with their answers.
    remembered: VecDeque<(msgs::ShiftCommand, msgs::CommandResult)>,
}

impl SchedulerCore {
    /// The scheduler of run `run` (its namespace) under `plan`.
    pub fn new(plan: ShiftPlan, run: &str) -> Self {
        SchedulerCore {
            plan,
            run: run.to_string(),
            in_flight: Vec::new(),
            queued: VecDeque::new(),
            answered: 0,
            remembered: VecDeque::new(),
        }
    }

    /// The plan as a ShiftSchedule message.
    pub fn schedule(&self) -> msgs::ShiftSchedule {
        self.plan.to_msg(&self.run)
    }

    /// Commands answered so far.
    pub fn answered(&self) -> usize {
        self.answered
    }

    /// Takes a command in. It waits its turn, or is refused at once when [`MAX_QUEUED`] wait.
    /// A copy of a command waiting or in flight is dropped; a copy of one answered gets that
    /// answer again ([`Answer::repeat`]).
    pub fn submit(&mut self, command: msgs::ShiftCommand) -> Option<Answer> {
        if self.in_flight.contains(&command) || self.queued.contains(&command) {
            return None;
        }
        if let Some((_, result)) = self.remembered.iter().rev().find(|(c, _)| *c == command) {
            let result = result.clone();
            return Some(Answer {
                command: bounded_command(command),
                result,
                schedule: None,
                repeat: true,
            });
        }
        if self.queued.len() >= MAX_QUEUED {
            let reason = format!(
                "{MAX_QUEUED} shift commands are already waiting for the environment: send fewer \
                 at a time"
            );
            let refused = self.answer(command, Err(reason));
            // Refused for now, not for good: a copy sent later waits its turn.
            self.remembered.pop_back();
            return Some(refused);
        }
        self.queued.push_back(command);
        None
    }

    /// The next command to send to the environment, while fewer than [`IN_FLIGHT`] wait for
    /// its reply.
    pub fn next_to_send(&mut self) -> Option<msgs::ShiftCommand> {
        if self.in_flight.len() >= IN_FLIGHT {
            return None;
        }
        let command = self.queued.pop_front()?;
        self.in_flight.push(command.clone());
        Some(command)
    }

    /// The environment's reply to a command sent: the step it takes effect at, or why not. A
    /// reply to no command in flight is no answer.
    pub fn reply(&mut self, request_id: &str, result: Result<u64, String>) -> Option<Answer> {
        let k = self
            .in_flight
            .iter()
            .position(|c| c.request_id == request_id)?;
        let command = self.in_flight.remove(k);
        Some(self.answer(command, result))
    }

    /// The run ended: every command not answered yet is refused.
    pub fn finish(&mut self) -> Vec<Answer> {
        let open: Vec<_> = self
            .in_flight
            .drain(..)
            .chain(self.queued.drain(..))
            .collect();
        open.into_iter()
            .map(|c| {
                let reason = "the run ended before the command could take effect";
                self.answer(c, Err(reason.into()))
            })
            .collect()
    }

    fn answer(&mut self, raw: msgs::ShiftCommand, result: Result<u64, String>) -> Answer {
        self.answered += 1;
        let command = bounded_command(raw.clone());
        let (accepted, effective_step, reason) = match result {
            Ok(step) => (true, step, String::new()),
            Err(reason) => (false, 0, reason),
        };
        // The environment's plan took the shift at `effective_step`; this copy of the plan
        // follows it so that late readers of the schedule see it.
        let at = msgs::ShiftCommand {
            at_step: effective_step,
            ..command.clone()
        };
        let schedule =
            (accepted && self.plan.inject(&at, effective_step).is_ok()).then(|| self.schedule());
        let result = msgs::CommandResult {
            request_id: command.request_id.clone(),
            accepted,
            effective_step,
            reason,
        };
        if self.remembered.len() >= REMEMBERED {
            self.remembered.pop_front();
        }
        self.remembered.push_back((raw, result.clone()));
        Answer {
            result,
            command,
            schedule,
            repeat: false,
        }
    }
}

/// What a stranger sent, kept only bounded and printable: a 5 MB request id or kind went whole
/// into commands.csv (which users tail) and back out on the result topic, control characters
/// and all. A valid command's id and kind are unchanged by this.
fn bounded_command(command: msgs::ShiftCommand) -> msgs::ShiftCommand {
    msgs::ShiftCommand {
        request_id: bounded(&command.request_id, MAX_REQUEST_ID),
        shift: msgs::ShiftSpec {
            kind: bounded(&command.shift.kind, MAX_KIND),
            ..command.shift
        },
        ..command
    }
}

use crate::plan::MAX_REQUEST_ID;

/// Longer than any shift kind's name.
const MAX_KIND: usize = 32;

/// `text` as it may be logged and echoed: control characters escaped (`\u{1b}`), and cut to
/// `max` bytes with how long it was, when it is longer.
pub fn bounded(text: &str, max: usize) -> String {
    let mut out = String::new();
    for c in text.chars() {
        let piece: String = if c.is_control() {
            c.escape_unicode().collect()
        } else {
            c.into()
        };
        if out.len() + piece.len() > max {
            return format!("{out}...[{} bytes]", text.len());
        }
        out.push_str(&piece);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use lifelong_env::WorldKind;

    fn rotation(id: &str) -> msgs::ShiftCommand {
        msgs::ShiftCommand {
            request_id: id.into(),
            shift: msgs::ShiftSpec {
                kind: msgs::ShiftSpec::KIND_ROTATION.into(),
                rotation_degrees: 90,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    fn core() -> SchedulerCore {
        SchedulerCore::new(
            ShiftPlan::new(WorldKind::JellyBean, Vec::new()).unwrap(),
            "r",
        )
    }

    #[test]
    fn a_command_sent_again_is_taken_once_and_its_answer_repeated() {
        let mut s = core();
        assert_eq!(s.submit(rotation("a")), None);
        // A copy while it waits, and while it is in flight: dropped.
        assert_eq!(s.submit(rotation("a")), None);
        assert_eq!(s.next_to_send().unwrap().request_id, "a");
        assert_eq!(s.submit(rotation("a")), None);
        assert_eq!(s.next_to_send(), None, "sent to the environment once");
        let first = s.reply("a", Ok(300)).unwrap();
        assert!(!first.repeat && first.result.accepted);
        // A copy after the answer: the same answer, marked as a repeat, nothing sent.
        let again = s.submit(rotation("a")).unwrap();
        assert!(again.repeat);
        assert_eq!(again.result, first.result);
        assert_eq!(again.schedule, None);
        assert_eq!(s.next_to_send(), None);
        assert_eq!(s.answered(), 1);
        // The same id with another shift is a new command (the environment refuses the reuse).
        let mut other = rotation("a");
        other.shift.rotation_degrees = 180;
        assert_eq!(s.submit(other), None);
        assert_eq!(s.next_to_send().unwrap().shift.rotation_degrees, 180);
    }

    #[test]
    fn a_copy_of_a_command_refused_for_a_full_queue_waits_its_turn() {
        let mut s = core();
        for k in 0..MAX_QUEUED {
            assert_eq!(s.submit(rotation(&format!("c{k}"))), None);
        }
        let full = s.submit(rotation("late")).unwrap();
        assert!(!full.result.accepted && !full.repeat);
        s.next_to_send();
        assert_eq!(s.submit(rotation("late")), None, "queued this time");
    }

    #[test]
    fn at_most_in_flight_commands_wait_for_the_environment() {
        let mut s = core();
        for k in 0..20 {
            assert_eq!(s.submit(rotation(&format!("c{k}"))), None);
        }
        let sent: Vec<_> = std::iter::from_fn(|| s.next_to_send()).collect();
        assert_eq!(sent.len(), IN_FLIGHT);
        assert_eq!(sent[0].request_id, "c0", "in the order they came");
        // One reply frees one place.
        let a = s.reply("c3", Ok(120)).unwrap();
        assert!(a.result.accepted);
        assert_eq!(a.result.effective_step, 120);
        assert_eq!(
            s.next_to_send().unwrap().request_id,
            format!("c{IN_FLIGHT}")
        );
        assert_eq!(s.next_to_send(), None);
    }

    #[test]
    fn an_accepted_command_joins_the_published_plan_and_a_refused_one_does_not() {
        let mut s = core();
        assert!(s.schedule().shifts.is_empty());
        s.submit(rotation("yes"));
        s.submit(rotation("no"));
        s.next_to_send();
        s.next_to_send();
        let refused = s.reply("no", Err("not now".into())).unwrap();
        assert_eq!(
            (refused.result.accepted, refused.result.reason.as_str()),
            (false, "not now")
        );
        assert_eq!(refused.schedule, None);
        let accepted = s.reply("yes", Ok(500)).unwrap();
        let schedule = accepted.schedule.expect("the plan as it now stands");
        assert_eq!(schedule.shifts.len(), 1);
        assert_eq!(s.answered(), 2);
    }

    #[test]
    fn replies_to_no_command_are_ignored_and_the_end_refuses_the_rest() {
        let mut s = core();
        s.submit(rotation("a"));
        s.submit(rotation("b"));
        s.next_to_send();
        assert_eq!(s.reply("stranger", Ok(1)), None);
        let rest = s.finish();
        let ids: Vec<_> = rest.iter().map(|a| a.command.request_id.as_str()).collect();
        assert_eq!(ids, ["a", "b"], "in flight first, then queued");
        assert!(rest.iter().all(|a| !a.result.accepted));
        assert_eq!(s.answered(), 2);
    }

    #[test]
    fn a_full_queue_refuses_at_once() {
        let mut s = core();
        for k in 0..MAX_QUEUED {
            assert_eq!(s.submit(rotation(&k.to_string())), None);
        }
        let a = s.submit(rotation("one too many")).expect("refused at once");
        assert!(!a.result.accepted);
        assert!(
            a.result.reason.contains("send fewer at a time"),
            "{}",
            a.result.reason
        );
    }

    #[test]
    fn a_strangers_huge_or_control_laden_id_is_logged_bounded_and_escaped() {
        let mut s = core();
        let huge = "x".repeat(5_000_000);
        let mut answers = Vec::new();
        for id in [huge.as_str(), "\u{7}\u{1b}[31mred"] {
            assert!(s.submit(rotation(id)).is_none());
            let c = s.next_to_send().unwrap();
            answers.push(s.reply(&c.request_id, Err("refused".into())).unwrap());
        }
        let id = &answers[0].result.request_id;
        assert!(
            id.len() < 160 && id.ends_with("...[5000000 bytes]"),
            "{id:.200}"
        );
        assert_eq!(answers[0].command.request_id, *id);
        assert_eq!(answers[1].result.request_id, "\\u{7}\\u{1b}[31mred");
        // A valid id is left as it is.
        assert_eq!(bounded("exp-1_try.2", MAX_REQUEST_ID), "exp-1_try.2");
    }
}
