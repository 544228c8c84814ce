//! Every preset loads; every kind of broken config gets its own message, with path and line.

use lifelong_config::algorithm::{CuriosityMethod, Exploration};
use lifelong_config::{AlgorithmConfig, ConfigError, Overrides, load_file, load_str, presets};
use lifelong_env::WorldConfig;
use lifelong_shift::Schedule;
use std::path::Path;

/// This package's directory, asked at run time (cargo test sets it): the value compiled in goes
/// stale when another checkout of the same sources built this test in a shared target directory.
fn manifest_dir() -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

fn launch_configs() -> std::path::PathBuf {
    manifest_dir().join("../../launch_configs")
}

fn problems(yaml: &str) -> Vec<String> {
    match load_str(yaml, "t.yaml", "t", &Overrides::default()) {
        Ok(c) => panic!("loaded: {c:?}"),
        Err(ConfigError::Invalid(p)) => p.iter().map(|p| p.to_string()).collect(),
        Err(e) => panic!("{e}"),
    }
}

fn one_problem(yaml: &str) -> String {
    let p = problems(yaml);
    assert_eq!(p.len(), 1, "{p:#?}");
    p.into_iter().next().unwrap()
}

const BASE: &str = "world: {kind: jellybean}\nalgorithm: ppo\n";

#[test]
fn presets_match_the_directory() {
    for (dir, list) in [
        ("algorithms", presets::ALGORITHMS),
        ("experiments", presets::EXPERIMENTS),
        ("figures", presets::FIGURES),
    ] {
        let mut on_disk: Vec<String> = std::fs::read_dir(launch_configs().join(dir))
            .unwrap()
            .map(|e| {
                e.unwrap()
                    .path()
                    .file_stem()
                    .unwrap()
                    .to_string_lossy()
                    .into_owned()
            })
            .collect();
        on_disk.sort();
        let listed: Vec<String> = list.iter().map(|(n, _)| n.to_string()).collect();
        assert_eq!(
            on_disk, listed,
            "launch_configs/{dir} and presets.rs differ"
        );
    }
}

#[test]
fn every_experiment_loads_with_every_algorithm_preset() {
    for (experiment, _) in presets::EXPERIMENTS {
        let path = launch_configs()
            .join("experiments")
            .join(format!("{experiment}.yaml"));
        let config =
            load_file(&path, &Overrides::default()).unwrap_or_else(|e| panic!("{experiment}: {e}"));
        assert_eq!(&config.name, experiment);
        assert_eq!(config.seeds, [1, 2, 3, 4, 5]);
        assert_eq!(config.steps.total_steps, 2_000_000);
        assert!(
            !config.description.is_empty(),
            "{experiment} has no description"
        );
        for (algorithm, _) in presets::ALGORITHMS {
            let overrides = Overrides {
                algorithm_preset: Some(algorithm.to_string()),
                ..Default::default()
            };
            let result = load_file(&path, &overrides);
            // Informed epsilon needs a periodic shift to restart at: the loader says so.
            let informed = algorithm.starts_with("dqn_informed");
            let periodic = config.shifts.iter().any(|s| {
                matches!(
                    s.schedule,
                    Schedule::Toggle { .. } | Schedule::Gradual { .. }
                )
            });
            match result {
                Ok(c) => {
                    assert!(
                        !informed || periodic,
                        "{experiment} + {algorithm} should be refused"
                    );
                    assert_eq!(&c.algorithm.label, algorithm);
                }
                Err(e) => {
                    assert!(informed && !periodic, "{experiment} + {algorithm}: {e}");
                    assert!(e.to_string().contains("exploration is informed"), "{e}");
                }
            }
        }
    }
}

