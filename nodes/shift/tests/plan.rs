//! Plans, injections and the driver, through the public API.

use lifelong_env::cartpole::CartPoleParams;
use lifelong_env::jellybean::JellyBeanConfig;
use lifelong_env::shift::{CartPoleTargets, ShiftKind};
use lifelong_env::{Env, WorldConfig, WorldKind};
use lifelong_msgs as msgs;
use lifelong_shift::*;

fn shift(name: &str, kind: ShiftKind, schedule: Schedule) -> ScheduledShift {
    ScheduledShift {
        name: name.into(),
        kind,
        schedule,
    }
}

fn jellybean() -> Env {
    Env::new(&WorldConfig::JellyBean(JellyBeanConfig::default()), 7).unwrap()
}

#[test]
fn stacked_schedules_compose_in_order() {
    // docs/paper_setup.md section 2.7: reward inversion every 1e6 plus GW-Swap + Rotation every
    // 5e5 (scaled down 1e4x).
    let plan = ShiftPlan::new(
        WorldKind::JellyBean,
        vec![
            shift(
                "reward_inversion",
                ShiftKind::RewardInversion,
                Schedule::Toggle { period: 100 },
            ),
            shift(
                "gw_swap",
                ShiftKind::GreenWhiteSwap,
                Schedule::Toggle { period: 50 },
            ),
            shift(
                "rotation",
                ShiftKind::rotation(180).unwrap(),
                Schedule::Toggle { period: 50 },
            ),
        ],
    )
    .unwrap();
    assert_eq!(plan.state_at(49).reward_weight(), 1.0);
    assert!(!plan.state_at(49).transforms_images());
    assert!(plan.state_at(50).transforms_images());
    assert_eq!(plan.state_at(50).reward_weight(), 1.0);
    assert_eq!(plan.state_at(100).reward_weight(), -1.0);
    assert!(!plan.state_at(100).transforms_images());
    let events = plan.events_between(0, 201);
    let got: Vec<(u64, &str, f64)> = events
        .iter()
        .map(|e| (e.step, e.name.as_str(), e.intensity))
        .collect();
    assert_eq!(
        got,
        [
            (50, "gw_swap", 1.0),
            (50, "rotation", 1.0),
            (100, "reward_inversion", 1.0),
            (100, "gw_swap", 0.0),
            (100, "rotation", 0.0),
            (150, "gw_swap", 1.0),
            (150, "rotation", 1.0),
            (200, "reward_inversion", 0.0),
            (200, "gw_swap", 0.0),
            (200, "rotation", 0.0),
        ]
    );
}

#[test]
fn driver_events_match_events_between_and_observations_are_shifted() {
    let plan = ShiftPlan::new(
        WorldKind::JellyBean,
        vec![
            shift(
                "gw_swap",
                ShiftKind::GreenWhiteSwap,
                Schedule::Toggle { period: 30 },
            ),
            shift(
                "inv",
                ShiftKind::RewardInversion,
                Schedule::Gradual { period: 40 },
            ),
        ],
    )
    .unwrap();
    let expected = plan.events_between(0, 121);
    let mut events = Vec::new();
    let mut world = ShiftedEnv::new(jellybean(), plan, &mut events).unwrap();
    let mut plain = jellybean();
    let mut obs = vec![0.0; 363];
    let mut plain_obs = vec![0.0; 363];
    let identity = lifelong_env::shift::ShiftState::identity();
    for t in 0..120u64 {
        let action = (t % 3) as usize;
        let tr = world.step(action, &mut obs, &mut events).unwrap();
        let base = plain.step(action, &identity).unwrap();
        let weight = 1.0 - 2.0 * Schedule::Gradual { period: 40 }.intensity(t);
        assert_eq!(tr.step, t);
        assert!(
            (tr.outcome.reward - weight * base.reward).abs() < 1e-12,
            "step {t}"
        );
        plain.observe(&identity, &mut plain_obs);
        // After step t the observation belongs to step t + 1: swapped on [30, 60) and [90, 120).
        let swapped = ((t + 1) / 30) % 2 == 1;
        let green_cells = |o: &[f32]| o.chunks(3).filter(|p| *p == [0.0, 1.0, 0.0]).count();
        let empty_cells = |o: &[f32]| o.chunks(3).filter(|p| *p == [0.0, 0.0, 0.0]).count();
        if swapped {
            assert_eq!(green_cells(&obs), empty_cells(&plain_obs), "step {t}");
        } else {
            assert_eq!(obs, plain_obs, "step {t}");
        }
    }
    assert_eq!(events, expected);
}

