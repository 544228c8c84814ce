//! The `.msg` files and the Rust types must agree in every field name, type and order, and in
//! every constant; CMakeLists.txt must list every `.msg` file.

use lifelong_msgs::*;

/// This package's directory, asked at run time (cargo test sets it): the value compiled in goes
/// stale when another checkout of the same sources built this test in a shared target directory.
fn manifest_dir() -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

#[derive(Debug, PartialEq)]
enum Line {
    Field {
        ros_type: String,
        name: String,
    },
    Constant {
        ros_type: String,
        name: String,
        value: String,
    },
}

/// Parses the subset of the rosidl `.msg` grammar this package uses: comments, constants
/// (`type NAME=value`) and fields (`type name`, optionally with a default value).
fn parse_msg(text: &str) -> Vec<Line> {
    let mut lines = Vec::new();
    for raw in text.lines() {
        // A `#` inside a quoted string constant would break this; none of ours contains one.
        let line = raw.split('#').next().unwrap().trim();
        if line.is_empty() {
            continue;
        }
        let (ros_type, rest) = line.split_once(char::is_whitespace).expect("type and name");
        let rest = rest.trim();
        if let Some((name, value)) = rest.split_once('=') {
            let value = value.trim().trim_matches('"').to_string();
            lines.push(Line::Constant {
                ros_type: ros_type.into(),
                name: name.trim().into(),
                value,
            });
        } else {
            let name = rest.split_whitespace().next().unwrap();
            lines.push(Line::Field {
                ros_type: ros_type.into(),
                name: name.into(),
            });
        }
    }
    lines
}

fn check<M: RosMessage>() {
    assert_eq!(M::PACKAGE, "lifelong_msgs");
    let path = manifest_dir().join("msg").join(format!("{}.msg", M::NAME));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let parsed = parse_msg(&text);
    let fields: Vec<_> = parsed
        .iter()
        .filter_map(|l| match l {
            Line::Field { ros_type, name } => Some((name.clone(), ros_type.clone())),
            _ => None,
        })
        .collect();
    let rust_fields: Vec<_> = M::fields()
        .into_iter()
        .map(|f| (f.name.to_string(), f.ros_type))
        .collect();
    assert_eq!(
        fields,
        rust_fields,
        "fields of {} differ from {}",
        M::NAME,
        path.display()
    );
    let constants: Vec<_> = parsed
        .iter()
        .filter_map(|l| match l {
            Line::Constant {
                ros_type,
                name,
                value,
            } => Some((name.clone(), ros_type.clone(), value.clone())),
            _ => None,
        })
        .collect();
    let rust_constants: Vec<_> = M::constants()
        .into_iter()
        .map(|c| (c.name.to_string(), c.ros_type, c.value))
        .collect();
    assert_eq!(constants, rust_constants, "constants of {} differ", M::NAME);
}

#[test]
fn every_msg_file_matches_its_rust_type() {
    macro_rules! visit {
        ($t:ident) => {
            check::<$t>();
        };
    }
    for_each_message!(visit);
}

#[test]
fn every_msg_file_has_a_rust_type_and_a_cmake_entry() {
    let mut names = Vec::new();
    macro_rules! visit {
        ($t:ident) => {
            names.push(<$t as RosMessage>::NAME.to_string());
        };
    }
    for_each_message!(visit);
    let dir = manifest_dir();
    let mut files: Vec<String> = std::fs::read_dir(dir.join("msg"))
        .unwrap()
        .map(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .trim_end_matches(".msg")
                .to_string()
        })
        .collect();
    files.sort();
    names.sort();
    assert_eq!(
        files, names,
        "msg/ and for_each_message! list different messages"
    );
    let cmake = std::fs::read_to_string(dir.join("CMakeLists.txt")).unwrap();
    for name in &names {
        assert!(
            cmake.contains(&format!("\"msg/{name}.msg\"")),
            "CMakeLists.txt lacks msg/{name}.msg"
        );
    }
}

#[test]
fn rosgraph_clock_matches_ros() {
    // rosgraph_msgs/msg/Clock.msg: "builtin_interfaces/Time clock"
    assert_eq!(Clock::type_name(), "rosgraph_msgs/msg/Clock");
    assert_eq!(
        Clock::fields(),
        vec![FieldDesc {
            name: "clock",
            ros_type: "builtin_interfaces/Time".into()
        }]
    );
    let bytes = to_cdr(&Clock {
        clock: Time::from_step(7),
    })
    .unwrap();
    assert_eq!(bytes, [0, 1, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0]);
}

#[test]
fn builtin_time_matches_ros() {
    assert_eq!(Time::type_name(), "builtin_interfaces/msg/Time");
    assert_eq!(
        Time::fields(),
        vec![
            FieldDesc {
                name: "sec",
                ros_type: "int32".into()
            },
            FieldDesc {
                name: "nanosec",
                ros_type: "uint32".into()
            }
        ]
    );
    assert_eq!(
        <Time as RosType>::ros_type("lifelong_msgs"),
        "builtin_interfaces/Time"
    );
}

/// An MCAP `ros2msg` schema is the type's definition and, once each, every type it uses; each
/// part parses as the `.msg` file of its type does.
#[test]
fn a_schema_holds_every_type_a_message_uses_once() {
    let schema = ros2msg_schema::<ShiftSchedule>();
    let line = "=".repeat(80);
    let parts: Vec<&str> = schema.split(&format!("{line}\n")).collect();
    let names: Vec<&str> = parts[1..]
        .iter()
        .map(|p| p.lines().next().unwrap().trim_start_matches("MSG: "))
        .collect();
    assert_eq!(
        names,
        ["lifelong_msgs/ScheduledShift", "lifelong_msgs/ShiftSpec"]
    );
    // Types nested twice (Progress: Metric, and Time at the top) appear once each.
    let progress = ros2msg_schema::<Progress>();
    assert_eq!(
        progress.matches("MSG: builtin_interfaces/Time\n").count(),
        1
    );
    assert_eq!(progress.matches("MSG: lifelong_msgs/Metric\n").count(), 1);
    assert_eq!(
        parse_msg(parts[0]),
        parse_msg(&msg_definition::<ShiftSchedule>())
    );
    let spec_part = parts[2].split_once('\n').unwrap().1;
    let text = std::fs::read_to_string(manifest_dir().join("msg/ShiftSpec.msg")).unwrap();
    let mut from_file = parse_msg(&text);
    let mut from_schema = parse_msg(spec_part);
    // Constants come first in a schema, where the file puts them beside their fields.
    let key = |l: &Line| match l {
        Line::Constant { name, .. } => (0, name.clone()),
        Line::Field { .. } => (1, String::new()),
    };
    from_file.sort_by_key(key);
    from_schema.sort_by_key(key);
    assert_eq!(from_schema, from_file);
}