#[test]
fn presets_carry_the_papers_numbers() {
    let load = |name: &str| {
        load_file(
            &launch_configs().join(format!("experiments/{name}.yaml")),
            &Overrides::default(),
        )
        .unwrap()
    };
    let c = load("jbw_reward_inversion_gw_swap_rotation");
    let got: Vec<(&str, Schedule)> = c
        .shifts
        .iter()
        .map(|s| (s.kind.name(), s.schedule))
        .collect();
    assert_eq!(
        got,
        [
            ("reward_inversion", Schedule::Toggle { period: 1_000_000 }),
            ("gw_swap", Schedule::Toggle { period: 500_000 }),
            ("rotation", Schedule::Toggle { period: 500_000 }),
        ]
    );
    let c = load("cartpole_force_gradual");
    let WorldConfig::CartPole(p) = &c.world else {
        panic!()
    };
    assert_eq!(p.force_mag, 20.0);
    assert_eq!(
        c.plan().state_at(1_000_000).cartpole_params(p).force_mag,
        5.0
    );
    let AlgorithmConfig::Ppo(ppo) = &c.algorithm.config else {
        panic!()
    };
    assert_eq!(
        (
            ppo.n_steps,
            ppo.batch_size,
            ppo.n_epochs,
            ppo.learning_rate,
            ppo.adam_eps
        ),
        (2048, 64, 10, 3e-4, 1e-5)
    );

    let with = |algo: &str| {
        let o = Overrides {
            algorithm_preset: Some(algo.into()),
            ..Default::default()
        };
        load_file(
            &launch_configs().join("experiments/jbw_colour_swap.yaml"),
            &o,
        )
        .unwrap()
        .algorithm
        .config
    };
    let AlgorithmConfig::Ppo(icm) = with("ppo_icm_rm_cartpole") else {
        panic!()
    };
    let cur = icm.curiosity.unwrap();
    assert_eq!(
        (cur.method, cur.alpha, cur.beta, cur.scale_s, cur.scale_r),
        (CuriosityMethod::Icm, 0.15, 0.15, 1.0, 0.2)
    );
    let AlgorithmConfig::Dqn(dqn) = with("dqn_informed_buffer_5e3") else {
        panic!()
    };
    assert_eq!(
        (
            dqn.buffer_size,
            dqn.exploration,
            dqn.learning_starts,
            dqn.target_update_interval
        ),
        (5000, Exploration::Informed, 50_000, 10_000)
    );
    let AlgorithmConfig::Dqn(soft) = with("soft_q") else {
        panic!()
    };
    assert_eq!(
        (
            soft.gamma,
            soft.max_grad_norm,
            soft.soft_q.unwrap().temperature
        ),
        (0.75, 1.0, 0.1)
    );
    let AlgorithmConfig::Ppo(me) = with("ppo_me") else {
        panic!()
    };
    assert_eq!(me.ent_coef, 0.01);
}

#[test]
fn resolved_config_loads_back_to_itself() {
    for (experiment, text) in presets::EXPERIMENTS {
        for algorithm in ["ppo_icm_rm", "dqn_per", "ppo_lstm", "random", "soft_q"] {
            let o = Overrides {
                algorithm_preset: Some(algorithm.into()),
                ..Default::default()
            };
            let config = load_str(text, experiment, experiment, &o).unwrap();
            let json = serde_json::to_string_pretty(&config.to_json()).unwrap();
            let back = load_str(&json, "resolved.json", "x", &Overrides::default())
                .unwrap_or_else(|e| panic!("{experiment} + {algorithm}: {e}\n{json}"));
            assert_eq!(back, config, "{experiment} + {algorithm}");
        }
    }
}