#[test]
fn soft_horizon_marks_every_ten_thousandth_step() {
    let plan = ShiftPlan::new(WorldKind::JellyBean, vec![]).unwrap();
    let mut world = ShiftedEnv::new(jellybean(), plan, &mut Vec::new()).unwrap();
    let mut obs = vec![0.0; 363];
    let mut ends = Vec::new();
    for _ in 0..20_001 {
        let tr = world.step(1, &mut obs, &mut Vec::new()).unwrap();
        if tr.horizon_end {
            ends.push(tr.step);
        }
    }
    assert_eq!(ends, [9_999, 19_999]);
}

#[test]
fn injected_shift_takes_effect_at_its_step_and_is_logged() {
    let plan = ShiftPlan::new(WorldKind::JellyBean, vec![]).unwrap();
    let mut events = Vec::new();
    let mut world = ShiftedEnv::new(jellybean(), plan, &mut events).unwrap();
    let mut obs = vec![0.0; 363];
    for _ in 0..10 {
        world.step(0, &mut obs, &mut events).unwrap();
    }
    let command = msgs::ShiftCommand {
        request_id: "flip-1".into(),
        world: "jellybean".into(),
        shift: msgs::ShiftSpec::reward_inversion(),
        at_step: 0,
        duration_steps: 5,
    };
    assert_eq!(
        world.inject(&command),
        Ok(11),
        "step 10's state is in use: the earliest is 11"
    );
    assert_eq!(
        world.inject(&command),
        Err(InjectError::DuplicateRequest("flip-1".into())),
        "a retried command is not applied twice"
    );
    for _ in 0..10 {
        world.step(0, &mut obs, &mut events).unwrap();
    }
    let got: Vec<(u64, f64, String)> = events
        .iter()
        .map(|e| (e.step, e.intensity, e.name.clone()))
        .collect();
    assert_eq!(
        got,
        [
            (11, 1.0, "injected/flip-1".into()),
            (16, 0.0, "injected/flip-1".into())
        ]
    );
    let msg = events[0].to_msg();
    assert_eq!(msg.source, msgs::ShiftEvent::SOURCE_INJECTED);
    assert_eq!(msg.request_id, "flip-1");
    assert_eq!(
        msg.stamp,
        msgs::Time {
            sec: 11,
            nanosec: 0
        }
    );
}

#[test]
fn bad_commands_are_rejected_and_change_nothing() {
    let mut plan = ShiftPlan::new(WorldKind::JellyBean, vec![]).unwrap();
    let before = plan.clone();
    let good = msgs::ShiftCommand {
        request_id: "good-1".into(),
        shift: msgs::ShiftSpec::rotation(90),
        ..Default::default()
    };
    let cases: Vec<(msgs::ShiftCommand, &str)> = vec![
        (
            msgs::ShiftCommand {
                request_id: String::new(),
                ..good.clone()
            },
            "request_id is empty",
        ),
        (
            msgs::ShiftCommand {
                shift: msgs::ShiftSpec::rotation(45),
                ..good.clone()
            },
            "rotation of 45 degrees",
        ),
        (
            msgs::ShiftCommand {
                shift: msgs::ShiftSpec {
                    kind: "warp".into(),
                    ..Default::default()
                },
                ..good.clone()
            },
            "kind is \"warp\"",
        ),
        (
            msgs::ShiftCommand {
                world: "cartpole".into(),
                ..good.clone()
            },
            "world is \"cartpole\"",
        ),
        (
            msgs::ShiftCommand {
                shift: msgs::ShiftSpec::cartpole_params(Some(2.0), None, None),
                ..good.clone()
            },
            "cartpole_params shifts apply to the cartpole world",
        ),
        (
            msgs::ShiftCommand {
                at_step: 5,
                ..good.clone()
            },
            "at_step is 5",
        ),
        (
            msgs::ShiftCommand {
                at_step: 100,
                duration_steps: u64::MAX,
                ..good.clone()
            },
            "overflows",
        ),
        (
            msgs::ShiftCommand {
                request_id: "exp1,try2".into(),
                ..good.clone()
            },
            "request_id \"exp1,try2\": expected at most 128 bytes without commas",
        ),
        (
            msgs::ShiftCommand {
                request_id: "two\nlines".into(),
                ..good.clone()
            },
            "without commas, quotes or control characters",
        ),
    ];
    for (command, reason) in cases {
        let err = plan.inject(&command, 10).unwrap_err().to_string();
        assert!(err.contains(reason), "{err:?} lacks {reason:?}");
    }
    assert_eq!(plan, before);
    assert_eq!(plan.inject(&good, 10), Ok(10));
}

