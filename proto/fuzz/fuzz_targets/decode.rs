//! Feeds arbitrary bytes to `decode` for every message kind. The first byte picks where the
//! input splits into attachment and payload; every payload is also tried behind a *valid*
//! attachment of each kind, so the fuzzer reaches the payload decoders and validators.
//! Run: `cd proto/fuzz && cargo fuzz run decode` (on a stable toolchain prefix
//! `RUSTC_BOOTSTRAP=1`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use socrates_proto::*;

fn all_kinds(payload: &[u8], attachment: Option<&[u8]>) {
    let _ = decode::<VelocityCommand>(payload, attachment);
    let _ = decode::<RobotControl>(payload, attachment);
    let _ = decode::<RobotState>(payload, attachment);
    let _ = decode::<NavGoal>(payload, attachment);
    let _ = decode::<CameraFrame>(payload, attachment);
    let _ = decode::<LaserScan>(payload, attachment);
    let _ = decode::<PerceptionRequest>(payload, attachment);
    let _ = decode::<PerceptionReply>(payload, attachment);
    let _ = decode::<MissionCommand>(payload, attachment);
    let _ = decode::<MissionReply>(payload, attachment);
    let _ = decode::<MissionStatus>(payload, attachment);
    let _ = decode::<MissionEvent>(payload, attachment);
    let _ = decode::<OperatorQuestion>(payload, attachment);
    let _ = decode::<OperatorAnswer>(payload, attachment);
    let _ = decode::<ServiceHealth>(payload, attachment);
}

/// A valid attachment claiming `kind`, made with the public encoder.
fn attachment_for(kind: &str) -> Vec<u8> {
    let meta = Meta {
        wire_version: WIRE_VERSION,
        kind: kind.to_owned(),
        seq: 0,
        source_time_ns: 0,
        source_id: "fuzz/1".into(),
        traceparent: None,
    };
    let carrier = OperatorAnswer { question_id: "q".into(), is_target: false, operator: "fuzz".into() };
    encode(&carrier, &meta).map(|e| e.attachment).unwrap_or_default()
}

const KINDS: [&str; 15] = [
    VelocityCommand::KIND,
    RobotControl::KIND,
    RobotState::KIND,
    NavGoal::KIND,
    CameraFrame::KIND,
    LaserScan::KIND,
    PerceptionRequest::KIND,
    PerceptionReply::KIND,
    MissionCommand::KIND,
    MissionReply::KIND,
    MissionStatus::KIND,
    MissionEvent::KIND,
    OperatorQuestion::KIND,
    OperatorAnswer::KIND,
    ServiceHealth::KIND,
];

fuzz_target!(|data: &[u8]| {
    let Some((&split, rest)) = data.split_first() else { return };
    let (attachment, payload) = rest.split_at((split as usize).min(rest.len()));
    all_kinds(payload, Some(attachment));
    all_kinds(rest, None);
    for kind in KINDS {
        all_kinds(rest, Some(&attachment_for(kind)));
    }
});