#[test]
fn each_link_takes_its_own_medium_or_the_modes() {
    use lifelong_config::{LinkMedia, LinkMedium};
    let load = |transport: &str| {
        load_str(
            &format!("{BASE}transport: {transport}\n"),
            "t.yaml",
            "t",
            &Overrides::default(),
        )
        .unwrap()
    };
    // A robot's env and actor over shared memory, the learner and curiosity on another host.
    let split = load("{mode: shm, links: {rollouts: dds, intrinsic: dds, policy: dds}}");
    let medium = |c: &lifelong_config::ExperimentConfig, link| c.links.get(link).unwrap();
    for (link, want) in [
        ("steps", LinkMedium::Shm),
        ("actions", LinkMedium::Shm),
        ("rollouts", LinkMedium::Dds),
        ("intrinsic", LinkMedium::Dds),
        ("policy", LinkMedium::Dds),
        ("control", LinkMedium::Shm),
    ] {
        assert_eq!(medium(&split, link), want, "{link}");
    }
    let text = split.links.describe();
    assert_eq!(
        text,
        "steps=shm,actions=shm,rollouts=dds,intrinsic=dds,policy=dds,control=shm"
    );
    assert_eq!(LinkMedia::parse(&text), Some(split.links));
    // It survives config.resolved.json.
    let json = serde_json::to_string(&split.to_json()).unwrap();
    let back = load_str(&json, "resolved.json", "x", &Overrides::default()).unwrap();
    assert_eq!(back, split);
    let composed = load("{compose: [actor, env]}");
    assert!(composed.compose_env_actor);
    let json = serde_json::to_string(&composed.to_json()).unwrap();
    assert_eq!(
        load_str(&json, "resolved.json", "x", &Overrides::default()).unwrap(),
        composed
    );
    // Without links every link takes the mode's medium; dds's default is all dds.
    assert_eq!(load("{mode: shm}").links, LinkMedia::all(LinkMedium::Shm));
    assert_eq!(load("{mode: dds}").links.describe(), "dds");
    assert_eq!(
        medium(
            &load("{mode: dds, links: {steps: shm, actions: shm}}"),
            "policy"
        ),
        LinkMedium::Dds
    );
    // What parse refuses: an unknown medium or link, or a link left out.
    for bad in [
        "udp",
        "steps=shm",
        "steps=shm,actions=shm,rollouts=dds,intrinsic=dds,policy=dds,control=tcp",
        "steps=shm,actions=shm,rollouts=dds,intrinsic=dds,policy=dds,clock=shm",
        "",
    ] {
        assert_eq!(LinkMedia::parse(bad), None, "{bad:?}");
    }
}

#[test]
fn preset_with_overrides() {
    let c = load_str("world: {kind: jellybean}\nalgorithm: {preset: ppo_icm, curiosity: {alpha: 0.9}, n_epochs: 4, label: icm_a09}\n", "t", "t", &Overrides::default()).unwrap();
    let AlgorithmConfig::Ppo(p) = &c.algorithm.config else {
        panic!()
    };
    assert_eq!(p.n_epochs, 4);
    assert_eq!(p.curiosity.as_ref().unwrap().alpha, 0.9);
    assert_eq!(
        p.curiosity.as_ref().unwrap().scale_s,
        0.01,
        "the preset's other values stay"
    );
    assert_eq!(c.algorithm.label, "icm_a09");
    assert_eq!(
        p.curiosity.as_ref().unwrap().epochs,
        None,
        "PPO's n_epochs by default"
    );
    assert_eq!(c.seeds, [1]);
    let c = load_str(
        "world: {kind: jellybean}\nalgorithm: {preset: ppo_icm, curiosity: {epochs: 3}}\nchangepoint: {detector: bocpd}\n",
        "t",
        "t",
        &Overrides::default(),
    )
    .unwrap();
    let AlgorithmConfig::Ppo(p) = &c.algorithm.config else {
        panic!()
    };
    assert_eq!(p.curiosity.as_ref().unwrap().epochs, Some(3));
    assert_eq!(c.changepoint.detector, lifelong_config::DetectorKind::Bocpd);
    let json = serde_json::to_string(&c.to_json()).unwrap();
    assert_eq!(
        load_str(&json, "r.json", "x", &Overrides::default()).unwrap(),
        c
    );
    assert_eq!(
        c.ros.networks,
        [std::net::Ipv4Addr::LOCALHOST],
        "DDS stays on loopback by default"
    );
}

