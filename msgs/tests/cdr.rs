//! CDR encoding against bytes worked out by hand from the CDR rules (little-endian, each
//! primitive aligned to its size from the start of the payload, strings as u32 length including
//! the NUL terminator, sequences as u32 count).

use lifelong_msgs::*;

#[test]
fn metric_bytes_by_hand() {
    let m = Metric {
        name: "ab".into(),
        value: 1.0,
    };
    let bytes = to_cdr(&m).unwrap();
    let mut expected = vec![0x00, 0x01, 0x00, 0x00]; // header: CDR_LE, options 0
    expected.extend_from_slice(&3u32.to_le_bytes()); // "ab" + NUL
    expected.extend_from_slice(b"ab\0");
    expected.push(0); // payload offset 7 padded to 8 for the f64
    expected.extend_from_slice(&1.0f64.to_le_bytes());
    assert_eq!(bytes, expected);
    assert_eq!(from_cdr::<Metric>(&bytes).unwrap(), m);
}

#[test]
fn nested_and_sequence_round_trip() {
    let p = Progress {
        stamp: Time::from_step(12_345),
        run: "/demo/1".into(),
        node: "env".into(),
        step: 12_345,
        metrics: vec![
            Metric {
                name: "rollout/reward_mean".into(),
                value: 0.25,
            },
            Metric {
                name: "time/fps".into(),
                value: 1e6,
            },
        ],
    };
    let bytes = to_cdr(&p).unwrap();
    assert_eq!(
        &bytes[4..8],
        &12_345i32.to_le_bytes(),
        "stamp.sec comes first"
    );
    assert_eq!(from_cdr::<Progress>(&bytes).unwrap(), p);
}

#[test]
fn nan_fields_round_trip_and_compare_equal() {
    let spec = ShiftSpec::cartpole_params(Some(2.0), None, Some(-10.0));
    assert!(spec.pole_half_length.is_nan());
    let back: ShiftSpec = from_cdr(&to_cdr(&spec).unwrap()).unwrap();
    assert_eq!(back, spec);
    assert_ne!(ShiftSpec::cartpole_params(Some(2.0), None, None), spec);
}

#[test]
fn big_endian_input_is_read() {
    // Metric { name: "", value: 2.0 } written big-endian by hand.
    let mut bytes = vec![0x00, 0x00, 0x00, 0x00];
    bytes.extend_from_slice(&1u32.to_be_bytes());
    bytes.push(0);
    bytes.extend_from_slice(&[0; 3]);
    bytes.extend_from_slice(&2.0f64.to_be_bytes());
    assert_eq!(
        from_cdr::<Metric>(&bytes).unwrap(),
        Metric {
            name: String::new(),
            value: 2.0
        }
    );
}

#[test]
fn truncated_and_foreign_bytes_are_errors_not_panics() {
    let bytes = to_cdr(&ShiftSpec::rotation(90)).unwrap();
    for len in 0..bytes.len() {
        assert!(
            from_cdr::<ShiftSpec>(&bytes[..len]).is_err(),
            "prefix of {len} bytes decoded"
        );
    }
    assert!(matches!(
        from_cdr::<Metric>(&[0, 1]),
        Err(CdrError::TooShort { len: 2 })
    ));
    assert!(matches!(
        from_cdr::<Metric>(&[0x00, 0x07, 0, 0, 0, 0, 0, 0]),
        Err(CdrError::Encapsulation([0x00, 0x07]))
    ));
}
