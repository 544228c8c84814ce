//! PPO-LSTM against feed-forward PPO on a task only memory solves: a cue shown at the first step
//! of each four-step episode and needed at the last, where the observation is the same whichever
//! cue was shown. A feed-forward policy cannot beat a coin there (expected reward 0); the
//! recurrent one, acting and learning through the real actor core and learner, remembers.
//!
//! Episodes are four steps and align with the sequences of four (resets at multiples of four),
//! and each ends a soft horizon, so the state also resets at the horizon ends the actor sees.

use lifelong_config::algorithm::PpoConfig;
use lifelong_learner::actor::{ActorCore, Observed};
use lifelong_learner::messages::{PolicyMsg, RolloutMsg, StepMsg};
use lifelong_learner::{
    AgentPolicy, Body, Head, InputScaling, Memory, NetSpec, Ppo, Rollout, Selection,
};
use lifelong_numerics::rng::Xoshiro256PlusPlus;

const EPISODE: u64 = 4;

/// The observation at step `t` of an episode whose cue is `cue`.
fn observation(t: u64, cue: u32) -> Vec<f32> {
    let mut obs = vec![0.0; 4];
    match t % EPISODE {
        0 => obs[cue as usize] = 1.0,
        3 => obs[3] = 1.0,
        _ => obs[2] = 1.0,
    }
    obs
}

fn policy(version: u64, ppo: &Ppo) -> PolicyMsg {
    PolicyMsg {
        version,
        policy: Some(AgentPolicy::Net {
            net: ppo.net,
            selection: Selection::Sample,
            params: ppo.params.values.clone(),
            by_hand: false,
        }),
    }
}

/// Trains for `steps` and returns the mean reward of the decisions in the last quarter.
fn train(memory: Option<Memory>, steps: u64, seed: u64) -> f64 {
    let net = NetSpec {
        body: Body::Mlp { obs_len: 4 },
        head: Head::ActorCritic,
        n_actions: 2,
        input_scaling: InputScaling::AsIs,
        memory,
    };
    let config = PpoConfig {
        n_steps: 256,
        batch_size: 64,
        n_epochs: 4,
        learning_rate: 1e-3,
        gamma: 0.9,
        ..PpoConfig::default()
    };
    let mut ppo = Ppo::new(config, net, seed);
    let mut core = ActorCore::new(policy(0, &ppo), 256, 2, seed);
    let mut world = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xC0E);
    let (mut cue, mut reward) = (0u32, 0.0f32);
    let mut late = Vec::new();
    for t in 0..=steps {
        if t % EPISODE == 0 {
            cue = world.below(2) as u32;
        }
        let step = StepMsg {
            step: t,
            obs: observation(t, cue),
            reward,
            horizon_end: t > 0 && t % EPISODE == 0,
            last: t == steps,
            replay_action: None,
        };
        let action = match core.observe(step).expect("in protocol") {
            Observed::Act(a) => a.action,
            Observed::Rollout(r) if r.last => break,
            Observed::Rollout(r) => {
                learn(&mut ppo, &r);
                core.adopt(policy(core.version() + 1, &ppo))
                    .expect("in order")
                    .action
            }
        };
        reward = 0.0;
        if t % EPISODE == 3 {
            reward = if action == cue { 1.0 } else { -1.0 };
            if t >= steps * 3 / 4 {
                late.push(reward as f64);
            }
        }
    }
    late.iter().sum::<f64>() / late.len() as f64
}

fn learn(ppo: &mut Ppo, r: &RolloutMsg) {
    ppo.learn(&Rollout {
        first_step: r.first_step,
        obs: &r.obs,
        actions: &r.actions,
        rewards: &r.rewards,
        dones: &r.dones,
    });
}

#[test]
fn an_lstm_remembers_a_cue_that_a_feed_forward_policy_cannot() {
    let steps = 40_960;
    let lstm = Some(Memory {
        hidden: 16,
        sequence_length: EPISODE as usize,
    });
    for seed in [1, 2] {
        let recurrent = train(lstm, steps, seed);
        let markovian = train(None, steps, seed);
        eprintln!("seed {seed}: PPO-LSTM {recurrent:.3}, PPO {markovian:.3}");
        // 2,560 decisions in the last quarter: a coin's mean has a standard deviation of 0.02.
        assert!(recurrent > 0.8, "PPO-LSTM seed {seed}: {recurrent}");
        assert!(markovian.abs() < 0.15, "PPO seed {seed}: {markovian}");
    }
}