#[test]
fn each_kind_of_broken_config_has_its_own_message() {
    let cases: &[(&str, &str)] = &[
        (
            "world: {kind: jellybean}\nalgorithm: {preset: ppo_icm, curiosity: {epochs: 0}}\n",
            "algorithm.curiosity.epochs: found 0: expected a whole number >= 1",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nchangepoint: {detector: cusum}\n",
            "changepoint.detector: found \"cusum\": expected one of page_hinkley, bocpd",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nchangepoint: {max_delay: 0}\n",
            "changepoint.max_delay: found 0: expected a whole number >= 1",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: {kind: ppo, n_step: 128}\n",
            "t.yaml:2:24: algorithm.n_step: unknown key \"n_step\" (did you mean \"n_steps\"?): expected one of",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: {kind: ppo, gamma: high}\n",
            "t.yaml:2:31: algorithm.gamma: found the string \"high\": expected a finite number",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: {kind: ppo, gamma: 1.5}\n",
            "algorithm.gamma: found 1.5: expected a number in (0, 1]",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: {kind: ppo, batch_size: 4096}\n",
            "t.yaml:2:12: algorithm: batch_size 4096 is larger than n_steps 2048",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: pp0\n",
            "t.yaml:2:12: algorithm: no algorithm preset is named \"pp0\" (did you mean \"ppo\"?)",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: {kind: a2c}\n",
            "algorithm.kind: found \"a2c\": expected one of random, ppo, dqn",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: {preset: ppo, kind: dqn}\n",
            "found \"dqn\", but the preset is a ppo config",
        ),
        (
            "world: {kind: minigrid}\nalgorithm: ppo\n",
            "t.yaml:1:15: world.kind: found \"minigrid\": expected one of jellybean, cartpole",
        ),
        (
            "world: {kind: jellybean, vision_range: 20}\nalgorithm: ppo\n",
            "t.yaml:1:8: world: vision_range is 20: expected 1 to 15 cells",
        ),
        (
            "world: {kind: cartpole, cart_mass: -1}\nalgorithm: ppo\n",
            "world.cart_mass: found -1: expected a number in [0.001, 1000]",
        ),
        (
            "algorithm: ppo\n",
            "t.yaml:1:1: (document): missing key \"world\"",
        ),
        ("world: {kind: jellybean}\n", "missing key \"algorithm\""),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nshifts:\n  - kind: reward_inversion\n    schedule: {kind: toggle, period: 0}\n",
            "t.yaml:5:38: shifts[0].schedule.period: found 0: expected a whole number >= 1",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nshifts:\n  - kind: reward_inversion\n    schedule: {kind: toggle, period: -100000}\n",
            "shifts[0].schedule.period: found the integer -100000: expected a whole number >= 1",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nshifts:\n  - kind: reward_inversion\n    schedule: {kind: toggle}\n",
            "t.yaml:5:15: shifts[0].schedule: missing key \"period\"",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nshifts:\n  - kind: colour_swap\n    schedule: {kind: gradual, period: 10}\n",
            "t.yaml:4:5: shifts[0]: shift \"colour_swap\": a colour_swap shift is on or off, but a gradual schedule has intensities between 0 and 1",
        ),
        (
            "world: {kind: cartpole}\nalgorithm: ppo\nshifts:\n  - kind: colour_swap\n    schedule: {kind: toggle, period: 10}\n",
            "colour_swap shifts apply to the jellybean world, not to cartpole",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nshifts:\n  - kind: rotation\n    degrees: 45\n    schedule: {kind: toggle, period: 10}\n",
            "t.yaml:5:14: shifts[0].degrees: rotation of 45 degrees: expected a multiple of 90",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nshifts:\n  - kind: teleport\n    schedule: {kind: toggle, period: 10}\n",
            "shifts[0].kind: found \"teleport\": expected one of reward_inversion, rotation, colour_swap, gw_swap, cartpole_params",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nshifts:\n  - kind: gw_swap\n    schedule: {kind: window, start: 10, end: 5}\n",
            "window ends at step 5, not after its start 10",
        ),
        (
            "world: {kind: cartpole}\nalgorithm: ppo\nshifts:\n  - kind: cartpole_params\n    schedule: {kind: toggle, period: 10}\n",
            "cartpole_params names no parameter",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nshifts:\n  - kind: gw_swap\n    schedule: {kind: toggle, period: 10}\n  - kind: gw_swap\n    schedule: {kind: toggle, period: 20}\n",
            "t.yaml:6:5: shifts[1]: a second shift is named \"gw_swap\"",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: {preset: ppo_icm, curiosity: {alpha: 0.9, beta: 0.2}}\n",
            "curiosity.alpha + curiosity.beta is 0.9 + 0.2 = 1.1: expected at most 1",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: dqn_informed\n",
            "exploration is informed",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nseeds: [1, 2, 2]\n",
            "t.yaml:3:8: seeds: seed 2 appears twice",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nseeds: 5..1\n",
            "seeds: found \"5..1\": expected a list of seeds or an inclusive range",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\ntotal_steps: 0\n",
            "total_steps: found 0: expected a whole number >= 1",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\ntransport: {mode: udp}\n",
            "transport.mode: found \"udp\": expected one of shm, dds, in_process",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\ntransport: {links: {rollouts: tcp}}\n",
            "transport.links.rollouts: found \"tcp\": expected one of shm, dds",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\ntransport: {links: {rollout: dds}}\n",
            "transport.links.rollout: unknown key \"rollout\" (did you mean \"rollouts\"?)",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\ntransport: {mode: in_process, links: {policy: dds}}\n",
            "transport.links: in_process runs every link in memory",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\ntransport: {compose: [env, learner]}\n",
            "transport.compose: found [env, learner]: expected [env, actor]",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\ntransport: {mode: in_process, compose: [actor, env]}\n",
            "transport.compose: in_process already runs every node in one process",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nros: {domain_id: 300}\n",
            "ros.domain_id: found 300: expected a domain id from 0 to 232",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nros: {networks: [localhost]}\n",
            "ros.networks[0]: found \"localhost\": expected an IPv4 address",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nros: {namespace: run1}\n",
            "ros.namespace: namespace \"run1\" does not start with '/'",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nros: {namespace: /demo/1}\n",
            "ros.namespace: namespace \"/demo/1\" has the part \"1\": expected an absolute ROS namespace",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\nwrold: 1\n",
            "t.yaml:3:1: wrold: unknown key \"wrold\" (did you mean \"world\"?)",
        ),
        (
            "world: {kind: jellybean\nalgorithm: ppo\n",
            "not valid YAML",
        ),
        ("", "the file is empty"),
        (
            "- 1\n- 2\n",
            "t.yaml:1:1: (document): found a list: expected a mapping",
        ),
        (
            "world: {kind: jellybean}\nalgorithm: ppo\n---\nworld: {kind: cartpole}\n",
            "the file holds 2 YAML documents",
        ),
    ];
    for (yaml, expected) in cases {
        let got = one_problem(yaml);
        assert!(
            got.contains(expected),
            "for\n{yaml}\ngot      {got}\nexpected {expected}"
        );
    }
}

