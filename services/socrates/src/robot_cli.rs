//! The robot and the network: `socrates robot`, `router`, `alive`, `goto`, `estop`, `reset`.

use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use socrates_map::AnnotatedMap;
use socrates_nav::Navigator;
use socrates_proto::{RobotControl, RobotState, Service};
use socrates_runtime::{CommonArgs, Node};
use socrates_sim::SimRobot;

use crate::cli::{
    keys, resolve_map, robot_config, sim_config, AliveArgs, BackendKind, EstopArgs, FakeSpotArgs, GotoArgs, ResetArgs,
    RobotArgs, RouterArgs,
};

/// `socrates robot`: the robot service alone, on the simulator or a Spot.
pub async fn robot(args: RobotArgs) -> Result<()> {
    let keys = keys(&args.net)?;
    match args.spot.backend {
        BackendKind::Sim => {
            let backend = SimRobot::new(&sim_config(&args.sim)?)?;
            let session = args.net.open_session().await?;
            let shutdown = socrates_runtime::shutdown_signal();
            socrates_robot::run(session, keys, backend, robot_config(&args.sim), shutdown).await?;
            Ok(())
        }
        BackendKind::Spot => spot::robot(args, keys).await,
    }
}

/// `socrates fake-spot`.
pub async fn fake_spot(args: FakeSpotArgs) -> Result<()> {
    spot::fake(args).await
}

#[cfg(feature = "spot")]
mod spot {
    use anyhow::{Context, Result};
    use socrates_proto::Keys;
    use socrates_spot::driver::SpotDriver;
    use socrates_spot::{Credentials, SpotConfig};

    use crate::cli::{resolve_map, robot_config, sim_config, FakeSpotArgs, RobotArgs};

    pub async fn robot(args: RobotArgs, keys: Keys) -> Result<()> {
        let spot = &args.spot;
        let hostname = spot.hostname.clone().context("--hostname is required with --backend spot")?;
        let ca = spot.spot_ca.as_deref().context("--spot-ca is required with --backend spot")?;
        let mut config =
            SpotConfig::new(hostname, SpotConfig::read_ca(ca)?, Credentials::load(spot.spot_credentials.as_deref())?);
        config.port = spot.spot_port;
        config.estop_timeout = std::time::Duration::from_secs_f64(spot.spot_estop_timeout_s.max(0.0));
        config.image_hz = args.sim.camera_hz;
        config.validate()?;
        // The map gives the start pose (the robot's odometry is anchored there).
        let map = socrates_map::AnnotatedMap::load(resolve_map(&args.sim.map)?)?;
        let start = args.sim.start.unwrap_or_else(|| map.default_start());
        let backend = socrates_robot::spot::SpotBackend::new(SpotDriver::start(config)?, start);
        let closed = backend.closed();
        let session = args.net.open_session().await?;
        let shutdown = socrates_runtime::shutdown_signal();
        // No planar laser on a Spot: its scans are made from the hand camera's depth.
        let result = socrates_robot::run(session, keys, backend, robot_config(&args.sim), shutdown).await;
        // The backend is gone: the session sits, returns the lease and removes its E-stop
        // endpoint before the process exits.
        if tokio::time::timeout(std::time::Duration::from_secs(10), closed.wait()).await.is_err() {
            tracing::warn!("the Spot session did not close within 10 s");
        }
        result?;
        Ok(())
    }

    pub async fn fake(args: FakeSpotArgs) -> Result<()> {
        let config = socrates_spot::fake::FakeSpotConfig::default();
        let (fake, _world) =
            socrates_sim::spot::start_sim_spot(&sim_config(&args.sim)?, args.listen, config.clone()).await?;
        std::fs::write(&args.ca_out, fake.ca_pem()).with_context(|| format!("writing {}", args.ca_out.display()))?;
        write_private(&args.credentials_out, &format!("username={}\npassword={}\n", config.username, config.password))?;
        println!(
            "fake Spot on {} (CA {}, credentials {}): socrates robot --backend spot --hostname {} --spot-port {} --spot-ca {} --spot-credentials {}",
            fake.addr(),
            args.ca_out.display(),
            args.credentials_out.display(),
            fake.addr().ip(),
            fake.addr().port(),
            args.ca_out.display(),
            args.credentials_out.display()
        );
        socrates_runtime::shutdown_signal().cancelled().await;
        fake.stop().await;
        Ok(())
    }

    fn write_private(path: &std::path::Path, text: &str) -> Result<()> {
        use std::io::Write;
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create(true).truncate(true);
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
        let mut file = options.open(path).with_context(|| format!("writing {}", path.display()))?;
        file.write_all(text.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
        Ok(())
    }
}

#[cfg(not(feature = "spot"))]
mod spot {
    use anyhow::{bail, Result};
    use socrates_proto::Keys;

