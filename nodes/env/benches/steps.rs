//! Environment steps per second, observation included, on one core (issue 2's targets:
//! JellyBean >= 1,000,000 steps/s, CartPole >= 10,000,000 steps/s). `lifelong bench` prints the
//! same figures with the ratio against the original Jelly Bean World.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lifelong_env::cartpole::{CartPole, CartPoleParams, Push};
use lifelong_env::jellybean::{Action, JellyBean, JellyBeanConfig};
use lifelong_env::shift::{ShiftKind, ShiftState};
use lifelong_numerics::rng::Xoshiro256PlusPlus;
use std::hint::black_box;

const STEPS: u64 = 10_000;

fn jellybean(c: &mut Criterion) {
    let mut group = c.benchmark_group("jellybean");
    group.throughput(Throughput::Elements(STEPS));
    let mut world = JellyBean::new(JellyBeanConfig::default(), 1).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let mut obs = vec![0.0f32; 363];
    group.bench_function("random_step_and_observe", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                world.step(Action::ALL[rng.below(3) as usize]);
                world.observe(&mut obs);
                black_box(&obs);
            }
        })
    });
    let mut state = ShiftState::identity();
    state.push(&ShiftKind::ColourSwap, 1.0);
    state.push(&ShiftKind::Rotation { quarter_turns: 2 }, 1.0);
    let mut scratch = vec![0.0f32; 363];
    group.bench_function("random_step_observe_colour_swap_rotation", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                world.step(Action::ALL[rng.below(3) as usize]);
                world.observe(&mut obs);
                state.transform_image(&mut obs, 11, &mut scratch);
                black_box(&obs);
            }
        })
    });
    group.finish();
}

fn cartpole(c: &mut Criterion) {
    let mut group = c.benchmark_group("cartpole");
    group.throughput(Throughput::Elements(STEPS));
    let mut pole = CartPole::new(CartPoleParams::default(), 1).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let mut obs = [0.0f32; 4];
    group.bench_function("random_step_and_observe", |b| {
        b.iter(|| {
            for _ in 0..STEPS {
                let push = if rng.next_u64() & 1 == 0 {
                    Push::Left
                } else {
                    Push::Right
                };
                black_box(pole.step(push));
                pole.observe(&mut obs);
                black_box(&obs);
            }
        })
    });
    group.finish();
}

criterion_group!(benches, jellybean, cartpole);
criterion_main!(benches);
