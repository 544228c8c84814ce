//! A run with ROS on records its traffic as MCAP in ROS 2's layout, holding every changepoint
//! evaluation and shift event the run's CSV files hold, decodable by its schema's types. Opens
//! DDS: runs in the test namespace (scripts/test.sh), each run on a domain of its own.

mod common;

use common::{lifelong, only_run_dir, serial, temp_dir, write_config};
use lifelong_msgs::{Changepoint, ShiftEvent, from_cdr};
use std::collections::BTreeMap;
use std::path::Path;

fn rows(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count() - 1
}

fn check_recording(run: &Path) {
    let bytes = std::fs::read(run.join("ros.mcap")).unwrap();
    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .find_map(|r| match r.unwrap() {
            mcap::records::Record::Header(h) => Some(h),
            _ => None,
        })
        .unwrap();
    assert_eq!(header.profile, "ros2");
    let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
    let mut first_changepoint = None;
    let mut recorded_steps = std::collections::BTreeSet::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let m = message.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(
            (
                schema.encoding.as_str(),
                m.channel.message_encoding.as_str()
            ),
            ("ros2msg", "cdr")
        );
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
        if schema.name == "lifelong_msgs/msg/Changepoint" {
            let cp = from_cdr::<Changepoint>(&m.data).unwrap();
            recorded_steps.insert(cp.step);
            first_changepoint.get_or_insert(cp);
        }
        if schema.name == "lifelong_msgs/msg/ShiftEvent" {
            from_cdr::<ShiftEvent>(&m.data).unwrap();
        }
    }
    let count = |topic: &str| per_topic.get(topic).copied().unwrap_or(0);
    let logged = std::fs::read_to_string(run.join("detector_signals.csv")).unwrap();
    let missing: std::collections::BTreeSet<&str> = logged
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .filter(|s| !recorded_steps.contains(&s.parse::<u64>().unwrap()))
        .collect();
    assert_eq!(
        count("/mp/seed1/changepoint"),
        rows(&run.join("detector_signals.csv")),
        "{per_topic:?}; evaluations of steps {missing:?} missing"
    );
    assert_eq!(
        count("/mp/seed1/shift/events"),
        rows(&run.join("shifts.csv"))
    );
    assert_eq!(count("/mp/seed1/shift/schedule"), 1, "{per_topic:?}");
    assert!(
        count("/clock") > 0 && count("/mp/seed1/progress") > 0,
        "{per_topic:?}"
    );
    // The first evaluation, as detector_signals.csv's first row has it.
    let first = std::fs::read_to_string(run.join("detector_signals.csv")).unwrap();
    let row: Vec<&str> = first.lines().nth(1).unwrap().split(',').collect();
    let cp = first_changepoint.unwrap();
    assert_eq!(
        (cp.step.to_string().as_str(), cp.component.as_str()),
        (row[0], row[2])
    );
}

#[test]
fn a_run_records_every_signal_it_logs_as_ros2_mcap() {
    let _one = serial();
    let dir = temp_dir("recording");
    let config = write_config(&dir, "");
    for (mode, domain) in [("multi_process", "74"), ("in_process", "75")] {
        let out = dir.join(mode);
        let mut cmd = lifelong();
        cmd.arg("run").arg(&config).arg("--out").arg(&out);
        cmd.args(["--steps", "30000", "--domain", domain]);
        if mode == "in_process" {
            cmd.arg("--in-process");
        }
        let done = cmd.output().unwrap();
        let stdout = String::from_utf8_lossy(&done.stdout);
        assert!(
            done.status.success(),
            "{stdout}{}",
            String::from_utf8_lossy(&done.stderr)
        );
        assert!(stdout.contains("recording: "), "{stdout}");
        check_recording(&only_run_dir(&out));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ros_record_false_records_nothing() {
    let _one = serial();
    let dir = temp_dir("no-recording");
    let config = write_config(&dir, "ros: {record: false}");
    let done = lifelong()
        .arg("run")
        .arg(&config)
        .arg("--out")
        .arg(dir.join("runs"))
        .args(["--steps", "3000", "--domain", "76", "--in-process"])
        .output()
        .unwrap();
    assert!(done.status.success());
    let run = only_run_dir(&dir.join("runs"));
    assert!(!run.join("ros.mcap").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
