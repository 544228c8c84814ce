//! `lifelong echo` and `lifelong inject`: a run's ROS 2 topics from the command line (there is
//! no `ros2` CLI among the PyPI wheels; `examples/rclpy/` has the same tools for ROS users).

use anyhow::{Result, bail};
use lifelong_bus::{RosContext, qos};
use lifelong_graph::topics;
use lifelong_msgs as msgs;
use std::net::Ipv4Addr;
use std::time::{Duration, Instant};

/// Where the run is.
#[derive(Debug, clap::Args)]
pub struct Target {
    /// The run's namespace, e.g. /jbw_colour_swap/seed1.
    #[arg(long)]
    pub ns: String,
    /// ROS domain id (default: ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    pub domain: Option<u32>,
    /// Interface addresses DDS may use.
    #[arg(long, default_value = "127.0.0.1", value_delimiter = ',')]
    pub networks: Vec<Ipv4Addr>,
}

impl Target {
    fn context(&self) -> Result<RosContext> {
        lifelong_msgs::check_namespace(&self.ns).map_err(|e| anyhow::anyhow!("--ns: {e}"))?;
        Ok(RosContext::new(
            lifelong_bus::domain_id_from(self.domain, None)?,
            &self.networks,
        )?)
    }
}

/// What to echo.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Topic {
    /// `<ns>/changepoint` (lifelong_msgs/Changepoint).
    Changepoint,
    /// `<ns>/shift/events` (lifelong_msgs/ShiftEvent).
    Shifts,
    /// `<ns>/progress` (lifelong_msgs/Progress).
    Progress,
    /// `<ns>/shift/schedule` (lifelong_msgs/ShiftSchedule).
    Schedule,
    /// `<ns>/shift/result` (lifelong_msgs/CommandResult).
    Results,
}

/// Arguments of `lifelong echo`.
#[derive(Debug, clap::Args)]
pub struct EchoArgs {
    /// The topic.
    #[arg(value_enum)]
    pub topic: Topic,
    #[command(flatten)]
    pub target: Target,
    /// Changepoints: only detections, not every evaluation.
    #[arg(long)]
    pub detected_only: bool,
    /// Stop after this many messages.
    #[arg(long)]
    pub count: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub timeout: Option<u64>,
}

fn spec_text(s: &msgs::ShiftSpec) -> String {
    match s.kind.as_str() {
        msgs::ShiftSpec::KIND_ROTATION => format!("rotation {} deg", s.rotation_degrees),
        msgs::ShiftSpec::KIND_CARTPOLE_PARAMS => {
            let part = |name: &str, v: f64| {
                if v.is_nan() {
                    None
                } else {
                    Some(format!("{name}={v}"))
                }
            };
            let parts: Vec<String> = [
                part("cart_mass", s.cart_mass),
                part("pole_half_length", s.pole_half_length),
                part("force_mag", s.force_mag),
            ]
            .into_iter()
            .flatten()
            .collect();
            format!("cartpole_params {}", parts.join(" "))
        }
        other => other.to_string(),
    }
}

