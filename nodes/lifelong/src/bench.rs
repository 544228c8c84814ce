//! `lifelong bench`: environment steps per second on one core, and memory per explored patch,
//! against the original Jelly Bean World's measured speed.

use anyhow::Result;
use lifelong_env::cartpole::{CartPole, CartPoleParams, Push};
use lifelong_env::jellybean::{Action, JellyBean, JellyBeanConfig};
use lifelong_env::rng::Xoshiro256PlusPlus;
use lifelong_env::shift::ShiftKind;
use lifelong_env::{Env, WorldConfig, WorldKind};
use lifelong_shift::{Schedule, ScheduledShift, ShiftPlan, ShiftedEnv};
use std::hint::black_box;
use std::time::Instant;

/// The original Jelly Bean World (C++, pinned commit, its own build flags) driven from Python,
/// random actions, measured on this machine: 13,000 to 18,000 steps/s (issue 2).
const JBW_REFERENCE_STEPS_PER_S: (f64, f64) = (13_000.0, 18_000.0);

/// Arguments of `lifelong bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Steps per measurement.
    #[arg(long, default_value_t = 5_000_000)]
    pub steps: u64,
}

fn rate(steps: u64, f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    steps as f64 / t.elapsed().as_secs_f64()
}

/// Prints the measurements.
pub fn run(args: &BenchArgs) -> Result<()> {
    let n = args.steps;
    println!("lifelong bench: {n} steps per measurement, one thread");

    let mut world = JellyBean::new(JellyBeanConfig::default(), 1)?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let mut obs = vec![0.0f32; 363];
    let jbw = rate(n, || {
        for _ in 0..n {
            world.step(Action::ALL[rng.below(3) as usize]);
            world.observe(&mut obs);
            black_box(&obs);
        }
    });
    let patches = world.patch_count();
    let bytes_per_patch = world.grid_bytes() as f64 / patches as f64;

    let stacked = ShiftPlan::new(
        WorldKind::JellyBean,
        vec![
            ScheduledShift {
                name: "inv".into(),
                kind: ShiftKind::RewardInversion,
                schedule: Schedule::Toggle { period: 100_000 },
            },
            ScheduledShift {
                name: "gw".into(),
                kind: ShiftKind::GreenWhiteSwap,
                schedule: Schedule::Toggle { period: 50_000 },
            },
            ScheduledShift {
                name: "rot".into(),
                kind: ShiftKind::rotation(180)?,
                schedule: Schedule::Toggle { period: 50_000 },
            },
        ],
    )?;
    let env = Env::new(&WorldConfig::JellyBean(JellyBeanConfig::default()), 1)?;
    let mut events = Vec::new();
    let mut shifted = ShiftedEnv::new(env, stacked, &mut events)?;
    let jbw_shifted = rate(n, || {
        for _ in 0..n {
            let t = shifted
                .step(rng.below(3) as usize, &mut obs, &mut events)
                .expect("valid action");
            black_box(t);
            events.clear();
        }
    });

    let mut pole = CartPole::new(CartPoleParams::default(), 1)?;
    let mut state = [0.0f32; 4];
    let cartpole = rate(n, || {
        for _ in 0..n {
            let push = if rng.next_u64() & 1 == 0 {
                Push::Left
            } else {
                Push::Right
            };
            black_box(pole.step(push));
            pole.observe(&mut state);
            black_box(&state);
        }
    });

    let (lo, hi) = JBW_REFERENCE_STEPS_PER_S;
    println!(
        "  JellyBean, random actions, 11x11x3 observation  {jbw:>12.0} steps/s  ({:.0}x to {:.0}x the original JBW's 13,000-18,000; target 1,000,000)",
        jbw / hi,
        jbw / lo
    );
    println!("  JellyBean under GW-Swap + rotation + inversion  {jbw_shifted:>12.0} steps/s");
    println!(
        "  CartPole, random actions, state observation     {cartpole:>12.0} steps/s  (target 10,000,000)"
    );
    println!(
        "  memory: {patches} patches explored, {bytes_per_patch:.0} bytes per patch (1024 cells of 1 byte + index)"
    );
    Ok(())
}