#[test]
fn every_problem_is_reported_at_once() {
    let yaml = "\
world: {kind: jellybean, vision_rnage: 5}
shifts:
  - kind: rotation
    degrees: 45
    schedule: {kind: toggle, period: 5e5}
  - kind: reward_inversion
    schedule: {kind: sometimes}
algorithm: {kind: ppo, n_steps: 1.5, clip_range: -0.2}
seeds: []
";
    let got = problems(yaml);
    let expected = [
        "t.yaml:1:26: world.vision_rnage: unknown key \"vision_rnage\" (did you mean \"vision_range\"?)",
        "t.yaml:4:14: shifts[0].degrees: rotation of 45 degrees",
        "t.yaml:7:22: shifts[1].schedule.kind: found \"sometimes\": expected one of toggle, once, window, gradual, sawtooth",
        "t.yaml:8:33: algorithm.n_steps: found the number 1.5: expected a whole number >= 2",
        "t.yaml:8:50: algorithm.clip_range: found -0.2: expected a number in [1e-6, 10]",
        "t.yaml:9:8: seeds: found an empty list: expected at least one seed",
    ];
    assert_eq!(got.len(), expected.len(), "{got:#?}");
    for (g, e) in got.iter().zip(expected) {
        assert!(g.starts_with(e), "got      {g}\nexpected {e}");
    }
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let err = load_file(Path::new("/nonexistent/x.yaml"), &Overrides::default()).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("cannot read /nonexistent/x.yaml"),
        "{err}"
    );
}

