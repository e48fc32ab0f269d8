//! The codec: every message round-trips; everything malformed is refused with the right error.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;
use socrates_proto::codec::{MAX_PAYLOAD_BYTES, WIRE_VERSION};
use socrates_proto::*;

fn meta<M: Message>() -> Meta {
    Meta::new::<M>("test/1", 7).with_traceparent(Some("00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01".into()))
}

fn finite() -> impl Strategy<Value = f64> {
    -1.0e6..1.0e6f64
}

fn pose() -> impl Strategy<Value = Pose2D> {
    (finite(), finite(), -10.0..10.0f64).prop_map(|(x, y, theta)| Pose2D { x, y, theta })
}

fn frame() -> impl Strategy<Value = CameraFrame> {
    (1u32..16, 1u32..16, pose(), any::<u64>(), proptest::option::of("[a-z]{1,8}")).prop_flat_map(
        |(w, h, pose, stamp, id)| {
            proptest::collection::vec(any::<u8>(), (w * h * 3) as usize).prop_map(move |data| CameraFrame {
                image: Image { encoding: ImageEncoding::Rgb8, width: w, height: h, data },
                depth: None,
                intrinsics: CameraIntrinsics { fx: 320.0, fy: 320.0, cx: 320.0, cy: 240.0 },
                pose,
                stamp_ns: stamp,
                sim_truth: id.clone().map(|person_id| {
                    vec![SimPersonInView {
                        person_id,
                        bbox: BoundingBox { x1: 1.0, y1: 2.0, x2: 3.0, y2: 4.0 },
                        distance_m: 3.0,
                        bearing_rad: 0.1,
                        visible_fraction: 1.0,
                        facing_rad: 0.0,
                        attributes: PersonAttributes {
                            upper_colour: "white".into(),
                            hair_colour: "black".into(),
                            ..Default::default()
                        },
                    }]
                }),
            })
        },
    )
}

fn round_trip<M: Message + PartialEq + std::fmt::Debug>(msg: &M) {
    let m = meta::<M>();
    let wire = encode(msg, &m).unwrap();
    let (back, back_meta) = decode::<M>(&wire.payload, Some(&wire.attachment)).unwrap();
    assert_eq!(&back, msg);
    assert_eq!(back_meta, m);
}