/// Prints messages until the count or timeout is reached (or forever).
pub fn echo(args: &EchoArgs) -> Result<()> {
    let ros = args.target.context()?;
    let mut node = ros.node(
        &args.target.ns,
        &format!("lifelong_echo_{}", std::process::id()),
    )?;
    let deadline = args
        .timeout
        .map(|s| Instant::now() + Duration::from_secs(s));
    let mut printed = 0u64;
    macro_rules! poll {
        ($ty:ty, $topic:expr, $qos:expr, $fmt:expr) => {{
            let sub = node.subscription::<$ty>($topic, $qos)?;
            eprintln!(
                "echoing {} ({})",
                sub.topic(),
                <$ty as lifelong_msgs::RosMessage>::type_name()
            );
            loop {
                while let Some(m) = sub.try_take() {
                    if let Some(line) = $fmt(&m) {
                        println!("{line}");
                        printed += 1;
                    }
                    if args.count.is_some_and(|c| printed >= c) {
                        return Ok(());
                    }
                }
                if deadline.is_some_and(|d| Instant::now() > d) {
                    return Ok(());
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }};
    }
    match args.topic {
        Topic::Changepoint => poll!(
            msgs::Changepoint,
            topics::CHANGEPOINT,
            qos::signal(),
            |m: &msgs::Changepoint| {
                (!args.detected_only || m.detected).then(|| {
                    format!(
                        "step {:>9}  {:<12} {:<28} score {:>9.2} / {:<6} {}",
                        m.step,
                        m.detector,
                        m.component,
                        m.score,
                        m.threshold,
                        if m.detected { "CHANGE" } else { "" }
                    )
                })
            }
        ),
        Topic::Shifts => poll!(
            msgs::ShiftEvent,
            topics::SHIFT_EVENTS,
            qos::signal(),
            |m: &msgs::ShiftEvent| Some(format!(
                "step {:>9}  {:<28} {:<40} intensity {} ({}{})",
                m.step,
                m.name,
                spec_text(&m.shift),
                m.intensity,
                m.source,
                if m.request_id.is_empty() {
                    String::new()
                } else {
                    format!(" {}", m.request_id)
                }
            ))
        ),
        Topic::Progress => poll!(
            msgs::Progress,
            topics::PROGRESS,
            qos::signal(),
            |m: &msgs::Progress| Some(format!(
                "step {:>9}  {:<8} {}",
                m.step,
                m.node,
                m.metrics
                    .iter()
                    .map(|x| format!("{}={:.4}", x.name, x.value))
                    .collect::<Vec<_>>()
                    .join(" ")
            ))
        ),
        Topic::Schedule => poll!(
            msgs::ShiftSchedule,
            topics::SHIFT_SCHEDULE,
            qos::state(),
            |m: &msgs::ShiftSchedule| {
                let mut s = format!("schedule of {} ({}):", m.run, m.world);
                for x in &m.shifts {
                    s.push_str(&format!(
                        "\n  {:<28} {:<40} {} period {} start {} end {}",
                        x.name,
                        spec_text(&x.shift),
                        x.schedule_kind,
                        x.period_steps,
                        x.start_step,
                        x.end_step
                    ));
                }
                Some(s)
            }
        ),
        Topic::Results => poll!(
            msgs::CommandResult,
            topics::SHIFT_RESULT,
            qos::control(),
            |m: &msgs::CommandResult| Some(if m.accepted {
                format!(
                    "{}: accepted, takes effect at step {}",
                    m.request_id, m.effective_step
                )
            } else {
                format!("{}: rejected: {}", m.request_id, m.reason)
            })
        ),
    }
}

/// The shift to inject (names as in configs and ShiftSpec.kind).
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum Kind {
    /// Invert item rewards.
    RewardInversion,
    /// Rotate the view by --degrees.
    Rotation,
    /// The quadrant colour swap.
    ColourSwap,
    /// Swap empty and green.
    GwSwap,
    /// Move CartPole parameters (--cart-mass, --pole-half-length, --force-mag).
    CartpoleParams,
}

/// Arguments of `lifelong inject`.
#[derive(Debug, clap::Args)]
pub struct InjectArgs {
    /// The shift.
    #[arg(value_enum)]
    pub kind: Kind,
    #[command(flatten)]
    pub target: Target,
    /// rotation: degrees (a multiple of 90).
    #[arg(long, default_value_t = 180, allow_negative_numbers = true)]
    pub degrees: i32,
    /// cartpole_params: target cart mass (kg).
    #[arg(long)]
    pub cart_mass: Option<f64>,
    /// cartpole_params: target pole half-length (m).
    #[arg(long)]
    pub pole_half_length: Option<f64>,
    /// cartpole_params: target force (N; negative inverts the actions).
    #[arg(long, allow_negative_numbers = true)]
    pub force_mag: Option<f64>,
    /// Environment step at which it takes effect (0: as soon as possible).
    #[arg(long, default_value_t = 0)]
    pub at: u64,
    /// Steps it stays applied (0: until the end of the run).
    #[arg(long, default_value_t = 0)]
    pub duration: u64,
    /// The world the run must have (empty: any).
    #[arg(long, default_value = "")]
    pub world: String,
    /// Request id (default: made from the process id and the time).
    #[arg(long)]
    pub id: Option<String>,
    /// Seconds to wait for the answer.
    #[arg(long, default_value_t = 20)]
    pub timeout: u64,
}

/// How many answers to its id `inject` keeps while it cannot yet tell whether their writer is
/// the scheduler.
const UNVOUCHED_AT_MOST: usize = 4096;
/// How long `inject` waits for an answer before it sends its command again.
const RESEND_EVERY: Duration = Duration::from_secs(2);

/// Sends the command and waits for its CommandResult from the run's scheduler (the participant
/// that publishes the run's schedule). Returns whether it was accepted.
pub fn inject(args: &InjectArgs) -> Result<bool> {
    let shift = match args.kind {
        Kind::RewardInversion => msgs::ShiftSpec::reward_inversion(),
        Kind::Rotation => msgs::ShiftSpec::rotation(args.degrees),
        Kind::ColourSwap => msgs::ShiftSpec::colour_swap(),
        Kind::GwSwap => msgs::ShiftSpec::gw_swap(),
        Kind::CartpoleParams => {
            msgs::ShiftSpec::cartpole_params(args.cart_mass, args.pole_half_length, args.force_mag)
        }
    };
    let request_id = args.id.clone().unwrap_or_else(|| {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        format!("cli-{}-{nanos}", std::process::id())
    });
    let command = msgs::ShiftCommand {
        request_id: request_id.clone(),
        world: args.world.clone(),
        shift,
        at_step: args.at,
        duration_steps: args.duration,
    };
    let ros = args.target.context()?;
    let mut node = ros.node(
        &args.target.ns,
        &format!("lifelong_inject_{}", std::process::id()),
    )?;
    let results = node.subscription::<msgs::CommandResult>(topics::SHIFT_RESULT, qos::control())?;
    // The scheduler's plan, to learn which participant the scheduler is: only its answers are
    // believed (on plain DDS anyone may write on shift/result; a stranger's "accepted" once
    // made this command print success for a shift the run had rejected).
    let schedules =
        node.subscription::<msgs::ShiftSchedule>(topics::SHIFT_SCHEDULE, qos::state())?;
    let commands = node.publisher::<msgs::ShiftCommand>(topics::SHIFT_INJECT, qos::control())?;
    // The scheduler's reader is volatile (it matches ROS's default publishers too): a command
    // written before the writer has matched it would not be kept for it, so wait for the match.
    node.spin_in_background()?;
    let deadline = Instant::now() + Duration::from_secs(args.timeout);
    while commands.subscription_count(&node) == 0 {
        if Instant::now() >= deadline {
            bail!(
                "no shift scheduler subscribes to {} within {} s: is a run with namespace {} up?",
                commands.topic(),
                args.timeout,
                args.target.ns
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let sent_at = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0);
    commands.publish(command.clone())?;
    eprintln!("sent {request_id} to {}", commands.topic());
    // Sent again until an answer comes: a command written while the scheduler's reader is still
    // matching this writer can be lost (a volatile reader gets no history), and the scheduler
    // takes a copy of a command once and answers each copy as it answered the first.
    let mut last_sent = Instant::now();
    // The results topic keeps its last answers for late readers: an answer written before this
    // command was sent belongs to an earlier command with the same id (the run refuses the
    // reuse, and that refusal is this command's answer). Should no newer answer come (a writer
    // whose clock runs behind this one's), the older one is reported, marked as such.
    let mut earlier: Option<msgs::CommandResult> = None;
    let mut schedulers = std::collections::BTreeSet::new();
    // Answers to this id from participants not (yet) known to be the scheduler: an answer can
    // come before the plan that names its writer.
    let mut unvouched: Vec<(
        msgs::CommandResult,
        lifelong_bus::ParticipantId,
        Option<i64>,
    )> = Vec::new();
    let mut crowded_out = 0;
    let answer = loop {
        while let Some((_, writer)) = schedules.try_take_from() {
            schedulers.insert(writer.participant());
        }
        if schedulers.len() > 1 {
            bail!(
                "{} participants publish a shift schedule on {} ({}): another run on this namespace and domain, or a program posing as its scheduler; cannot tell whose answer to believe",
                schedulers.len(),
                schedules.topic(),
                schedulers
                    .iter()
                    .map(|p| p.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        if Instant::now() >= deadline {
            match earlier.take() {
                Some(r) => {
                    eprintln!(
                        "{request_id}: only an answer stamped before this command was sent \
                         came: an earlier command with this id, or a clock behind this one"
                    );
                    break r;
                }
                None => bail!(
                    "no answer to {request_id} on {} within {} s: is a run with namespace {} up?",
                    results.topic(),
                    args.timeout,
                    args.target.ns
                ),
            }
        }
        while let Some(sample) = results.try_take_sample() {
            if sample.message.request_id != request_id {
                continue;
            }
            let participant = sample.writer.participant();
            // Bounded: a stranger flooding answers to this id cannot grow it without end, nor
            // crowd out the scheduler's answer.
            if schedulers.contains(&participant) || unvouched.len() < UNVOUCHED_AT_MOST {
                unvouched.push((sample.message, participant, sample.stamp));
            } else {
                crowded_out += 1;
            }
        }
        let mut got = None;
        let mut from_others = Vec::new();
        for (r, participant, stamp) in std::mem::take(&mut unvouched) {
            if got.is_some() || !schedulers.contains(&participant) {
                from_others.push((r, participant, stamp));
            } else if stamp.is_some_and(|t| t < sent_at) {
                earlier = Some(r);
            } else {
                got = Some(r);
            }
        }
        unvouched = from_others;
        match got {
            Some(r) => break r,
            None => std::thread::sleep(Duration::from_millis(10)),
        }
        if last_sent.elapsed() >= RESEND_EVERY {
            commands.publish(command.clone())?;
            last_sent = Instant::now();
        }
    };
    let strangers = crowded_out
        + unvouched
            .iter()
            .filter(|(_, p, _)| !schedulers.contains(p))
            .count();
    if strangers > 0 {
        eprintln!(
            "warning: ignored {strangers} answer(s) to {request_id} on {} from participants other than the scheduler's: another program writes there",
            results.topic()
        );
    }
    if answer.accepted {
        println!(
            "{request_id}: accepted, takes effect at step {}",
            answer.effective_step
        );
    } else {
        println!("{request_id}: rejected: {}", answer.reason);
    }
    // Let the writer's acknowledgements go out before the participant closes.
    std::thread::sleep(Duration::from_millis(100));
    Ok(answer.accepted)
}

/// Arguments of `lifelong param`.
#[derive(Debug, clap::Args)]
pub struct ParamArgs {
    #[command(subcommand)]
    pub action: ParamAction,
    /// ROS domain id (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, global = true)]
    pub domain: Option<u32>,
    /// Interface addresses DDS may use.
    #[arg(
        long,
        global = true,
        default_value = "127.0.0.1",
        value_delimiter = ','
    )]
    pub networks: Vec<Ipv4Addr>,
    /// Seconds to wait for the node's parameter services, and then for each answer.
    #[arg(long, global = true, default_value_t = 10)]
    pub timeout: u64,
}

/// What `lifelong param` does, as `ros2 param` does it.
#[derive(Debug, clap::Subcommand)]
pub enum ParamAction {
    /// The node's parameters, one per line (`ros2 param list NODE`).
    List {
        /// The node, fully qualified: /jbw_colour_swap/seed1/learner.
        node: String,
    },
    /// A parameter's value (`ros2 param get NODE NAME`).
    Get {
        /// The node, fully qualified.
        node: String,
        /// The parameter, e.g. algorithm.ent_coef.
        name: String,
    },
    /// What the node says of parameters (`ros2 param describe NODE NAME...`): type, description
    /// and constraints.
    Describe {
        /// The node, fully qualified.
        node: String,
        /// The parameters.
        #[arg(required = true)]
        names: Vec<String>,
    },
    /// Sets a parameter (`ros2 param set NODE NAME VALUE`); a refused value is printed with the
    /// node's reason and exits 2. A number is sent as a double (the live settings are doubles:
    /// unlike `ros2 param set`, `1` needs no `.0`), `true`/`false` as a boolean.
    Set {
        /// The node, fully qualified.
        node: String,
        /// The parameter.
        name: String,
        /// The value (a negative number, `-inf` included, is taken as a value, not an option,
        /// and judged as one: `-inf` is refused as not finite, by this command).
        #[arg(allow_hyphen_values = true)]
        value: String,
    },
}

fn parameter_value_text(v: &lifelong_bus::ParameterValue) -> String {
    use lifelong_bus::ParameterValue as V;
    match v {
        V::NotSet => "Parameter not set.".into(),
        V::Boolean(b) => format!("Boolean value is: {b}"),
        V::Integer(i) => format!("Integer value is: {i}"),
        V::Double(d) => format!("Double value is: {d}"),
        V::String(s) => format!("String value is: {s}"),
        other => format!("{other:?}"),
    }
}

fn parse_parameter_value(text: &str) -> Result<lifelong_bus::ParameterValue> {
    use lifelong_bus::ParameterValue as V;
    match text {
        "true" => Ok(V::Boolean(true)),
        "false" => Ok(V::Boolean(false)),
        _ => match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(V::Double(v)),
            _ => bail!("value: found {text:?}: expected a finite number, true or false"),
        },
    }
}

/// `lifelong param`: whether a set was taken (list and get are always "taken").
pub fn param(args: &ParamArgs) -> Result<bool> {
    let target = match &args.action {
        ParamAction::List { node }
        | ParamAction::Get { node, .. }
        | ParamAction::Describe { node, .. }
        | ParamAction::Set { node, .. } => node,
    };
    let value = match &args.action {
        ParamAction::Set { value, .. } => Some(parse_parameter_value(value)?),
        _ => None,
    };
    let Some((namespace, _)) = lifelong_bus::split_node_name(target) else {
        bail!(
            "node: found {target:?}: expected a fully qualified node name such as /jbw_colour_swap/seed1/learner"
        );
    };
    lifelong_msgs::check_namespace(namespace).map_err(|e| anyhow::anyhow!("node {target}: {e}"))?;
    let ros = RosContext::new(
        lifelong_bus::domain_id_from(args.domain, None)?,
        &args.networks,
    )?;
    let mut node = ros.node(namespace, &format!("lifelong_param_{}", std::process::id()))?;
    let client = node.parameter_client(target)?;
    node.spin_in_background()?;
    let timeout = Duration::from_secs(args.timeout);
    client.wait_for_services(&node, timeout)?;
    match &args.action {
        ParamAction::List { .. } => {
            let mut names = client.list(timeout)?;
            names.sort();
            for n in names {
                println!("  {n}");
            }
            Ok(true)
        }
        ParamAction::Get { name, .. } => {
            let values = client.get(std::slice::from_ref(name), timeout)?;
            match values.first() {
                Some(lifelong_bus::ParameterValue::NotSet) | None => {
                    bail!("{target} has no parameter {name}")
                }
                Some(v) => println!("{}", parameter_value_text(v)),
            }
            Ok(true)
        }
        ParamAction::Describe { names, .. } => {
            for d in client.describe(names, timeout)? {
                if d.type_name == "not set" {
                    bail!("{target} has no parameter {}", d.name);
                }
                // As ros2param prints a descriptor.
                println!("Parameter name: {}", d.name);
                println!("  Type: {}", d.type_name);
                if !d.description.is_empty() {
                    println!("  Description: {}", d.description);
                }
                println!("  Constraints:");
                if d.read_only {
                    println!("    Read only: true");
                }
                if !d.constraints.is_empty() {
                    println!("    Additional constraints: {}", d.constraints);
                }
            }
            Ok(true)
        }
        ParamAction::Set { name, .. } => {
            let value = value.expect("parsed above for set");
            match client.set(name, value, timeout)? {
                Ok(()) => {
                    println!("Set parameter successful");
                    Ok(true)
                }
                Err(reason) => {
                    println!("Setting parameter failed: {reason}");
                    Ok(false)
                }
            }
        }
    }
}