#[test]
fn base_config_is_valid() {
    load_str(BASE, "t", "t", &Overrides::default()).unwrap();
}

/// `fidelity`: the reference code's quirks, all at once or one by one (docs/fidelity.md).
#[test]
fn fidelity_turns_the_reference_quirks_on_and_names_the_runs() {
    use lifelong_config::Fidelity;
    use lifelong_config::algorithm::Minibatches;
    let load = |algo: &str, fidelity: Option<&str>, flag: Option<Fidelity>| {
        let text = match fidelity {
            Some(f) => format!("world: {{kind: jellybean}}\nalgorithm: {algo}\nfidelity: {f}\n"),
            None => format!("world: {{kind: jellybean}}\nalgorithm: {algo}\n"),
        };
        let o = Overrides {
            fidelity: flag,
            ..Default::default()
        };
        load_str(&text, "t.yaml", "t", &o).unwrap()
    };
    let minibatches = |c: &lifelong_config::ExperimentConfig| match &c.algorithm.config {
        AlgorithmConfig::Ppo(p) => p.curiosity.as_ref().map(|c| c.minibatches),
        _ => None,
    };
    // The default: nothing of the reference's, labels as they were.
    let plain = load("ppo_icm", None, None);
    assert_eq!(plain.fidelity, Fidelity::CORRECTED);
    assert_eq!(plain.algorithm.label, "ppo_icm");
    assert_eq!(minibatches(&plain), Some(Minibatches::Shuffled));
    // `reference`: both quirks, the pairs through the curiosity's own setting.
    let reference = load("ppo_icm", Some("reference"), None);
    assert_eq!(reference.fidelity, Fidelity::REFERENCE);
    assert_eq!(reference.algorithm.label, "ppo_icm_ref");
    assert_eq!(minibatches(&reference), Some(Minibatches::ReferencePairs));
    // The flag wins over the file.
    assert_eq!(
        load("ppo_icm", Some("corrected"), Some(Fidelity::REFERENCE)),
        reference
    );
    // PPO has no pairs: the scaling is every quirk that applies.
    let ppo = load("ppo", Some("reference"), None);
    assert_eq!(ppo.algorithm.label, "ppo_ref");
    assert!(ppo.fidelity.vision_scaled_by_255 && !ppo.fidelity.icm_reference_pairs);
    // One quirk without the other.
    let scaled = load(
        "ppo_icm",
        Some("{preset: reference, icm_reference_pairs: false}"),
        None,
    );
    assert_eq!(scaled.algorithm.label, "ppo_icm_scaled255");
    assert_eq!(minibatches(&scaled), Some(Minibatches::Shuffled));
    assert!(scaled.fidelity.vision_scaled_by_255);
    // The preset that already trains on the reference's pairs shows the quirk on.
    let pairs_preset = load("ppo_icm_reference_pairs", None, None);
    assert_eq!(pairs_preset.algorithm.label, "ppo_icm_reference_pairs");
    assert!(pairs_preset.fidelity.icm_reference_pairs);
    // config.resolved.json gives the same run back, its label not suffixed twice.
    for c in [&reference, &scaled, &ppo, &pairs_preset] {
        let json = serde_json::to_string_pretty(&c.to_json()).unwrap();
        assert_eq!(
            &load_str(&json, "resolved.json", "x", &Overrides::default()).unwrap(),
            c,
            "{json}"
        );
    }
    // An explicit label is kept.
    let labelled = load_str(
        "world: {kind: jellybean}\nalgorithm: {preset: ppo, label: mine}\nfidelity: reference\n",
        "t.yaml",
        "t",
        &Overrides::default(),
    )
    .unwrap();
    assert_eq!(labelled.algorithm.label, "mine");
}