proptest! {
    #[test]
    fn velocity_round_trips(vx in -3.0..3.0f64, vy in -3.0..3.0f64, omega in -3.0..3.0f64, ttl_ms in any::<u32>()) {
        round_trip(&VelocityCommand { twist: Twist2D { vx, vy, omega }, ttl_ms, source: CommandSource::Navigation });
    }

    #[test]
    fn frames_round_trip(f in frame()) {
        round_trip(&f);
    }

    #[test]
    fn mission_commands_round_trip(appearance in "[a-z ]{1,40}[a-z]", clue in "[a-z]{1,40}", id in "[a-z0-9]{1,12}") {
        round_trip(&MissionCommand::Start(MissionRequest {
            mission_id: id, appearance, clue, map: "house".into(),
            search: SearchMethod::Socrates, approach: ApproachMethod::Hybrid,
        }));
    }

    #[test]
    fn state_round_trips(p in pose(), odo in 0.0..1e4f64, estopped in any::<bool>()) {
        round_trip(&RobotState {
            pose: p, velocity: Twist2D::ZERO, estopped, command_fresh: !estopped, bumped: false,
            odometer_m: odo, backend: "sim".into(), stamp_ns: 1,
            driver: Some(CommandSource::Approach), refused_commands: 3, blocked_m: estopped.then_some(0.4),
        });
    }

    /// Any byte string as payload, with a valid attachment, either decodes or is refused with a
    /// typed error: never a panic.
    #[test]
    fn arbitrary_payloads_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let m = meta::<RobotState>();
        let wire = encode(&RobotState {
            pose: Pose2D::default(), velocity: Twist2D::ZERO, estopped: false, command_fresh: true,
            bumped: false, odometer_m: 0.0, backend: "sim".into(), stamp_ns: 0,
            driver: None, refused_commands: 0, blocked_m: None,
        }, &m).unwrap();
        let _ = decode::<RobotState>(&bytes, Some(&wire.attachment));
        let _ = decode::<MissionCommand>(&bytes, Some(&bytes));
        let _ = decode::<CameraFrame>(&bytes, Some(&wire.attachment));
    }

    /// Appending anything to a valid payload is caught as trailing bytes.
    #[test]
    fn trailing_bytes_are_refused(extra in proptest::collection::vec(any::<u8>(), 1..64)) {
        let cmd = VelocityCommand::new(CommandSource::Teleop, Twist2D { vx: 0.5, vy: 0.0, omega: 0.0 }, 200);
        let wire = encode(&cmd, &meta::<VelocityCommand>()).unwrap();
        let mut payload = wire.payload.clone();
        payload.extend_from_slice(&extra);
        let err = decode::<VelocityCommand>(&payload, Some(&wire.attachment)).unwrap_err();
        prop_assert!(matches!(err, DecodeError::TrailingBytes { .. }), "{err:?}");
    }

    /// Every strict prefix of a valid payload is refused.
    #[test]
    fn truncation_is_refused(cut in 0usize..40) {
        let cmd = MissionCommand::Cancel { mission_id: "m-0123456789abcdef".into() };
        let wire = encode(&cmd, &meta::<MissionCommand>()).unwrap();
        let cut = cut.min(wire.payload.len() - 1);
        prop_assert!(decode::<MissionCommand>(&wire.payload[..cut], Some(&wire.attachment)).is_err());
    }
}

fn cmd_wire() -> Encoded {
    let cmd = VelocityCommand::new(CommandSource::Teleop, Twist2D { vx: 0.5, vy: 0.0, omega: 0.0 }, 200);
    encode(&cmd, &meta::<VelocityCommand>()).unwrap()
}

#[test]
fn unknown_wire_version_is_refused() {
    let wire = cmd_wire();
    let mut att = wire.attachment.clone();
    att[..2].copy_from_slice(&(WIRE_VERSION + 1).to_le_bytes());
    assert_eq!(
        decode::<VelocityCommand>(&wire.payload, Some(&att)).unwrap_err(),
        DecodeError::WireVersion { found: WIRE_VERSION + 1, expected: WIRE_VERSION }
    );
}

#[test]
fn missing_or_garbage_metadata_is_refused() {
    let wire = cmd_wire();
    assert_eq!(decode::<VelocityCommand>(&wire.payload, None).unwrap_err(), DecodeError::MissingMeta);
    let mut garbage = WIRE_VERSION.to_le_bytes().to_vec();
    garbage.extend_from_slice(&[0xff; 9]);
    assert!(matches!(decode::<VelocityCommand>(&wire.payload, Some(&garbage)), Err(DecodeError::MalformedMeta(_))));
    assert!(matches!(decode::<VelocityCommand>(&wire.payload, Some(&[1])), Err(DecodeError::MalformedMeta(_))));
}

#[test]
fn wrong_kind_is_refused() {
    let wire = cmd_wire();
    let err = decode::<RobotControl>(&wire.payload, Some(&wire.attachment)).unwrap_err();
    assert_eq!(err, DecodeError::WrongKind { expected: "RobotControl", found: "VelocityCommand".into() });
}