    use crate::cli::{FakeSpotArgs, RobotArgs};

    const MISSING: &str = "this socrates was built without Spot support: build it with `--features spot` \
        (which needs Python with the bosdyn-api wheel; docs/robot.md, \"Running on a Spot\")";

    pub async fn robot(_: RobotArgs, _: Keys) -> Result<()> {
        bail!(MISSING)
    }

    pub async fn fake(_: FakeSpotArgs) -> Result<()> {
        bail!(MISSING)
    }
}

/// `socrates router`.
pub async fn router(args: RouterArgs) -> Result<()> {
    let mut common = args.net;
    common.mode = Some(socrates_runtime::Mode::Router);
    // A configuration file says where to listen (the secured one: TLS only).
    if common.listen.is_empty() && common.config.is_none() {
        common.listen = vec!["tcp/0.0.0.0:7447".into()];
    }
    let session = common.open_session().await?;
    tracing::info!(zid = %session.zid(), listen = ?common.listen, "router up");
    socrates_runtime::shutdown_signal().cancelled().await;
    session.close().await.map_err(|e| anyhow::anyhow!("closing the router: {e}"))?;
    Ok(())
}

/// `socrates alive`: for container health checks.
pub async fn alive(args: AliveArgs) -> Result<()> {
    let keys = keys(&args.net)?;
    let mut common = args.net;
    let timeout_s = args.timeout_s;
    // Never wait longer than the check may take.
    common.cfg.push(format!("connect/timeout_ms:{}", timeout_s * 1000));
    common.cfg.push("connect/exit_on_failure:true".into());
    let session = tokio::time::timeout(Duration::from_secs(timeout_s), common.open_session())
        .await
        .map_err(|_| socrates_runtime::RuntimeError::Timeout("reaching the Zenoh network".into()))??;
    if args.any {
        return Ok(());
    }
    let name = args.service.unwrap_or_default();
    let service =
        Service::ALL.into_iter().find(|s| s.name() == name).with_context(|| format!("unknown service {name:?}"))?;
    let node = Node::new(session, keys, Service::Cli);
    if node.is_alive(service, Duration::from_secs(timeout_s)).await {
        Ok(())
    } else {
        bail!("{service} is not alive")
    }
}

/// `socrates goto X Y`: drive a running robot to a point of its map.
pub async fn goto(args: GotoArgs) -> Result<()> {
    let keys = keys(&args.net)?;
    let (x, y) = (args.x, args.y);
    let map = Arc::new(AnnotatedMap::load(resolve_map(&args.map)?)?);
    let session = args.net.open_session().await?;
    let node = Node::new(session, keys.clone(), Service::Cli);
    node.wait_for(Service::Robot, Duration::from_secs(10)).await.context("robot service")?;
    let mut nav = Navigator::new(&node, &keys, map).await?;
    let shutdown = socrates_runtime::shutdown_signal();
    // One span for the drive: the robot's spans for these commands follow it.
    let span = tracing::info_span!("goto", x, y);
    let outcome = tracing::Instrument::instrument(
        nav.go_to((x, y), Duration::from_secs(args.timeout_s), &shutdown, |_| {}),
        span,
    )
    .await?;
    println!(
        "arrived at ({:.2}, {:.2}) after {:.1} m planned",
        outcome.final_pose.x, outcome.final_pose.y, outcome.planned_m
    );
    Ok(())
}

/// `socrates estop`.
pub async fn estop(args: EstopArgs) -> Result<()> {
    send_control(&args.net, RobotControl::EStop { reason: args.reason }).await
}

/// `socrates reset`.
pub async fn reset(args: ResetArgs) -> Result<()> {
    send_control(&args.net, RobotControl::Reset).await
}

async fn send_control(common: &CommonArgs, control: RobotControl) -> Result<()> {
    let keys = keys(common)?;
    let session = common.open_session().await?;
    let node = Node::new(session, keys.clone(), Service::Cli);
    node.wait_for(Service::Robot, Duration::from_secs(10)).await.context("robot service")?;
    let publisher = node.publisher::<RobotControl>(keys.cmd_control()).await?;
    let mut state = node.latest::<RobotState>(keys.robot_state()).await?;
    // Repeat until the robot's state shows the change (a single sample can be lost in a
    // reconnect), for at most two seconds.
    let want_stopped = matches!(control, RobotControl::EStop { .. });
    let deadline = tokio::time::Instant::now() + Duration::from_secs(2);
    while tokio::time::Instant::now() < deadline {
        publisher.put(&control).await?;
        if let Ok(Some(s)) = tokio::time::timeout(Duration::from_millis(200), state.next()).await {
            if s.msg.estopped == want_stopped {
                println!("robot {}", if want_stopped { "E-stopped" } else { "reset" });
                return Ok(());
            }
        }
    }
    bail!("the robot did not confirm within 2 s")
}
