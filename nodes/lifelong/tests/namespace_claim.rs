//! Runs on one namespace and domain are exclusive: two launchers started at the same instant
//! both saw no schedule in their 1.5 s of listening, and both ran (each recording both runs'
//! traffic). Each launcher now claims its namespace as it starts; of two claims the earlier wins.
//! ROS on, on a domain of this test's own (CI runs it in a private network namespace).

mod common;

use common::*;
use std::process::Stdio;

#[test]
fn of_two_launchers_started_together_on_one_namespace_exactly_one_runs() {
    let _one = serial();
    let dir = temp_dir("claim");
    let config = write_config(&dir, "");
    for round in 0..3 {
        let start = |side: &str| {
            lifelong()
                .arg("run")
                .arg(&config)
                .args(["--steps", "2048", "--domain", "91", "--ns", "/claim/seed1"])
                .arg("--out")
                .arg(dir.join(format!("{side}{round}")))
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (start("a"), start("b"));
        track(&a);
        track(&b);
        let outputs = [a.wait_with_output().unwrap(), b.wait_with_output().unwrap()];
        let ran: Vec<bool> = outputs.iter().map(|o| o.status.success()).collect();
        let said: Vec<String> = outputs
            .iter()
            .map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
            .collect();
        assert_eq!(
            ran.iter().filter(|r| **r).count(),
            1,
            "round {round}: exactly one of the two runs: {said:?}"
        );
        let refused = &said[ran.iter().position(|r| !r).unwrap()];
        assert!(
            refused.contains("claimed namespace /claim/seed1 on ROS domain 91 first")
                || refused.contains("another run is live in namespace /claim/seed1"),
            "round {round}: {refused}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