#[test]
fn oversize_payloads_are_refused_before_parsing() {
    let wire = cmd_wire();
    let big = vec![0u8; 10_000];
    assert!(matches!(
        decode::<VelocityCommand>(&big, Some(&wire.attachment)),
        Err(DecodeError::Oversize { max: 256, .. })
    ));
    // A huge image cannot even be sent.
    let frame = CameraFrame {
        image: Image {
            encoding: ImageEncoding::Png,
            width: 30000,
            height: 30000,
            data: vec![0; MAX_PAYLOAD_BYTES + 1],
        },
        depth: None,
        intrinsics: CameraIntrinsics { fx: 1.0, fy: 1.0, cx: 0.0, cy: 0.0 },
        pose: Pose2D::default(),
        stamp_ns: 0,
        sim_truth: None,
    };
    assert!(matches!(encode(&frame, &meta::<CameraFrame>()), Err(EncodeError::Oversize { .. })));
}

#[test]
fn a_forged_length_prefix_cannot_allocate_gigabytes() {
    // An Rgb8 image whose data length claims 2^40 bytes.
    let wire = encode(
        &PerceptionRequest::Detect {
            inputs: vec![PerceptionInput {
                image: Image { encoding: ImageEncoding::Png, width: 1, height: 1, data: vec![1, 2, 3] },
                sim_truth: None,
            }],
        },
        &meta::<PerceptionRequest>(),
    )
    .unwrap();
    let mut forged = wire.payload[..wire.payload.len() - 4].to_vec();
    forged.truncate(forged.len() - 1);
    forged.extend_from_slice(&[253, 0, 0, 0, 0, 0, 1, 0, 0]); // varint u64 = 2^40
    let err = decode::<PerceptionRequest>(&forged, Some(&wire.attachment)).unwrap_err();
    assert!(matches!(err, DecodeError::Malformed { .. } | DecodeError::TrailingBytes { .. }), "{err:?}");
}

#[test]
fn nan_poses_and_empty_text_are_refused_both_ways() {
    let bad = NavGoal { goal: Pose2D { x: f64::NAN, y: 0.0, theta: 0.0 }, tolerance_m: 0.2 };
    assert!(matches!(encode(&bad, &meta::<NavGoal>()), Err(EncodeError::Invalid { .. })));
    // A peer that skips validation (hand-made bytes) is still refused on decode.
    let payload = bincode::serde::encode_to_vec(bad, bincode::config::standard()).unwrap();
    let wire = encode(&NavGoal { goal: Pose2D::default(), tolerance_m: 0.2 }, &meta::<NavGoal>()).unwrap();
    assert!(matches!(decode::<NavGoal>(&payload, Some(&wire.attachment)), Err(DecodeError::Invalid { .. })));

    let empty = MissionCommand::Start(MissionRequest {
        mission_id: "m1".into(),
        appearance: "   ".into(),
        clue: "professor".into(),
        map: "lab".into(),
        search: SearchMethod::Socrates,
        approach: ApproachMethod::Hybrid,
    });
    assert!(matches!(encode(&empty, &meta::<MissionCommand>()), Err(EncodeError::Invalid { .. })));
    let huge = MissionCommand::Start(MissionRequest {
        mission_id: "m1".into(),
        appearance: "a".repeat(10_000),
        clue: "professor".into(),
        map: "lab".into(),
        search: SearchMethod::Socrates,
        approach: ApproachMethod::Hybrid,
    });
    assert!(matches!(encode(&huge, &meta::<MissionCommand>()), Err(EncodeError::Invalid { .. })));
}

#[test]
fn rgb_size_mismatch_is_refused() {
    let frame = CameraFrame {
        image: Image { encoding: ImageEncoding::Rgb8, width: 4, height: 4, data: vec![0; 10] },
        depth: None,
        intrinsics: CameraIntrinsics { fx: 1.0, fy: 1.0, cx: 0.0, cy: 0.0 },
        pose: Pose2D::default(),
        stamp_ns: 0,
        sim_truth: None,
    };
    assert!(matches!(encode(&frame, &meta::<CameraFrame>()), Err(EncodeError::Invalid { .. })));
}

