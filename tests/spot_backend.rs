//! A whole mission (search, then the approach) through the `spot` backend: the robot service
//! drives a fake Spot over the Spot API (TLS, auth, time sync, lease, E-stop, power, stand,
//! velocity and trajectory commands, robot state, images), whose body and camera are the
//! simulator's.
#![cfg(feature = "spot")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::time::Duration;

use socrates_proto::{Keys, MissionCommand, MissionPhase, MissionReply, MissionStatus, Pose2D, Service, ServiceHealth};
use socrates_robot::RobotConfig;
use socrates_runtime::Node;
use socrates_search::service::{PriorEngine, SearchServiceConfig};
use socrates_sim::spot::{start_sim_spot, WithTruth};
use socrates_sim::{Launch, SimConfig};
use socrates_spot::driver::SpotDriver;
use socrates_spot::fake::FakeSpotConfig;
use socrates_spot::{Credentials, SpotConfig};
use socrates_tests::{exact_oracle, maps, within};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_through_the_spot_backend_finds_the_mom_and_walks_up_to_her() {
    // Setup: a fake Spot in the house, a little way from the kitchen.
    let start = Pose2D::new(3.5, 2.5, -1.5);
    let mut sim = SimConfig::new(maps().join("house"));
    sim.start = Some(start);
    let fake_config = FakeSpotConfig::default();
    let (fake, world) = start_sim_spot(&sim, "127.0.0.1:0".parse().unwrap(), fake_config.clone()).await.unwrap();
    let mut spot = SpotConfig::new(
        "127.0.0.1",
        fake.ca_pem().to_vec(),
        Credentials { username: fake_config.username.clone(), password: fake_config.password.clone() },
    );
    spot.port = fake.addr().port();
    spot.client_name = "socrates-mission".into();
    let backend = socrates_robot::spot::SpotBackend::new(SpotDriver::start(spot).unwrap(), start);
    let closed = backend.closed();

    let (session, _peer) = socrates_tests::session_pair().await;
    let keys = Keys::new("spot-mission").unwrap();
    let mut launch = Launch::new(session.clone(), keys.clone());
    let learned = socrates_tests::shipped_learned_reward();
    let house = socrates_map::AnnotatedMap::load(maps().join("house")).unwrap();
    launch
        .robot(WithTruth { inner: backend, world }, RobotConfig::default())
        .perception(Arc::new(exact_oracle()))
        .search(SearchServiceConfig::new(maps()), PriorEngine::default())
        .operator(Arc::new(socrates_search::operator::SimOperator::new(&house, Some("mom".into()))))
        .spawn(Service::Approach, move |s, k, stop| {
            socrates_approach::service::run(
                s,
                k,
                socrates_approach::service::ApproachServiceConfig::new(maps()),
                Arc::new(learned),
                None,
                stop,
            )
        });

    let node = Node::new(session.clone(), keys.clone(), Service::Cli);
    let mut status = node.subscriber::<MissionStatus>(keys.mission_status(), 4096).await.unwrap();
    let mut health = node.subscriber::<ServiceHealth>(keys.health(Service::Robot), 256).await.unwrap();
    for s in [Service::Robot, Service::Perception, Service::Search, Service::Approach] {
        node.wait_for(s, Duration::from_secs(20)).await.unwrap();
    }
    // Before any mission the Spot is observed, not leased.
    within(Duration::from_secs(10), "the robot service reporting the Spot observed", async {
        while !health.recv().await.unwrap().msg.detail.contains("observing") {}
    })
    .await;
    assert_eq!(fake.status().lease_owner, None);

    let reply = node
        .query::<MissionCommand, MissionReply>(
            keys.svc_mission(),
            &MissionCommand::Start(socrates_tests::mom_request("spot-mission")),
            Duration::from_secs(10),
        )
        .await
        .unwrap();
    assert!(matches!(reply.msg, MissionReply::Accepted { .. }), "{:?}", reply.msg);
    let done = within(Duration::from_secs(240), "the mission to end", async {
        loop {
            let s = status.recv().await.unwrap().msg;
            if matches!(s.phase, MissionPhase::Succeeded | MissionPhase::Failed { .. } | MissionPhase::Cancelled) {
                return s;
            }
        }
    })
    .await;
    assert_eq!(done.phase, MissionPhase::Succeeded, "{done:?}");

    // The robot the fake moved stands within reach of the mom, and every command was good.
    let s = fake.status();
    let mom = house.scenario.everyone().find(|p| p.id == "mom").unwrap().pose();
    let reach = (s.pose.0 - mom.x).hypot(s.pose.1 - mom.y);
    assert!(reach < 1.6, "ended {reach:.2} m from the mom: {s:?}");
    assert!(s.velocity_commands > 50, "{s:?}");
    assert!(s.trajectory_commands > 0, "the slow last metre went as velocity commands: {s:?}");
    assert_eq!(
        (s.slow_velocity_commands, s.expired_commands, s.no_timesync_commands, s.take_lease_calls),
        (0, 0, 0, 0),
        "{s:?}"
    );
    eprintln!(
        "spot mission: {:.1} m, ended {reach:.2} m from the mom; {} velocity and {} trajectory commands",
        done.path_length_m, s.velocity_commands, s.trajectory_commands
    );
    within(Duration::from_secs(20), "shutdown", launch.shutdown()).await.unwrap();
    within(Duration::from_secs(10), "the Spot session to close", closed.wait()).await;
    assert_eq!(fake.status().lease_owner, None, "the lease was not returned");
    fake.stop().await;
}
