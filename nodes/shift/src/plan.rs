//! A run's shift plan: its scheduled shifts, in order, and the shifts injected while it runs.

use crate::schedule::{Schedule, ScheduleError};
use crate::spec::{SpecError, kind_from_spec, spec_from_kind};
use lifelong_env::WorldKind;
use lifelong_env::shift::{ShiftKind, ShiftState};
use lifelong_msgs as msgs;

/// A shift and when it is in force.
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduledShift {
    /// Name for logs and plots; unique within a plan.
    pub name: String,
    /// What changes.
    pub kind: ShiftKind,
    /// When.
    pub schedule: Schedule,
}

/// Where a shift came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// The run's schedule.
    Schedule,
    /// A ShiftCommand with this request id.
    Injected {
        /// The command's id.
        request_id: String,
    },
}

/// A shift that took effect at `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct ShiftEvent {
    /// First step at which the new state holds.
    pub step: u64,
    /// The scheduled shift's name, or `injected/<request_id>`.
    pub name: String,
    /// What changed.
    pub kind: ShiftKind,
    /// Its intensity from `step` on.
    pub intensity: f64,
    /// Schedule or injection.
    pub source: Source,
}

impl ShiftEvent {
    /// The event as the fields of a row of `shifts.csv`: step, name, kind, intensity, source
    /// (`schedule` or `injected`) and request id (empty for the schedule).
    pub fn csv_fields(&self) -> [String; 6] {
        let (source, id) = match &self.source {
            Source::Schedule => ("schedule", ""),
            Source::Injected { request_id } => ("injected", request_id.as_str()),
        };
        [
            self.step.to_string(),
            self.name.clone(),
            self.kind.name().to_string(),
            self.intensity.to_string(),
            source.to_string(),
            id.to_string(),
        ]
    }

    /// The event as the ROS message `lifelong_msgs/msg/ShiftEvent`.
    pub fn to_msg(&self) -> msgs::ShiftEvent {
        let (source, request_id) = match &self.source {
            Source::Schedule => (msgs::ShiftEvent::SOURCE_SCHEDULE, String::new()),
            Source::Injected { request_id } => {
                (msgs::ShiftEvent::SOURCE_INJECTED, request_id.clone())
            }
        };
        msgs::ShiftEvent {
            stamp: msgs::Time::from_step(self.step),
            step: self.step,
            name: self.name.clone(),
            shift: spec_from_kind(&self.kind),
            intensity: self.intensity,
            source: source.to_string(),
            request_id,
        }
    }
}

/// A plan that cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// A shift for another world.
    #[error("shift {name:?}: {source}")]
    Shift {
        /// The shift's name.
        name: String,
        /// What is wrong.
        source: lifelong_env::shift::ShiftError,
    },
    /// A bad schedule.
    #[error("shift {name:?}: {source}")]
    Schedule {
        /// The shift's name.
        name: String,
        /// What is wrong.
        source: ScheduleError,
    },
    /// An on/off shift on a schedule with intermediate intensities.
    #[error(
        "shift {name:?}: a {kind} shift is on or off, but a {schedule} schedule has intensities between 0 and 1: expected toggle, once or window"
    )]
    DiscreteOnContinuous {
        /// The shift's name.
        name: String,
        /// Its kind.
        kind: &'static str,
        /// Its schedule.
        schedule: &'static str,
    },
    /// Two shifts with one name.
    #[error("two shifts are named {0:?}: expected unique names")]
    DuplicateName(String),
    /// A ShiftSpec or schedule in a ShiftSchedule message that does not decode.
    #[error("shift {name:?}: {source}")]
    Spec {
        /// The shift's name.
        name: String,
        /// What is wrong.
        source: SpecError,
    },
    /// A ShiftSchedule message naming an unknown world or schedule kind.
    #[error("{field} is {value:?}: expected one of {expected}")]
    Unknown {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// What is accepted.
        expected: String,
    },
}

impl ScheduledShift {
    /// Checks the shift against its world and its schedule.
    pub fn validate(&self, world: WorldKind) -> Result<(), PlanError> {
        let name = self.name.clone();
        self.kind
            .check_world(world)
            .map_err(|source| PlanError::Shift {
                name: name.clone(),
                source,
            })?;
        self.schedule
            .validate()
            .map_err(|source| PlanError::Schedule {
                name: name.clone(),
                source,
            })?;
        if self.schedule.is_continuous() && !self.kind.is_continuous() {
            return Err(PlanError::DiscreteOnContinuous {
                name,
                kind: self.kind.name(),
                schedule: self.schedule.name(),
            });
        }
        Ok(())
    }
}

/// Injected shifts a run takes, at most: every shift of the plan is evaluated at every step, so
/// hundreds of them slowed the environment fivefold (106,000 -> 19,000 steps/s with 300).
pub const MAX_INJECTED: usize = 64;

/// The longest request id a command may have, in bytes.
pub const MAX_REQUEST_ID: usize = 128;

