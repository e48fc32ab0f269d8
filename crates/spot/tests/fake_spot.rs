//! The Spot session against the strict fake: each failure a Spot driver meets in the field.
#![cfg(feature = "spot")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::time::{Duration, Instant};

use socrates_spot::client::{CommandOutcome, SpotClient, SpotError};
use socrates_spot::driver::{SpotDriver, SpotHealth};
use socrates_spot::fake::{FakeSpot, FakeSpotConfig, OpenFloor};
use socrates_spot::time::RobotClock;
use socrates_spot::{Credentials, SpotConfig};

async fn fake(config: FakeSpotConfig) -> FakeSpot {
    FakeSpot::start("127.0.0.1:0".parse().unwrap(), config, Box::new(OpenFloor::default()), None).await.unwrap()
}

fn settings(fake: &FakeSpot, password: &str) -> SpotConfig {
    let mut c = SpotConfig::new(
        "127.0.0.1",
        fake.ca_pem().to_vec(),
        Credentials { username: "operator".into(), password: password.into() },
    );
    c.port = fake.addr().port();
    c.client_name = "socrates-test".into();
    c.rpc_timeout = Duration::from_millis(400);
    c.image_hz = 0.0;
    c
}

async fn until(what: &str, within: Duration, mut ok: impl FnMut() -> bool) {
    let deadline = Instant::now() + within;
    while !ok() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Asks for `v` every 50 ms for `d`.
async fn drive(driver: &SpotDriver, v: (f64, f64, f64), d: Duration) {
    let end = Instant::now() + d;
    while Instant::now() < end {
        driver.command(v);
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn powered(fake: &FakeSpot, config: SpotConfig) -> SpotDriver {
    let driver = SpotDriver::start(config).unwrap();
    until("observing", Duration::from_secs(5), || driver.health() == SpotHealth::Observing).await;
    assert_eq!(fake.status().lease_owner, None, "an idle session must not hold the lease");
    drive(&driver, (0.6, 0.0, 0.0), Duration::from_millis(100)).await;
    let start = Instant::now();
    while driver.health() != SpotHealth::Powered {
        driver.command((0.6, 0.0, 0.0));
        assert!(start.elapsed() < Duration::from_secs(5), "never powered: {}", driver.health());
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    driver
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_observes_then_leases_powers_stands_and_drives_in_robot_time() {
    let fake = fake(FakeSpotConfig::default()).await;
    let driver = powered(&fake, settings(&fake, "fake-spot-password")).await;
    let s = fake.status();
    assert!(s.motors_on && s.standing);
    assert_eq!(s.lease_owner.as_deref(), Some("socrates-test"));
    let x0 = fake.status().pose.0;
    drive(&driver, (0.6, 0.0, 0.0), Duration::from_secs(1)).await;
    let moved = fake.status().pose.0 - x0;
    assert!((0.35..0.9).contains(&moved), "0.6 m/s for 1 s moved {moved:.2} m");
    // The clock estimate is the robot's skew, within the loopback's round trip.
    let skew = driver.clock().unwrap().skew_ns;
    assert!((skew - FakeSpotConfig::default().clock_skew_ns).abs() < 20_000_000, "skew {skew}");
    // Commands stop: the robot stops with them (the deadman in front, end_time behind).
    tokio::time::sleep(Duration::from_millis(600)).await;
    let v = fake.status().velocity;
    assert!(v.0.abs() < 0.05, "still moving at {v:?}");
    let s = fake.status();
    assert_eq!((s.expired_commands, s.no_timesync_commands, s.take_lease_calls), (0, 0, 0), "{s:?}");
    assert!(s.velocity_commands >= 10, "{s:?}");
    driver.shutdown().await;
    // Leaving: sat down, lease returned, E-stop endpoint removed (no cut after its timeout).
    let s = fake.status();
    assert!(!s.standing && s.lease_owner.is_none(), "{s:?}");
    tokio::time::sleep(Duration::from_secs(6)).await;
    assert!(!fake.status().estopped, "an endpoint left behind cut power after the session ended");
    fake.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_end_time_in_local_time_is_refused_as_expired_and_robot_time_is_accepted() {
    let fake = fake(FakeSpotConfig { clock_skew_ns: 3_000_000_000, ..Default::default() }).await;
    let client = SpotClient::new(Arc::new(settings(&fake, "fake-spot-password"))).unwrap();
    client.authenticate().await.unwrap();
    client.check_directory().await.unwrap();
    let clock = client.time_sync(3).await.unwrap();
    assert!((clock.skew_ns - 3_000_000_000).abs() < 20_000_000, "skew {}", clock.skew_ns);
    let lease = client.acquire_lease().await.unwrap();
    let endpoint = client.register_estop(Duration::from_secs(5)).await.unwrap();
    client.estop_check_in(&endpoint, None, socrates_spot::api::EstopStopLevel::EstopLevelNone).await.unwrap();
    client.power(&lease, true, Duration::from_secs(3)).await.unwrap();
    assert_eq!(client.stand(&lease).await.unwrap(), CommandOutcome::Accepted);
    // end_time = local now + 0.5 s is 2.5 s in the robot's past.
    let local = RobotClock { skew_ns: 0, ..clock.clone() };
    let out = client.velocity(&lease, &local, (0.5, 0.0, 0.0), Duration::from_millis(500)).await.unwrap();
    assert_eq!(out, CommandOutcome::Expired);
    assert_eq!(
        client.velocity(&lease, &clock, (0.5, 0.0, 0.0), Duration::from_millis(500)).await.unwrap(),
        CommandOutcome::Accepted
    );
    // Without the clock identifier the robot does not know which clock the time is in.
    let anonymous = RobotClock { clock_identifier: String::new(), ..clock.clone() };
    assert_eq!(
        client.velocity(&lease, &anonymous, (0.5, 0.0, 0.0), Duration::from_millis(500)).await.unwrap(),
        CommandOutcome::NoTimeSync
    );
    assert_eq!(fake.status().expired_commands, 1);
    // An E-stop check-in that does not answer the challenge is refused.
    let err = client
        .estop_check_in(&endpoint, Some(12345), socrates_spot::api::EstopStopLevel::EstopLevelNone)
        .await
        .unwrap_err();
    assert!(matches!(err, SpotError::Estop(_)), "{err}");
    fake.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tablet_that_takes_the_lease_stops_the_robot_and_socrates_does_not_take_it_back() {
    let fake = fake(FakeSpotConfig::default()).await;
    let driver = powered(&fake, settings(&fake, "fake-spot-password")).await;
    drive(&driver, (0.8, 0.0, 0.0), Duration::from_millis(500)).await;
    assert!(fake.status().velocity.0 > 0.5);
    fake.tablet_takes_lease();
    let taken = Instant::now();
    let lost = SpotHealth::LeaseLost { owner: "tablet".into() };
    while driver.health() != lost || fake.status().velocity.0.abs() > 0.01 {
        driver.command((0.8, 0.0, 0.0));
        assert!(
            taken.elapsed() < Duration::from_millis(500),
            "after 0.5 s: {} at {:?}",
            driver.health(),
            fake.status().velocity
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    // Still asking to move for 3 s more: the lease stays the tablet's.
    drive(&driver, (0.8, 0.0, 0.0), Duration::from_secs(3)).await;
    let s = fake.status();
    assert_eq!(s.lease_owner.as_deref(), Some("tablet"));
    assert_eq!(s.take_lease_calls, 0);
    assert_eq!(driver.health(), lost);
    fake.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn missed_estop_check_ins_cut_power_and_the_session_reports_it() {
    let fake = fake(FakeSpotConfig::default()).await;
    let mut config = settings(&fake, "fake-spot-password");
    config.estop_timeout = Duration::from_millis(900);
    let driver = powered(&fake, config).await;
    // The link drops for longer than the E-stop timeout: the robot cuts its motors.
    fake.black_hole(Duration::from_millis(1800));
    until("the cut", Duration::from_secs(8), || fake.status().estopped).await;
    assert!(!fake.status().motors_on);
    until("E-stopped health", Duration::from_secs(8), || driver.health() == SpotHealth::Estopped).await;
    // The link is back and the endpoint checks in again, but motion asked for now does not
    // power the robot on by itself: the E-stop stays latched until someone resets it.
    drive(&driver, (0.6, 0.0, 0.0), Duration::from_secs(2)).await;
    assert!(!fake.status().motors_on);
    assert_eq!(driver.health(), SpotHealth::Estopped);
    driver.reset();
    let reset = Instant::now();
    while !(driver.health() == SpotHealth::Powered && fake.status().velocity.0 > 0.3) {
        driver.command((0.6, 0.0, 0.0));
        assert!(reset.elapsed() < Duration::from_secs(4), "after the reset: {} {:?}", driver.health(), fake.status());
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    fake.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_three_second_black_hole_stops_the_robot_and_the_session_recovers() {
    let fake = fake(FakeSpotConfig::default()).await;
    let driver = powered(&fake, settings(&fake, "fake-spot-password")).await;
    drive(&driver, (0.6, 0.0, 0.0), Duration::from_millis(500)).await;
    fake.black_hole(Duration::from_secs(3));
    let dropped = Instant::now();
    let mut stopped_after = None;
    let mut link_lost = false;
    while dropped.elapsed() < Duration::from_millis(2900) {
        driver.command((0.6, 0.0, 0.0));
        if stopped_after.is_none() && fake.status().velocity.0.abs() < 0.01 {
            stopped_after = Some(dropped.elapsed());
        }
        link_lost |= matches!(driver.health(), SpotHealth::LinkLost(_));
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let stopped_after = stopped_after.expect("the robot kept moving through the black hole");
    assert!(stopped_after < Duration::from_millis(800), "stopped after {stopped_after:?}");
    assert!(link_lost, "the session never reported the link lost");
    // The link is back: the same lease and endpoint drive again.
    let back = Instant::now();
    while !(driver.health() == SpotHealth::Powered && fake.status().velocity.0 > 0.3) {
        driver.command((0.6, 0.0, 0.0));
        assert!(
            back.elapsed() < Duration::from_secs(4),
            "not recovered: {} {:?}",
            driver.health(),
            fake.status().velocity
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(!fake.status().estopped);
    assert_eq!(fake.status().lease_owner.as_deref(), Some("socrates-test"));
    fake.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_expired_token_is_reminted_without_dropping_the_drive() {
    let fake = fake(FakeSpotConfig::default()).await;
    let driver = powered(&fake, settings(&fake, "fake-spot-password")).await;
    let minted = fake.status().tokens_minted;
    fake.expire_tokens();
    let x0 = fake.status().pose.0;
    drive(&driver, (0.6, 0.0, 0.0), Duration::from_secs(1)).await;
    let s = fake.status();
    assert!(s.unauthenticated >= 1, "the fake never refused the old token: {s:?}");
    assert!(s.tokens_minted > minted, "no new token: {s:?}");
    assert!(s.pose.0 - x0 > 0.3, "the drive stalled: {:.2} m", s.pose.0 - x0);
    assert_eq!(driver.health(), SpotHealth::Powered);
    fake.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_approach_goes_as_trajectories_not_slow_velocity_commands() {
    let fake = fake(FakeSpotConfig::default()).await;
    let driver = powered(&fake, settings(&fake, "fake-spot-password")).await;
    let before = fake.status();
    drive(&driver, (0.15, 0.0, 0.0), Duration::from_secs(2)).await;
    let after = fake.status();
    assert_eq!(after.slow_velocity_commands, 0, "{after:?}");
    assert!(after.trajectory_commands >= before.trajectory_commands + 20, "{after:?}");
    let moved = after.pose.0 - before.pose.0;
    assert!((0.15..0.6).contains(&moved), "0.15 m/s for 2 s moved {moved:.2} m");
    fake.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_credentials_are_a_fault_that_names_the_login() {
    let fake = fake(FakeSpotConfig::default()).await;
    let driver = SpotDriver::start(settings(&fake, "wrong")).unwrap();
    until("the fault", Duration::from_secs(3), || matches!(driver.health(), SpotHealth::Faulted(_))).await;
    assert!(driver.health().to_string().contains("login refused: STATUS_INVALID_LOGIN"), "{}", driver.health());
    drive(&driver, (0.6, 0.0, 0.0), Duration::from_millis(500)).await;
    assert_eq!(fake.status().lease_owner, None);
    fake.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_certificate_for_another_name_is_refused() {
    let fake = fake(FakeSpotConfig::default()).await;
    let other = socrates_spot::fake::FakeSpot::start(
        "127.0.0.1:0".parse().unwrap(),
        FakeSpotConfig::default(),
        Box::new(OpenFloor::default()),
        None,
    )
    .await
    .unwrap();
    // The right address with another robot's CA: TLS fails, nothing is sent.
    let mut config = settings(&fake, "fake-spot-password");
    config.ca_cert_pem = other.ca_pem().to_vec();
    let client = SpotClient::new(Arc::new(config)).unwrap();
    let err = client.authenticate().await.unwrap_err();
    assert!(err.is_link(), "{err}");
    assert_eq!(fake.status().tokens_minted, 0);
    fake.stop().await;
    other.stop().await;
}