#[test]
fn invalid_plans_are_refused() {
    let gradual_swap = shift(
        "swap",
        ShiftKind::ColourSwap,
        Schedule::Gradual { period: 10 },
    );
    assert!(matches!(
        ShiftPlan::new(WorldKind::JellyBean, vec![gradual_swap]),
        Err(PlanError::DiscreteOnContinuous { .. })
    ));
    let twice = vec![
        shift("a", ShiftKind::ColourSwap, Schedule::Toggle { period: 10 }),
        shift(
            "a",
            ShiftKind::GreenWhiteSwap,
            Schedule::Toggle { period: 10 },
        ),
    ];
    assert_eq!(
        ShiftPlan::new(WorldKind::JellyBean, twice),
        Err(PlanError::DuplicateName("a".into()))
    );
    let wrong_world = shift(
        "inv",
        ShiftKind::ColourSwap,
        Schedule::Toggle { period: 10 },
    );
    assert!(ShiftPlan::new(WorldKind::CartPole, vec![wrong_world]).is_err());
    let zero = shift(
        "inv",
        ShiftKind::RewardInversion,
        Schedule::Toggle { period: 0 },
    );
    assert!(matches!(
        ShiftPlan::new(WorldKind::JellyBean, vec![zero]),
        Err(PlanError::Schedule { .. })
    ));
}

#[test]
fn cartpole_force_gradual_and_inverted_dynamics() {
    let base = CartPoleParams {
        force_mag: 20.0,
        ..Default::default()
    };
    let to5 = ShiftKind::cartpole_params(CartPoleTargets {
        force_mag: Some(5.0),
        ..Default::default()
    })
    .unwrap();
    let plan = ShiftPlan::new(
        WorldKind::CartPole,
        vec![shift("force", to5, Schedule::Gradual { period: 1_000_000 })],
    )
    .unwrap();
    let force = |t| plan.state_at(t).cartpole_params(&base).force_mag;
    assert_eq!(
        [
            force(0),
            force(500_000),
            force(1_000_000),
            force(1_500_000),
            force(2_000_000)
        ],
        [20.0, 12.5, 5.0, 12.5, 20.0]
    );

    // Inverted dynamics every 5e5 (scaled down): the world really runs the shifted physics.
    let inverted = ShiftKind::cartpole_params(CartPoleTargets {
        cart_mass: Some(2.0),
        pole_half_length: Some(1.0),
        force_mag: Some(-10.0),
    })
    .unwrap();
    let plan = ShiftPlan::new(
        WorldKind::CartPole,
        vec![shift("inverted", inverted, Schedule::Toggle { period: 5 })],
    )
    .unwrap();
    let env = Env::new(&WorldConfig::CartPole(CartPoleParams::default()), 3).unwrap();
    let mut world = ShiftedEnv::new(env, plan, &mut Vec::new()).unwrap();
    let mut obs = [0.0f32; 4];
    let mut seen = Vec::new();
    for _ in 0..12 {
        world.step(1, &mut obs, &mut Vec::new()).unwrap();
        if let Env::CartPole(pole, _) = world.env() {
            seen.push(pole.params().force_mag);
        }
    }
    // Step t runs with the state of t: steps 5..9 inverted.
    assert_eq!(
        seen,
        [
            10.0, 10.0, 10.0, 10.0, 10.0, -10.0, -10.0, -10.0, -10.0, -10.0, 10.0, 10.0
        ]
    );
}

#[test]
fn plan_message_round_trip() {
    let plan = ShiftPlan::new(
        WorldKind::JellyBean,
        vec![
            shift(
                "inv",
                ShiftKind::RewardInversion,
                Schedule::Gradual { period: 1000 },
            ),
            shift(
                "rot",
                ShiftKind::rotation(270).unwrap(),
                Schedule::Once { at: 77 },
            ),
            shift(
                "swap",
                ShiftKind::ColourSwap,
                Schedule::Window { start: 5, end: 9 },
            ),
        ],
    )
    .unwrap();
    let msg = plan.to_msg("/demo/1");
    assert_eq!(msg.shifts[1].shift.rotation_degrees, 270);
    assert_eq!(ShiftPlan::from_msg(&msg), Ok(plan));
    let mut bad = msg.clone();
    bad.shifts[0].schedule_kind = "sometimes".into();
    assert!(
        ShiftPlan::from_msg(&bad)
            .unwrap_err()
            .to_string()
            .contains("schedule_kind is \"sometimes\"")
    );
}

#[test]
fn a_run_takes_at_most_max_injected_shifts() {
    use lifelong_shift::{InjectError, MAX_INJECTED};
    let mut plan = ShiftPlan::new(WorldKind::JellyBean, vec![]).unwrap();
    let command = |i: usize| msgs::ShiftCommand {
        request_id: format!("r{i}"),
        shift: msgs::ShiftSpec::rotation(90),
        duration_steps: 10,
        ..Default::default()
    };
    for i in 0..MAX_INJECTED {
        assert_eq!(plan.inject(&command(i), 10), Ok(10), "command {i}");
    }
    let before = plan.clone();
    assert_eq!(
        plan.inject(&command(MAX_INJECTED), 10),
        Err(InjectError::TooMany {
            limit: MAX_INJECTED
        })
    );
    assert_eq!(plan, before);
}