#[test]
fn a_bad_fidelity_names_the_field_and_the_choices() {
    let p = one_problem(&format!("{BASE}fidelity: referenc\n"));
    assert!(
        p.starts_with("t.yaml:3:11: fidelity: ") && p.contains("reference"),
        "{p}"
    );
    let p = one_problem(&format!("{BASE}fidelity: {{vision_scaled: true}}\n"));
    assert!(
        p.contains("unknown key \"vision_scaled\"") && p.contains("vision_scaled_by_255"),
        "{p}"
    );
    let p = one_problem(&format!("{BASE}fidelity: {{vision_scaled_by_255: 3}}\n"));
    assert!(p.contains("fidelity.vision_scaled_by_255"), "{p}");
    let p = one_problem(&format!("{BASE}fidelity: {{vision_divisor: 0}}\n"));
    assert!(
        p.contains("fidelity.vision_divisor: found 0: expected a whole number from 1 to 65535"),
        "{p}"
    );
    let p = one_problem(&format!(
        "{BASE}fidelity: {{vision_scaled_by_255: true, vision_divisor: 16}}\n"
    ));
    assert!(p.contains("found 16 with vision_scaled_by_255 on"), "{p}");
}

#[test]
fn doses_of_the_scaling_and_the_reparametrised_first_layer_name_their_runs() {
    let load = |text: &str| load_str(text, "t.yaml", "t", &Overrides::default()).unwrap();
    let dose = load("world: {kind: jellybean}\nalgorithm: ppo\nfidelity: {vision_divisor: 16}\n");
    assert_eq!(dose.algorithm.label, "ppo_div16");
    assert_eq!(dose.fidelity.effective_vision_divisor(), 16);
    // 255 is the quirk itself: its label and config.
    let quirk = load("world: {kind: jellybean}\nalgorithm: ppo\nfidelity: {vision_divisor: 255}\n");
    let named =
        load("world: {kind: jellybean}\nalgorithm: ppo\nfidelity: {vision_scaled_by_255: true}\n");
    assert_eq!(quirk, named);
    assert_eq!(quirk.algorithm.label, "ppo_ref");
    let reparam =
        load("world: {kind: jellybean}\nalgorithm: {preset: ppo, first_layer_divisor: 255}\n");
    assert_eq!(reparam.algorithm.label, "ppo_reparam255");
    match &reparam.algorithm.config {
        AlgorithmConfig::Ppo(p) => assert_eq!(p.first_layer_divisor, 255),
        other => panic!("{other:?}"),
    }
    // Off, it leaves the resolved config as it was.
    let plain = load("world: {kind: jellybean}\nalgorithm: ppo\n");
    assert!(!plain.to_json().to_string().contains("first_layer_divisor"));
    assert!(
        reparam
            .to_json()
            .to_string()
            .contains("\"first_layer_divisor\":255")
    );
    let p =
        one_problem("world: {kind: cartpole}\nalgorithm: {preset: ppo, first_layer_divisor: 4}\n");
    assert!(
        p.contains("first_layer_divisor is 4, which reparametrises JellyBean's CNN"),
        "{p}"
    );
    let p =
        one_problem("world: {kind: jellybean}\nalgorithm: {preset: ppo, first_layer_divisor: 0}\n");
    assert!(
        p.contains("found 0: expected a whole number from 1 to 65535"),
        "{p}"
    );
}

#[test]
fn a_name_is_a_plain_name_not_a_path() {
    for bad in ["/tmp/x", "../../x", "a/b", "..", ".hidden", "", "a b"] {
        let p = one_problem(&format!("name: {bad:?}\n{BASE}"));
        assert!(
            p.starts_with("t.yaml:1:7: name: found") && p.contains("expected a plain name"),
            "{bad}: {p}"
        );
    }
    for good in ["jbw_colour_swap", "exp-1.v2", "x_x10"] {
        let c = load_str(
            &format!("name: {good}\n{BASE}"),
            "t.yaml",
            "t",
            &Overrides::default(),
        );
        assert_eq!(c.unwrap().name, good);
    }
}

