//! From search to approach: look at the confirmed person once more (where they stand, where
//! they face, whether they look at the robot, a caption) and ask the approach service to walk
//! up to them.

use socrates_map::AnnotatedMap;
use socrates_proto::{ApproachReply, ApproachRequest, ApproachResult, EventKind, MissionEvent, Pose2D, Severity};

use crate::mission::{Failure, Found};
use crate::platform::{locate, Follow, Platform, PlatformError, ZenohPlatform};

/// The person's pose from where they stand, where the robot is and the head yaw perception
/// measured (0 = facing the camera). With no face visible they face away from the robot.
pub fn person_pose(person: (f64, f64), robot: Pose2D, yaw_deg: Option<f32>) -> Pose2D {
    let to_robot = (robot.y - person.1).atan2(robot.x - person.0);
    let facing = match yaw_deg {
        Some(yaw) => to_robot + f64::from(yaw).to_radians(),
        None => to_robot + std::f64::consts::PI,
    };
    let facing = (facing + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    Pose2D::new(person.0, person.1, facing)
}

fn failure(e: PlatformError) -> Failure {
    match e {
        PlatformError::Cancelled => Failure::Cancelled,
        other => Failure::Approach(other.to_string()),
    }
}

/// Runs the hand-off and the approach.
pub async fn approach(
    platform: &mut ZenohPlatform,
    map: &AnnotatedMap,
    req: &socrates_proto::MissionRequest,
    found: &Found,
    timeout: std::time::Duration,
) -> Result<ApproachResult, Failure> {
    let robot = platform.state().await.map_err(failure)?.pose;
    let frame = platform.capture().await.map_err(failure)?;
    // The detection standing closest to the confirmed position, in case anyone moved.
    let detections = platform.detect(&frame).await.map_err(failure)?;
    let (bbox, position) = detections
        .iter()
        .filter_map(|d| locate(&frame, &d.bbox).map(|p| (d.bbox, p)))
        .map(|(b, p)| (b, p, (p.0 - found.person.0).hypot(p.1 - found.person.1)))
        .filter(|c| c.2 < 1.5)
        .min_by(|a, b| a.2.total_cmp(&b.2))
        .map(|(b, p, _)| (b, p))
        .unwrap_or((found.bbox, found.person));
    let gaze = platform.gaze(&frame, bbox).await.map_err(failure)?;
    let area = map.area_at(position.0, position.1).map(|a| a.label.clone());
    let caption = match platform.caption(&frame, bbox, area).await {
        Ok(c) => vec![c],
        Err(PlatformError::Cancelled) => return Err(Failure::Cancelled),
        Err(e) => {
            tracing::warn!("no caption for the approach: {e}");
            Vec::new()
        }
    };
    let person = person_pose(position, robot, gaze.as_ref().map(|g| g.yaw_deg));
    let mut request = ApproachRequest {
        mission_id: req.mission_id.clone(),
        map: req.map.clone(),
        person,
        gaze: gaze.as_ref().is_some_and(|g| g.looking_at_robot),
        captions: caption,
        method: req.approach,
    };
    let mut follow = Follow::new(person);
    let mut round = 1;
    loop {
        tracing::info!(?request.person, gaze = request.gaze, round, "handing off to the approach");
        let arrived = match platform.approach(request.clone(), timeout, &mut follow).await.map_err(failure)? {
            ApproachReply::Arrived(r) => r,
            ApproachReply::Failed { reason } | ApproachReply::Rejected { reason } => {
                return Err(Failure::Approach(reason))
            }
            ApproachReply::Ok => return Err(Failure::Approach("unexpected reply to start".into())),
        };
        if round == FOLLOW_ROUNDS {
            return Ok(arrived);
        }
        // A person who walked on while the robot closed in (out of the camera's view on the
        // way round to their side) is not reached: look where they should be by now, and walk
        // up to them again if they are out of reach.
        let Some(person) = still_walking(platform, &mut follow).await? else { return Ok(arrived) };
        tracing::info!(?person, "the person walked on: approaching again");
        platform
            .event(MissionEvent {
                mission_id: req.mission_id.clone(),
                severity: Severity::Info,
                kind: EventKind::ApproachReplan,
                message: format!("the person moved on to ({:.1}, {:.1}): approaching again", person.x, person.y),
                pose: None,
                person: Some(Pose2D::new(person.x, person.y, 0.0)),
                stamp_ns: socrates_proto::now_ns(),
            })
            .await;
        request.person = person;
        round += 1;
    }
}

/// Approaches in a row at most: a person who keeps walking is followed this many times.
pub const FOLLOW_ROUNDS: u32 = 4;
/// Headings of the look all round after an arrival when the person is not where expected.
pub const LOOK_ROUND_STEPS: u32 = 6;
/// After an arrival, a person farther than this from the robot has walked on.
pub const OUT_OF_REACH_M: f64 = 1.0;

/// Where the person went if they are now out of reach: turn to where they should be, look,
/// and take the nearest sighting a walker could have reached. Not seen there: the approach's
/// arrival stands.
async fn still_walking(platform: &mut ZenohPlatform, follow: &mut Follow) -> Result<Option<Pose2D>, Failure> {
    let looked = socrates_proto::now_ns();
    // Where they should be by now, then where they were last seen; two frames each (a look
    // can miss: a frame too slow, perception busy).
    let places = [follow.predicted(looked), follow.last_seen()];
    'search: for (x, y) in places {
        let robot = platform.state().await.map_err(failure)?.pose;
        if (x - robot.x).hypot(y - robot.y) > 0.3 {
            platform.turn_to((y - robot.y).atan2(x - robot.x)).await.map_err(failure)?;
        }
        for _ in 0..2 {
            platform.look_for(follow).await;
            if follow.seen_ns() >= looked {
                break 'search;
            }
        }
    }
    // Not there: look all round (they may have walked past the edge of the view).
    if follow.seen_ns() < looked {
        let robot = platform.state().await.map_err(failure)?.pose;
        for k in 1..=LOOK_ROUND_STEPS {
            let heading = robot.theta + std::f64::consts::TAU * f64::from(k) / f64::from(LOOK_ROUND_STEPS);
            platform.turn_to(heading).await.map_err(failure)?;
            platform.look_for(follow).await;
            if follow.seen_ns() >= looked {
                break;
            }
        }
    }
    if follow.seen_ns() < looked {
        tracing::info!("the person was not seen again after the approach: its arrival stands");
        return Ok(None);
    }
    let at = follow.last_seen();
    let robot = platform.state().await.map_err(failure)?.pose;
    if (at.0 - robot.x).hypot(at.1 - robot.y) <= OUT_OF_REACH_M {
        return Ok(None);
    }
    // Facing the way they were last seen to walk.
    Ok(Some(Pose2D::new(at.0, at.1, follow.told().theta)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_person_faces_the_robot_turned_by_the_head_yaw() {
        let p = person_pose((0.0, 0.0), Pose2D::new(3.0, 0.0, 3.1), Some(0.0));
        assert!(p.theta.abs() < 1e-12);
        let p = person_pose((0.0, 0.0), Pose2D::new(3.0, 0.0, 3.1), Some(90.0));
        assert!((p.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        let p = person_pose((0.0, 0.0), Pose2D::new(3.0, 0.0, 3.1), None);
        assert!((p.theta.abs() - std::f64::consts::PI).abs() < 1e-9, "no face: facing away");
    }
}