/// Why a ShiftCommand was refused. The message names the field, the value and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InjectError {
    /// The run already holds [`MAX_INJECTED`] injected shifts.
    #[error(
        "this run already holds {limit} injected shifts, the most it takes (each one is evaluated at every step)"
    )]
    TooMany {
        /// [`MAX_INJECTED`].
        limit: usize,
    },
    /// The request id holds a comma, a quote or a control character, or is over 128 bytes.
    #[error(
        "request_id {0:?}: expected at most 128 bytes without commas, quotes or control characters"
    )]
    BadRequestId(String),
    /// The command was written for another world.
    #[error("world is {given:?}: this run's world is {expected:?} (or leave it empty)")]
    WrongWorld {
        /// The command's world.
        given: String,
        /// The run's world.
        expected: &'static str,
    },
    /// The ShiftSpec does not describe a valid shift.
    #[error("shift: {0}")]
    Spec(#[from] SpecError),
    /// The shift belongs to another world.
    #[error("shift: {0}")]
    Shift(#[from] lifelong_env::shift::ShiftError),
    /// The step has passed, or is too close to guarantee.
    #[error(
        "at_step is {at_step}: the earliest step that can still be guaranteed is {earliest} (or 0 for as soon as possible)"
    )]
    TooLate {
        /// The command's step.
        at_step: u64,
        /// The earliest possible step.
        earliest: u64,
    },
    /// at_step + duration_steps does not fit in 64 bits.
    #[error(
        "at_step {at_step} + duration_steps {duration} overflows: expected a window that ends before step 2^64"
    )]
    Overflow {
        /// Start.
        at_step: u64,
        /// Duration.
        duration: u64,
    },
    /// The request id is empty: the answer could not be told apart from another's.
    #[error(
        "request_id is empty: expected an id of at most 128 bytes that names this command (its answer carries it back)"
    )]
    EmptyRequestId,
    /// The request id was used by an earlier command (a retry would apply the shift twice).
    #[error("request_id {0:?} was already used by an accepted command: expected a new id")]
    DuplicateRequest(String),
}

/// The shifts of one run: scheduled ones in order, then injected ones in order of acceptance.
#[derive(Debug, Clone, PartialEq)]
pub struct ShiftPlan {
    world: WorldKind,
    scheduled: Vec<ScheduledShift>,
    injected: Vec<(String, ScheduledShift)>,
}

impl ShiftPlan {
    /// A plan for `world`, every shift checked.
    pub fn new(world: WorldKind, scheduled: Vec<ScheduledShift>) -> Result<Self, PlanError> {
        for (k, shift) in scheduled.iter().enumerate() {
            shift.validate(world)?;
            if scheduled[..k].iter().any(|s| s.name == shift.name) {
                return Err(PlanError::DuplicateName(shift.name.clone()));
            }
        }
        Ok(ShiftPlan {
            world,
            scheduled,
            injected: Vec::new(),
        })
    }

    /// The world this plan is for.
    pub fn world(&self) -> WorldKind {
        self.world
    }

    /// The scheduled shifts, in order.
    pub fn scheduled(&self) -> &[ScheduledShift] {
        &self.scheduled
    }

    /// Whether any shift's intensity can change between two phase boundaries (then the state must
    /// be recomputed every step).
    pub fn has_continuous(&self) -> bool {
        self.all().any(|s| s.schedule.is_continuous())
    }

    fn all(&self) -> impl Iterator<Item = &ScheduledShift> {
        self.scheduled
            .iter()
            .chain(self.injected.iter().map(|(_, s)| s))
    }

    /// The composed state at step `t`, written into `state` (reusing its allocations).
    pub fn state_into(&self, t: u64, state: &mut ShiftState) {
        state.clear();
        for s in self.all() {
            state.push(&s.kind, s.schedule.intensity(t));
        }
    }

    /// The composed state at step `t`.
    pub fn state_at(&self, t: u64) -> ShiftState {
        let mut state = ShiftState::identity();
        self.state_into(t, &mut state);
        state
    }

    /// Whether any shift begins a new phase at `t`.
    pub fn changes_at(&self, t: u64) -> bool {
        self.all().any(|s| s.schedule.changes_at(t))
    }

    /// The events of step `t`, appended to `out` in plan order.
    pub fn events_at(&self, t: u64, out: &mut Vec<ShiftEvent>) {
        let scheduled = self.scheduled.iter().map(|s| (s, Source::Schedule));
        let injected = self.injected.iter().map(|(id, s)| {
            (
                s,
                Source::Injected {
                    request_id: id.clone(),
                },
            )
        });
        for (s, source) in scheduled.chain(injected) {
            if s.schedule.changes_at(t) {
                out.push(ShiftEvent {
                    step: t,
                    name: s.name.clone(),
                    kind: s.kind,
                    intensity: s.schedule.intensity(t),
                    source,
                });
            }
        }
    }

