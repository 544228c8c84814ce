//! A node's live parameters served over DDS and turned from another participant with
//! [`ParameterClient`], as `ros2 param` turns them. Run inside a private network namespace
//! (scripts/test.sh does); domain 64 is this file's.

use lifelong_bus::{
    DeclaredParameter, LiveParameters, ParameterDescription, ParameterValue, RosContext,
};
use std::net::Ipv4Addr;
use std::time::{Duration, Instant};

const WAIT: Duration = Duration::from_secs(10);

fn requests_within(node: &lifelong_bus::RosNode, wait: Duration) -> Vec<(String, f64)> {
    let deadline = Instant::now() + wait;
    loop {
        let got = node.take_parameter_requests();
        if !got.is_empty() || Instant::now() > deadline {
            return got;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn a_remote_client_lists_gets_and_sets_and_a_bad_value_is_refused_with_its_reason() {
    let served = RosContext::new(64, &[Ipv4Addr::LOCALHOST]).unwrap();
    let asking = RosContext::new(64, &[Ipv4Addr::LOCALHOST]).unwrap();
    let parameters = LiveParameters {
        declared: vec![DeclaredParameter {
            name: "algorithm.ent_coef".into(),
            value: 0.0,
            description: "PPO's entropy coefficient".into(),
            constraints: "a number >= 0".into(),
        }],
        check: Box::new(|name, value| {
            if value >= 0.0 {
                Ok(())
            } else {
                Err(format!("{name}: found {value}: expected a number >= 0"))
            }
        }),
    };
    let mut node = served
        .node_with_parameters("/params_test/seed1", "learner", Some(parameters))
        .unwrap();
    node.spin_in_background().unwrap();
    // The declared value is the config's, not a request.
    assert_eq!(node.take_parameter_requests(), vec![]);

    let mut me = asking.node("/params_test/seed1", "asker").unwrap();
    let client = me.parameter_client("/params_test/seed1/learner").unwrap();
    me.spin_in_background().unwrap();
    client.wait_for_services(&me, WAIT).unwrap();
    let mut names = client.list(WAIT).unwrap();
    names.sort();
    assert_eq!(names, ["algorithm.ent_coef", "use_sim_time"]);
    let get = || client.get(&["algorithm.ent_coef".into()], WAIT).unwrap();
    assert_eq!(get(), [ParameterValue::Double(0.0)]);
    // What the node declared of it, and for a name it does not have, ros2-client's default.
    let described = client
        .describe(&["algorithm.ent_coef".into(), "nothing".into()], WAIT)
        .unwrap();
    assert_eq!(
        described[0],
        ParameterDescription {
            name: "algorithm.ent_coef".into(),
            type_name: "double",
            description: "PPO's entropy coefficient".into(),
            constraints: "a number >= 0".into(),
            read_only: false,
        }
    );
    assert_eq!(
        (described[1].type_name, described[1].read_only),
        ("not set", true)
    );

    let refused = client
        .set("algorithm.ent_coef", ParameterValue::Double(-1.0), WAIT)
        .unwrap();
    assert_eq!(
        refused,
        Err("algorithm.ent_coef: found -1: expected a number >= 0".to_string())
    );
    // A change of type is refused by the store before the check.
    assert!(
        client
            .set("algorithm.ent_coef", ParameterValue::Integer(1), WAIT)
            .unwrap()
            .is_err()
    );
    assert_eq!(get(), [ParameterValue::Double(0.0)]);
    assert_eq!(
        requests_within(&node, Duration::from_millis(200)),
        vec![],
        "refused values are no requests"
    );

    let taken = client
        .set("algorithm.ent_coef", ParameterValue::Double(0.01), WAIT)
        .unwrap();
    assert_eq!(taken, Ok(()));
    assert_eq!(get(), [ParameterValue::Double(0.01)]);
    assert_eq!(
        requests_within(&node, WAIT),
        vec![("algorithm.ent_coef".to_string(), 0.01)]
    );
    // A value the node shows itself (a replayed change) is no request either.
    node.show_parameter("algorithm.ent_coef", 0.02).unwrap();
    assert_eq!(get(), [ParameterValue::Double(0.02)]);
    assert_eq!(node.take_parameter_requests(), vec![]);
}

#[test]
fn a_client_of_a_node_that_is_not_there_says_so_in_time() {
    let ctx = RosContext::new(64, &[Ipv4Addr::LOCALHOST]).unwrap();
    let mut me = ctx.node("/params_test/seed2", "asker").unwrap();
    assert!(me.parameter_client("learner").is_err());
    let client = me.parameter_client("/params_test/seed2/nobody").unwrap();
    me.spin_in_background().unwrap();
    let started = Instant::now();
    let e = client
        .wait_for_services(&me, Duration::from_millis(500))
        .unwrap_err()
        .to_string();
    assert!(started.elapsed() < Duration::from_secs(3), "{e}");
    assert!(
        e.contains("/params_test/seed2/nobody/list_parameters") && e.contains("no such node"),
        "{e}"
    );
}
