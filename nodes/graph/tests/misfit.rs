//! A node fed a message that does not fit the run (another observation length, an action the
//! world lacks) fails with an error naming the link and the peer; before the checks at the port
//! such a rollout panicked inside PPO or on a slice.

use lifelong_config::{Overrides, load_str};
use lifelong_graph::link::{Receiver, Sender, mem_link};
use lifelong_graph::link_messages::{PolicyMsg, RolloutMsg};
use lifelong_graph::nodes::{LearnerPorts, run_learner};
use lifelong_graph::{Link, Live, NodeContext, NodeError, NodeName, RunSpec};
use std::sync::Arc;
use std::time::Duration;

/// Starts a PPO learner on CartPole (4 floats, 2 actions, rollouts of 2048) with in-memory
/// links, takes its first policy, hands it `rollout` and returns how the learner ended.
fn learner_fed(name: &str, rollout: RolloutMsg) -> Result<u64, NodeError> {
    let dir = std::env::temp_dir().join(format!("lifelong-misfit-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = load_str(
        "world: {kind: cartpole}\nalgorithm: ppo\n",
        "t.yaml",
        "t",
        &Overrides::default(),
    )
    .unwrap();
    let spec = RunSpec {
        namespace: RunSpec::default_namespace(&config.name, 1),
        seed: 1,
        total_steps: 4096,
        run_dir: dir.clone(),
        patience: Duration::from_secs(30),
        resume_step: None,
        config,
    };
    let ctx = NodeContext::in_process(spec, None, Arc::new(Live::default()));
    let (mut rollouts_tx, mut rollouts_rx) = mem_link::<RolloutMsg>("rollouts", 1);
    let (policy_tx, mut policy_rx) = mem_link::<PolicyMsg>("policy", 1);
    let ports = LearnerPorts {
        rollouts: Box::new(rollouts_rx.remove(0)),
        policy: Box::new(policy_tx),
        intrinsic: None,
    };
    let learner = std::thread::spawn(move || run_learner(&ctx, ports));
    let first = policy_rx[0]
        .recv_timeout(Duration::from_secs(30))
        .unwrap()
        .expect("the learner sends version 0 first");
    assert_eq!(first.version, 0);
    rollouts_tx.send(&rollout).unwrap();
    let ended = learner.join().expect("the learner does not panic");
    let _ = std::fs::remove_dir_all(&dir);
    ended
}

fn cartpole_rollout(n: usize) -> RolloutMsg {
    RolloutMsg {
        first_step: 0,
        obs_len: 4,
        obs: vec![0.1; (n + 1) * 4],
        actions: vec![1; n],
        rewards: vec![0.0; n],
        dones: vec![0; n],
        policy_version: 0,
        last: false,
    }
}

fn misfit(ended: Result<u64, NodeError>) -> (Link, NodeName, String) {
    match ended {
        Err(NodeError::Misfit { link, peer, reason }) => (link, peer, reason),
        other => panic!("expected a misfit, got {other:?}"),
    }
}

#[test]
fn a_rollout_with_an_action_the_world_lacks_is_refused_at_the_port() {
    let mut r = cartpole_rollout(2048);
    r.actions[100] = 7;
    let (link, peer, reason) = misfit(learner_fed("action", r));
    assert_eq!((link, peer), (Link::Rollouts, NodeName::Actor));
    assert!(
        reason.contains("has action 7: expected an action below 2"),
        "{reason}"
    );
}

#[test]
fn a_rollout_of_another_observation_length_is_refused_at_the_port() {
    let mut r = cartpole_rollout(2048);
    r.obs_len = 5;
    r.obs = vec![0.1; 2049 * 5];
    let e = learner_fed("obs", r).unwrap_err();
    assert!(
        e.to_string().starts_with(
            "link rollouts: a message from the actor node does not fit this run: rollout from step 0 with observations of 5 floats: expected 4"
        ),
        "{e}"
    );
}

#[test]
fn a_rollout_of_another_version_is_refused_at_the_port() {
    let mut r = cartpole_rollout(2048);
    r.policy_version = 3;
    let (_, _, reason) = misfit(learner_fed("version", r));
    assert!(
        reason.contains("acted by policy version 3 while the current one is 0"),
        "{reason}"
    );
}