/// A sender of wire version 1 (velocity commands without a source) is refused with an error
/// that names both versions, not misread as a command of some source.
#[test]
fn a_version_1_velocity_command_is_refused_with_a_clear_error() {
    let wire = cmd_wire();
    let mut att = wire.attachment.clone();
    att[..2].copy_from_slice(&1u16.to_le_bytes());
    // Version 1's layout: the twist and the ttl, nothing after.
    let old_payload = &wire.payload[..wire.payload.len() - 1];
    let err = decode::<VelocityCommand>(old_payload, Some(&att)).unwrap_err();
    assert_eq!(err, DecodeError::WireVersion { found: 1, expected: 5 });
    assert_eq!(err.to_string(), "unsupported wire version 1 (this build speaks 5)");
}

/// Senders of wire versions 2 (events whose kind was free text) and 3 (events without the
/// person they are about) are refused the same way: their events would otherwise be misread.
#[test]
fn older_mission_events_are_refused_with_a_clear_error() {
    let event = MissionEvent {
        mission_id: "m".into(),
        severity: Severity::Info,
        kind: EventKind::Found,
        message: "found".into(),
        pose: None,
        person: None,
        stamp_ns: 1,
    };
    let wire = encode(&event, &meta::<MissionEvent>()).unwrap();
    for old in [2u16, 3, 4] {
        let mut att = wire.attachment.clone();
        att[..2].copy_from_slice(&old.to_le_bytes());
        let err = decode::<MissionEvent>(&wire.payload, Some(&att)).unwrap_err();
        assert_eq!(err.to_string(), format!("unsupported wire version {old} (this build speaks 5)"));
    }
}