#[test]
fn sizes_and_rates_that_cannot_run_are_refused_or_measured() {
    // A learning rate above 1 only runs to NaN.
    let p =
        one_problem("world: {kind: jellybean}\nalgorithm: {preset: ppo, learning_rate: 1e30}\n");
    assert!(p.contains("expected a number in (0, 1]"), "{p}");
    // Sizes are checked against the machine by `lifelong run` and `validate`, from this
    // estimate: a 2048-step JellyBean rollout is small, a 1e12-step one is terabytes.
    let load = |algo: &str| {
        load_str(
            &format!("world: {{kind: jellybean}}\nalgorithm: {algo}\n"),
            "t.yaml",
            "t",
            &Overrides::default(),
        )
        .unwrap()
        .memory_estimate()
    };
    let base = 256u64 << 20;
    // 4 copies x 2048 x (363 floats + 32 bytes).
    assert_eq!(load("ppo"), base + 4 * 2048 * (363 * 4 + 32));
    assert!(load("{preset: ppo, n_steps: 1e12}") > 4 << 40);
    // DQN's buffer: a byte per JellyBean value and 24 bytes per transition.
    assert_eq!(load("dqn"), base + 1_000_000 * (363 + 24));
}

#[test]
fn what_a_config_leaves_out_is_the_default() {
    // The two required fields given as the defaults are: everything else comes from Default.
    let c = load_str(
        "world: {kind: jellybean}\nalgorithm: ppo\n",
        "t.yaml",
        "minimal",
        &Overrides::default(),
    )
    .unwrap();
    let want = lifelong_config::ExperimentConfig {
        name: "minimal".into(),
        ..Default::default()
    };
    assert_eq!(c, want);
    assert_eq!(
        (c.steps.total_steps, c.steps.soft_horizon),
        (2_000_000, 10_000)
    );
}

/// docs/configuration.md is generated from the `settings!` declarations; it must say what the
/// code does. `LIFELONG_BLESS=1` rewrites it.
#[test]
fn the_configuration_reference_is_the_codes() {
    let path = manifest_dir().join("../../docs/configuration.md");
    let generated = lifelong_config::settings::reference_markdown();
    if std::env::var_os("LIFELONG_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("write docs/configuration.md");
    }
    let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        on_disk == generated,
        "docs/configuration.md differs from the settings! declarations: rerun with LIFELONG_BLESS=1"
    );
    // Spot checks against SB3 0.10's defaults, so a wrong default cannot bless itself silently.
    for row in [
        "| `learning_rate` | a number in (0, 1] | `0.0003` |",
        "| `n_steps` | a whole number >= 2 | `2048` |",
        "| `buffer_size` | a whole number >= 1 | `1000000` |",
        "| `exploration_final_eps` | a number in [0, 1] | `0.05` |",
        "| `networks` | a list of IPv4 addresses of this host's interfaces | `[\"127.0.0.1\"]` |",
    ] {
        assert!(generated.contains(row), "missing {row}");
    }
}

/// A choice's name in configs is the name the resolved config writes (serde's), so a resolved
/// config loads back.
#[test]
fn choice_names_are_the_written_names() {
    use lifelong_config::algorithm::{
        ActionSelection, CuriosityMethod, Exploration, Gradients, Minibatches,
    };
    use lifelong_config::settings::Choice;
    fn check<T: Choice + serde::Serialize>() {
        for (name, value) in T::CHOICES {
            assert_eq!(
                serde_json::to_value(value).unwrap(),
                serde_json::json!(name)
            );
        }
    }
    check::<CuriosityMethod>();
    check::<Minibatches>();
    check::<Gradients>();
    check::<Exploration>();
    check::<ActionSelection>();
    check::<lifelong_config::DetectorKind>();
}
