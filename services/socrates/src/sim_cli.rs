//! `socrates sim …`: the simulator's camera, and the real models against its oracle.

use anyhow::{Context, Result};
use socrates_robot::RobotBackend;
use socrates_sim::SimRobot;

use crate::cli::{sim_config, SimDetectionRangeArgs, SimSnapshotArgs};

/// `socrates sim detection-range`.
pub fn detection_range(args: SimDetectionRangeArgs) -> Result<()> {
    let cfg = sim_config(&args.sim)?;
    anyhow::ensure!(cfg.sprites.is_some(), "--sprites is needed: the detector does not see painted figures");
    crate::perceive::detection_range(cfg, args.models.as_deref())
}

/// `socrates sim snapshot`: one camera frame to a PNG, and who is in view.
pub fn snapshot(args: SimSnapshotArgs) -> Result<()> {
    let (pose, out) = (args.pose, &args.out);
    let mut cfg = sim_config(&args.sim)?;
    cfg.start = Some(pose);
    let robot = SimRobot::new(&cfg)?;
    let frame = robot.sensors().camera(pose, socrates_proto::now_ns()).context("no camera")?;
    let img = image::RgbImage::from_raw(frame.image.width, frame.image.height, frame.image.data)
        .context("frame is not raw RGB")?;
    img.save(out).with_context(|| format!("writing {}", out.display()))?;
    for p in frame.sim_truth.unwrap_or_default() {
        println!(
            "{:>10}  {:.1} m  bearing {:+.0}°  visible {:.0}%  box ({:.0},{:.0})-({:.0},{:.0})",
            p.person_id,
            p.distance_m,
            p.bearing_rad.to_degrees(),
            p.visible_fraction * 100.0,
            p.bbox.x1,
            p.bbox.y1,
            p.bbox.x2,
            p.bbox.y2
        );
    }
    println!("frame -> {}", out.display());
    Ok(())
}