/// The layout of the velocity command and the robot state, byte for byte: a change to either
/// without a wire-version bump fails here.
#[test]
fn golden_bytes_of_the_velocity_command_and_the_robot_state() {
    assert_eq!(WIRE_VERSION, 5, "a wire-version bump: update the golden bytes below with it");
    let cmd = VelocityCommand::new(CommandSource::Teleop, Twist2D { vx: 0.5, vy: -0.25, omega: 1.0 }, 300);
    let wire = encode(&cmd, &meta::<VelocityCommand>()).unwrap();
    assert_eq!(hex(&wire.payload), GOLDEN_VELOCITY);
    let state = RobotState {
        pose: Pose2D::new(1.0, 2.0, 0.5),
        velocity: Twist2D::ZERO,
        estopped: false,
        command_fresh: true,
        bumped: false,
        odometer_m: 3.0,
        backend: "sim".into(),
        stamp_ns: 42,
        driver: Some(CommandSource::Navigation),
        refused_commands: 2,
        blocked_m: Some(0.5),
    };
    let wire = encode(&state, &meta::<RobotState>()).unwrap();
    assert_eq!(hex(&wire.payload), GOLDEN_STATE);
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

const GOLDEN_VELOCITY: &str = "000000000000e03f000000000000d0bf000000000000f03ffb2c0103";
const GOLDEN_STATE: &str = "000000000000f03f0000000000000040000000000000e03f00000000000000000000000000000000000000000000000000010000000000000008400373696d2a01010201000000000000e03f";

/// An E-stop whose payload is exactly `len` bytes (its reason padded).
fn estop_of_payload_len(len: usize) -> RobotControl {
    let with = |n: usize| RobotControl::EStop { reason: "x".repeat(n) };
    // 300 characters already take the 3-byte length prefix the padded reason will have.
    let overhead = encode(&with(300), &meta::<RobotControl>()).unwrap().payload.len() - 300;
    with(len - overhead)
}

/// The size limits hold to the byte, both ways: a payload of exactly a kind's limit is sent
/// and received, one byte more is refused by the sender and by the receiver.
#[test]
fn payload_limits_are_exact_to_the_byte_on_both_sides() {
    let at_limit = estop_of_payload_len(RobotControl::MAX_BYTES);
    let wire = encode(&at_limit, &meta::<RobotControl>()).unwrap();
    assert_eq!(wire.payload.len(), RobotControl::MAX_BYTES);
    assert_eq!(decode::<RobotControl>(&wire.payload, Some(&wire.attachment)).unwrap().0, at_limit);
    let over = estop_of_payload_len(RobotControl::MAX_BYTES + 1);
    assert!(matches!(
        encode(&over, &meta::<RobotControl>()),
        Err(EncodeError::Oversize { size, max, .. }) if size == max + 1 && max == RobotControl::MAX_BYTES
    ));
    let mut long = wire.payload.clone();
    long.push(0);
    assert!(matches!(
        decode::<RobotControl>(&long, Some(&wire.attachment)),
        Err(DecodeError::Oversize { size, max, .. }) if size == max + 1
    ));
    // Camera frames may be as large as the global limit, 64 MiB, and not one byte larger.
    assert_eq!(MAX_PAYLOAD_BYTES, 64 << 20);
    let frame_meta = encode_meta_of::<CameraFrame>();
    let big = vec![0u8; MAX_PAYLOAD_BYTES];
    let err = decode::<CameraFrame>(&big, Some(&frame_meta)).unwrap_err();
    assert!(!matches!(err, DecodeError::Oversize { .. }), "{err}");
    let bigger = vec![0u8; MAX_PAYLOAD_BYTES + 1];
    assert!(matches!(
        decode::<CameraFrame>(&bigger, Some(&frame_meta)),
        Err(DecodeError::Oversize { max, .. }) if max == MAX_PAYLOAD_BYTES
    ));
}

/// An attachment naming kind `M` (the sender's meta is not checked against the payload).
fn encode_meta_of<M: Message>() -> Vec<u8> {
    encode(&RobotControl::Reset, &meta::<M>()).unwrap().attachment
}

/// Attachments: 4 KiB is accepted, a byte more is not; trailing bytes after a message are
/// counted exactly; every rejection has its own stable label (the health's counters use them).
#[test]
fn attachment_limit_trailing_byte_count_and_labels() {
    use socrates_proto::codec::MAX_ATTACHMENT_BYTES;
    assert_eq!(MAX_ATTACHMENT_BYTES, 4096);
    let wire = cmd_wire();
    // Pad the source id until the attachment is exactly the limit.
    let with_id = |n: usize| {
        let m = Meta::new::<VelocityCommand>("s".repeat(n), 1);
        encode(&VelocityCommand::new(CommandSource::Other, Twist2D::ZERO, 100), &m).unwrap()
    };
    let overhead = with_id(300).attachment.len() - 300;
    let exact = with_id(MAX_ATTACHMENT_BYTES - overhead);
    assert_eq!(exact.attachment.len(), MAX_ATTACHMENT_BYTES);
    let ok = decode::<VelocityCommand>(&exact.payload, Some(&exact.attachment));
    assert!(ok.is_ok(), "{ok:?}");
    let over = with_id(MAX_ATTACHMENT_BYTES - overhead + 1);
    let err = decode::<VelocityCommand>(&over.payload, Some(&over.attachment)).unwrap_err();
    assert!(matches!(&err, DecodeError::MalformedMeta(m) if m.contains("over the limit")), "{err}");

    let mut padded = wire.payload.clone();
    padded.extend([0, 0, 0]);
    let err = decode::<VelocityCommand>(&padded, Some(&wire.attachment)).unwrap_err();
    assert!(matches!(err, DecodeError::TrailingBytes { extra: 3, .. }), "{err}");

    let mut future = wire.attachment.clone();
    future[..2].copy_from_slice(&9u16.to_le_bytes());
    let rs = vec![0u8; 300];
    let labels = [
        decode::<VelocityCommand>(&wire.payload, None).unwrap_err().label(),
        err.label(),
        decode::<VelocityCommand>(&wire.payload, Some(&future)).unwrap_err().label(),
        decode::<RobotState>(&wire.payload, Some(&wire.attachment)).unwrap_err().label(),
        decode::<VelocityCommand>(&rs, Some(&wire.attachment)).unwrap_err().label(),
        decode::<VelocityCommand>(&[0xff], Some(&wire.attachment)).unwrap_err().label(),
        decode::<VelocityCommand>(&wire.payload, Some(&[1])).unwrap_err().label(),
    ];
    assert_eq!(
        labels,
        ["missing_meta", "trailing_bytes", "wire_version", "wrong_kind", "oversize", "malformed", "malformed_meta"]
    );
    let nan = VelocityCommand::new(CommandSource::Other, Twist2D { vx: f64::NAN, vy: 0.0, omega: 0.0 }, 100);
    let payload = bincode::serde::encode_to_vec(nan, bincode::config::standard()).unwrap();
    assert_eq!(decode::<VelocityCommand>(&payload, Some(&wire.attachment)).unwrap_err().label(), "invalid");
}

/// One sample of every other message kind, encoded. With the two above, every kind that
/// travels has its layout pinned: a change without a wire-version bump fails here.
fn golden_samples() -> Vec<(&'static str, String)> {
    fn enc<M: Message>(m: &M) -> (&'static str, String) {
        (M::KIND, hex(&encode(m, &meta::<M>()).unwrap().payload))
    }
    let image = Image { encoding: ImageEncoding::Rgb8, width: 1, height: 1, data: vec![1, 2, 3] };
    let pose = Pose2D::new(1.0, -2.0, 0.25);
    vec![
        enc(&RobotControl::EStop { reason: "r".into() }),
        enc(&NavGoal { goal: pose, tolerance_m: 0.5 }),
        enc(&CameraFrame {
            image: image.clone(),
            depth: None,
            intrinsics: CameraIntrinsics { fx: 1.0, fy: 2.0, cx: 0.5, cy: 0.5 },
            pose,
            stamp_ns: 9,
            sim_truth: None,
        }),
        enc(&LaserScan {
            pose,
            angle_min: -1.0,
            angle_increment: 0.5,
            range_max: 4.0,
            ranges: vec![1.5, 2.5],
            stamp_ns: 3,
        }),
        enc(&PerceptionRequest::Caption {
            inputs: vec![PerceptionInput { image: image.clone(), sim_truth: None }],
            person: Some(BoundingBox { x1: 0.0, y1: 0.0, x2: 1.0, y2: 1.0 }),
            area: Some("kitchen".into()),
        }),
        enc(&PerceptionReply::Caption(vec![Ok("a person".into())])),
        enc(&MissionCommand::Cancel { mission_id: "m".into() }),
        enc(&MissionReply::Accepted { mission_id: "m".into() }),
        enc(&ApproachCommand::Cancel { mission_id: "m".into() }),
        enc(&ApproachReply::Ok),
        enc(&ApproachReply::Arrived(ApproachResult {
            mission_id: "m".into(),
            final_distance_m: 0.5,
            side: ApproachSide::Side,
            path_length_m: 2.0,
            duration_s: 4.0,
            replans: 1,
            reward: "r".into(),
        })),
        enc(&MissionStatus {
            mission_id: "m".into(),
            phase: MissionPhase::LocalSearch { area: "kitchen".into() },
            prior_source: None,
            prior: Vec::new(),
            path_length_m: 2.5,
            false_detections: 1,
            waypoints: vec![pose],
            plan: Vec::new(),
            stamp_ns: 4,
        }),
        enc(&MissionEvent {
            mission_id: "m".into(),
            severity: Severity::Warning,
            kind: EventKind::ApproachFailed,
            message: "text".into(),
            pose: Some(pose),
            person: None,
            stamp_ns: 5,
        }),
        enc(&OperatorQuestion {
            question_id: "q".into(),
            mission_id: "m".into(),
            appearance: "a red coat".into(),
            crop: image,
            score: 0.75,
            evidence: Vec::new(),
            candidate_pose: None,
        }),
        enc(&OperatorAnswer { question_id: "q".into(), is_target: true, operator: "ada".into() }),
        enc(&ServiceHealth {
            service: "robot".into(),
            instance: "i".into(),
            state: HealthState::Degraded,
            detail: "d".into(),
            rejected_messages: 6,
            stamp_ns: 7,
        }),
    ]
}

#[test]
fn golden_bytes_of_every_other_message() {
    assert_eq!(WIRE_VERSION, 5, "a wire-version bump: update the golden bytes below with it");
    let got = golden_samples();
    let table: Vec<String> = got.iter().map(|(k, h)| format!("    (\"{k}\", \"{h}\"),")).collect();
    assert_eq!(got.len(), GOLDEN_OTHERS.len(), "the table, as encoded now:\n{}", table.join("\n"));
    for ((kind, hex), (want_kind, want)) in got.iter().zip(GOLDEN_OTHERS) {
        assert_eq!((*kind, hex.as_str()), (*want_kind, *want), "the table, as encoded now:\n{}", table.join("\n"));
    }
}

const GOLDEN_OTHERS: &[(&str, &str)] = &[
    ("RobotControl", "000172"),
    ("NavGoal", "000000000000f03f00000000000000c0000000000000d03f000000000000e03f"),
    ("CameraFrame", "0001010301020300000000000000f03f0000000000000040000000000000e03f000000000000e03f000000000000f03f00000000000000c0000000000000d03f0900"),
    ("LaserScan", "000000000000f03f00000000000000c0000000000000d03f000000000000f0bf000000000000e03f0000000000001040020000c03f0000204003"),
    ("PerceptionRequest", "020100010103010203000100000000000000000000803f0000803f01076b69746368656e"),
    ("PerceptionReply", "020100086120706572736f6e"),
    ("MissionCommand", "01016d"),
    ("MissionReply", "00016d"),
    ("ApproachCommand", "02016d"),
    ("ApproachReply", "03"),
    ("ApproachReply", "00016d000000000000e03f0100000000000000400000000000001040010172"),
    ("MissionStatus", "016d03076b69746368656e000000000000000004400101000000000000f03f00000000000000c0000000000000d03f0004"),
    ("MissionEvent", "016d0124047465787401000000000000f03f00000000000000c0000000000000d03f0005"),
    ("OperatorQuestion", "0171016d0a612072656420636f6174000101030102030000403f0000"),
    ("OperatorAnswer", "01710103616461"),
    ("ServiceHealth", "05726f626f7401690201640607"),
];

#[test]
fn event_kinds_keep_their_names_in_json_and_on_the_wire() {
    for (i, kind) in EventKind::ALL.into_iter().enumerate() {
        // JSON (the console, logs) writes the name; the name reads back.
        assert_eq!(serde_json::to_string(&kind).unwrap(), format!("\"{}\"", kind.name()));
        assert_eq!(EventKind::from_name(kind.name()), Some(kind));
        assert_eq!(kind.to_string(), kind.name());
        assert_eq!(format!("{kind:<30}|").len(), 31, "{kind}: a width pads the name");
        // The wire carries the variant index: ALL is in declaration order.
        let event = MissionEvent {
            mission_id: "m".into(),
            severity: Severity::Info,
            kind,
            message: String::new(),
            pose: None,
            person: None,
            stamp_ns: 1,
        };
        let wire = encode(&event, &meta::<MissionEvent>()).unwrap();
        assert_eq!(wire.payload[3], u8::try_from(i).unwrap(), "{kind}");
        assert_eq!(decode::<MissionEvent>(&wire.payload, Some(&wire.attachment)).unwrap().0.kind, kind);
    }
    assert_eq!(EventKind::from_name("no_such_kind"), None);
    for side in [ApproachSide::Front, ApproachSide::Side, ApproachSide::Back] {
        assert_eq!(serde_json::to_string(&side).unwrap(), format!("\"{side}\""));
    }
}