    /// Every event in `[from, to)`, in step order: for logs, plots and ground truth. Walks only
    /// the boundary steps, so a 2e6-step plan costs microseconds.
    pub fn events_between(&self, from: u64, to: u64) -> Vec<ShiftEvent> {
        let mut steps: Vec<u64> = Vec::new();
        for s in self.all() {
            match s.schedule {
                Schedule::Toggle { period }
                | Schedule::Gradual { period }
                | Schedule::Sawtooth { period } => {
                    let first = from.div_ceil(period).max(1) * period;
                    steps.extend((first..to).step_by(period as usize));
                }
                Schedule::Once { at } => steps.push(at),
                Schedule::Window { start, end } => steps.extend([start, end]),
            }
        }
        steps.retain(|t| (from..to).contains(t));
        steps.sort_unstable();
        steps.dedup();
        let mut out = Vec::new();
        for t in steps {
            self.events_at(t, &mut out);
        }
        out
    }

    /// Validates a ShiftCommand and, if it is sound, adds it to the plan. `earliest` is the first
    /// step whose state has not yet been used. Returns the step it takes effect.
    pub fn inject(
        &mut self,
        command: &msgs::ShiftCommand,
        earliest: u64,
    ) -> Result<u64, InjectError> {
        if !command.world.is_empty() && command.world != self.world.name() {
            return Err(InjectError::WrongWorld {
                given: command.world.clone(),
                expected: self.world.name(),
            });
        }
        let kind = kind_from_spec(&command.shift)?;
        kind.check_world(self.world)?;
        let start = match command.at_step {
            0 => earliest,
            t if t < earliest => {
                return Err(InjectError::TooLate {
                    at_step: t,
                    earliest,
                });
            }
            t => t,
        };
        let schedule = match command.duration_steps {
            0 => Schedule::Once { at: start },
            d => {
                let end = start.checked_add(d).ok_or(InjectError::Overflow {
                    at_step: start,
                    duration: d,
                })?;
                Schedule::Window { start, end }
            }
        };
        let id = &command.request_id;
        // The id names the shift in shifts.csv, commands.csv and the plan: plain text only.
        if id.len() > MAX_REQUEST_ID || id.chars().any(|c| c.is_control() || c == ',' || c == '"') {
            return Err(InjectError::BadRequestId(id.chars().take(64).collect()));
        }
        if id.is_empty() {
            return Err(InjectError::EmptyRequestId);
        }
        if self.injected.iter().any(|(used, _)| used == id) {
            return Err(InjectError::DuplicateRequest(id.clone()));
        }
        if self.injected.len() >= MAX_INJECTED {
            return Err(InjectError::TooMany {
                limit: MAX_INJECTED,
            });
        }
        let name = format!("injected/{id}");
        self.injected.push((
            id.clone(),
            ScheduledShift {
                name,
                kind,
                schedule,
            },
        ));
        Ok(start)
    }

    /// The plan as the ROS message `lifelong_msgs/msg/ShiftSchedule` (scheduled and injected).
    pub fn to_msg(&self, run: &str) -> msgs::ShiftSchedule {
        msgs::ShiftSchedule {
            run: run.to_string(),
            world: self.world.name().to_string(),
            shifts: self.all().map(scheduled_to_msg).collect(),
        }
    }

    /// A plan from a ShiftSchedule message, every field checked.
    pub fn from_msg(msg: &msgs::ShiftSchedule) -> Result<Self, PlanError> {
        let world = WorldKind::from_name(&msg.world).ok_or_else(|| PlanError::Unknown {
            field: "world",
            value: msg.world.clone(),
            expected: "jellybean, cartpole".into(),
        })?;
        let shifts = msg
            .shifts
            .iter()
            .map(scheduled_from_msg)
            .collect::<Result<_, _>>()?;
        ShiftPlan::new(world, shifts)
    }
}

fn scheduled_to_msg(s: &ScheduledShift) -> msgs::ScheduledShift {
    let (period_steps, start_step, end_step) = match s.schedule {
        Schedule::Toggle { period }
        | Schedule::Gradual { period }
        | Schedule::Sawtooth { period } => (period, 0, 0),
        Schedule::Once { at } => (0, at, 0),
        Schedule::Window { start, end } => (0, start, end),
    };
    msgs::ScheduledShift {
        name: s.name.clone(),
        shift: spec_from_kind(&s.kind),
        schedule_kind: s.schedule.name().to_string(),
        period_steps,
        start_step,
        end_step,
    }
}

fn scheduled_from_msg(m: &msgs::ScheduledShift) -> Result<ScheduledShift, PlanError> {
    let kind = kind_from_spec(&m.shift).map_err(|source| PlanError::Spec {
        name: m.name.clone(),
        source,
    })?;
    let schedule = match m.schedule_kind.as_str() {
        "toggle" => Schedule::Toggle {
            period: m.period_steps,
        },
        "gradual" => Schedule::Gradual {
            period: m.period_steps,
        },
        "sawtooth" => Schedule::Sawtooth {
            period: m.period_steps,
        },
        "once" => Schedule::Once { at: m.start_step },
        "window" => Schedule::Window {
            start: m.start_step,
            end: m.end_step,
        },
        other => {
            return Err(PlanError::Unknown {
                field: "schedule_kind",
                value: other.to_string(),
                expected: Schedule::NAMES.join(", "),
            });
        }
    };
    Ok(ScheduledShift {
        name: m.name.clone(),
        kind,
        schedule,
    })
}
