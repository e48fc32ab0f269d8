//! From search to approach: look at the confirmed person once more (where they stand, where
//! they face, whether they look at the robot, a caption) and ask the approach service to walk
//! up to them.

use socrates_map::AnnotatedMap;
use socrates_proto::{ApproachReply, ApproachRequest, ApproachResult, Pose2D};

use crate::mission::{Failure, Found};
use crate::platform::{locate, Platform, PlatformError, ZenohPlatform};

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
    let request = ApproachRequest {
        mission_id: req.mission_id.clone(),
        map: req.map.clone(),
        person,
        gaze: gaze.as_ref().is_some_and(|g| g.looking_at_robot),
        captions: caption,
        method: req.approach,
    };
    tracing::info!(?person, gaze = request.gaze, "handing off to the approach");
    match platform.approach(request, timeout).await.map_err(failure)? {
        ApproachReply::Arrived(r) => Ok(r),
        ApproachReply::Failed { reason } | ApproachReply::Rejected { reason } => Err(Failure::Approach(reason)),
        ApproachReply::Ok => Err(Failure::Approach("unexpected reply to start".into())),
    }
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
