//! Every Zenoh key expression in the system. No other module spells a key.
//!
//! Layout: `socrates/<robot>/<plane>/<name>` where `<robot>` names one robot (several robots can
//! share a Zenoh network) and `<plane>` is one of
//!
//! | plane    | what                                   | kind                 |
//! |----------|----------------------------------------|----------------------|
//! | `state`  | robot state, mission status and events | pub/sub              |
//! | `sensor` | camera frames, laser scans             | pub/sub, latest wins |
//! | `cmd`    | velocity, control (E-stop), nav goals  | pub/sub, express     |
//! | `svc`    | perception, mission, operator          | queries              |
//! | `alive`  | one liveliness token per service       | liveliness           |
//! | `health` | [`ServiceHealth`](crate::ServiceHealth) per service | pub/sub |
//!
//! User text (appearance, clue) never appears in a key: it travels in payloads.
//!
//! A pub/sub key comes as a [`Topic<M>`] (its message type and [`Qos`]) and a query key as an
//! [`Rpc<Req, Rep>`], so a call site cannot pair a key with the wrong message type or send
//! E-stops with the congestion control of camera frames.

use std::fmt;
use std::marker::PhantomData;

use crate::messages::{
    ApproachCommand, ApproachReply, CameraFrame, LaserScan, MissionCommand, MissionEvent, MissionReply, MissionStatus,
    NavGoal, OperatorAnswer, OperatorQuestion, PerceptionReply, PerceptionRequest, RobotControl, RobotState,
    ServiceHealth, VelocityCommand,
};

/// First chunk of every key.
pub const ROOT: &str = "socrates";

/// Why a name cannot be a key chunk.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not a valid name: use 1-64 of [A-Za-z0-9_-]")]
pub struct InvalidName(pub String);

fn check_chunk(name: &str) -> Result<(), InvalidName> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(InvalidName(name.to_owned()))
    }
}

/// How a topic's samples travel; the runtime maps it to Zenoh congestion control and priority.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qos {
    /// Block when congested: state and events.
    Reliable,
    /// Drop when congested, latest wins: camera frames and scans.
    Sensor,
    /// Block, high priority, express (no batching): velocity commands.
    Command,
    /// Block, real-time priority, express: E-stop.
    Safety,
}

/// A pub/sub key expression that carries its message type `M` and its [`Qos`].
pub struct Topic<M> {
    key: String,
    qos: Qos,
    _message: PhantomData<fn() -> M>,
}

impl<M> Topic<M> {
    /// A topic outside [`Keys`] (a test's private key, a bridge): the caller names the type.
    pub fn new(key: impl Into<String>, qos: Qos) -> Self {
        Self { key: key.into(), qos, _message: PhantomData }
    }
    /// The key expression.
    pub fn key(&self) -> &str {
        &self.key
    }
    /// How its samples travel.
    pub fn qos(&self) -> Qos {
        self.qos
    }
}

// By hand: a derive would ask `M: Clone` / `M: Debug` / `M: PartialEq`.
impl<M> Clone for Topic<M> {
    fn clone(&self) -> Self {
        Self::new(self.key.clone(), self.qos)
    }
}

impl<M> fmt::Debug for Topic<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Topic({}, {:?})", self.key, self.qos)
    }
}

impl<M> fmt::Display for Topic<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.key)
    }
}

impl<M> PartialEq<&str> for Topic<M> {
    fn eq(&self, other: &&str) -> bool {
        self.key == *other
    }
}

/// A query key expression: requests of type `Req` answered with `Rep`.
pub struct Rpc<Req, Rep> {
    key: String,
    _messages: PhantomData<fn(Req) -> Rep>,
}

impl<Req, Rep> Rpc<Req, Rep> {
    /// A queryable outside [`Keys`] (a test's private key): the caller names the types.
    pub fn new(key: impl Into<String>) -> Self {
        Self { key: key.into(), _messages: PhantomData }
    }
    /// The key expression.
    pub fn key(&self) -> &str {
        &self.key
    }
}

impl<Req, Rep> Clone for Rpc<Req, Rep> {
    fn clone(&self) -> Self {
        Self::new(self.key.clone())
    }
}

impl<Req, Rep> fmt::Debug for Rpc<Req, Rep> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Rpc({})", self.key)
    }
}

impl<Req, Rep> fmt::Display for Rpc<Req, Rep> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.key)
    }
}

impl<Req, Rep> PartialEq<&str> for Rpc<Req, Rep> {
    fn eq(&self, other: &&str) -> bool {
        self.key == *other
    }
}

/// The key expressions of one robot's system.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    robot: String,
}

/// The services whose liveliness and health are tracked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Service {
    Robot,
    Perception,
    Search,
    Approach,
    Console,
    /// An operator that is not a console: `socrates operator` (terminal or sim).
    Operator,
    /// A command-line tool (teleop, goto).
    Cli,
}

impl Service {
    /// Every service, in start-up order.
    pub const ALL: [Service; 7] =
        [Self::Robot, Self::Perception, Self::Search, Self::Approach, Self::Console, Self::Operator, Self::Cli];

    /// The key chunk and log name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Robot => "robot",
            Self::Perception => "perception",
            Self::Search => "search",
            Self::Approach => "approach",
            Self::Console => "console",
            Self::Operator => "operator",
            Self::Cli => "cli",
        }
    }
}

impl fmt::Display for Service {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Keys {
    /// Keys for the robot called `robot` (`[A-Za-z0-9_-]`, 1-64 characters).
    pub fn new(robot: &str) -> Result<Self, InvalidName> {
        check_chunk(robot)?;
        Ok(Self { robot: robot.to_owned() })
    }

    /// The robot's name.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    fn key(&self, rest: &str) -> String {
        format!("{ROOT}/{}/{rest}", self.robot)
    }

    /// [`RobotState`](crate::RobotState), published by `robot` at ≥ 20 Hz; read by search,
    /// approach, console and CLI tools.
    pub fn robot_state(&self) -> Topic<RobotState> {
        Topic::new(self.key("state/robot"), Qos::Reliable)
    }

    /// [`CameraFrame`](crate::CameraFrame), published by `robot` at a few Hz (congestion
    /// `Drop`: latest wins); read by search, approach and console.
    pub fn camera(&self) -> Topic<CameraFrame> {
        Topic::new(self.key("sensor/camera"), Qos::Sensor)
    }

    /// [`LaserScan`](crate::LaserScan), published by `robot` at 10 Hz; read by search
    /// (frontier exploration) and console.
    pub fn scan(&self) -> Topic<LaserScan> {
        Topic::new(self.key("sensor/scan"), Qos::Sensor)
    }

    /// [`VelocityCommand`](crate::VelocityCommand), published by search/approach/teleop
    /// (priority `InteractiveHigh`, express); read only by `robot`.
    pub fn cmd_velocity(&self) -> Topic<VelocityCommand> {
        Topic::new(self.key("cmd/velocity"), Qos::Command)
    }

    /// [`RobotControl`](crate::RobotControl) (E-stop, reset), published by the console, CLI and
    /// any safety monitor (priority `RealTime`); read only by `robot`. Bypasses every planner.
    pub fn cmd_control(&self) -> Topic<RobotControl> {
        Topic::new(self.key("cmd/control"), Qos::Safety)
    }

    /// [`NavGoal`](crate::NavGoal) for the CLI `goto` controller.
    pub fn cmd_nav_goal(&self) -> Topic<NavGoal> {
        Topic::new(self.key("cmd/nav_goal"), Qos::Command)
    }

    /// [`MissionStatus`](crate::MissionStatus), published by search/approach; read by console.
    pub fn mission_status(&self) -> Topic<MissionStatus> {
        Topic::new(self.key("state/mission"), Qos::Reliable)
    }

    /// [`MissionEvent`](crate::MissionEvent), published by every mission service; read by
    /// console and the mission log.
    pub fn mission_events(&self) -> Topic<MissionEvent> {
        Topic::new(self.key("state/events"), Qos::Reliable)
    }

    /// Queryable of the perception service: [`PerceptionRequest`](crate::PerceptionRequest) →
    /// [`PerceptionReply`](crate::PerceptionReply). Perception is shared by all robots on a
    /// network, but it is addressed per robot so a workstation can serve several.
    pub fn svc_perception(&self) -> Rpc<PerceptionRequest, PerceptionReply> {
        Rpc::new(self.key("svc/perception"))
    }

    /// Queryable of the mission service: [`MissionCommand`](crate::MissionCommand) →
    /// [`MissionReply`](crate::MissionReply).
    pub fn svc_mission(&self) -> Rpc<MissionCommand, MissionReply> {
        Rpc::new(self.key("svc/mission"))
    }

    /// Queryable of the approach service: [`ApproachCommand`](crate::ApproachCommand) →
    /// [`ApproachReply`](crate::ApproachReply). `Start` is answered when the approach ends
    /// (an action: the caller waits with a long timeout and may `Cancel` meanwhile).
    pub fn svc_approach(&self) -> Rpc<ApproachCommand, ApproachReply> {
        Rpc::new(self.key("svc/approach"))
    }

    /// Queryable answered by operators (console, CLI prompt, sim operator):
    /// [`OperatorQuestion`](crate::OperatorQuestion) → [`OperatorAnswer`](crate::OperatorAnswer).
    /// Several consoles may be declared; the asker takes the first reply only.
    pub fn svc_operator(&self) -> Rpc<OperatorQuestion, OperatorAnswer> {
        Rpc::new(self.key("svc/operator"))
    }

    /// Liveliness token of `service`.
    pub fn alive(&self, service: Service) -> String {
        self.key(&format!("alive/{}", service.name()))
    }

    /// Key expression matching every liveliness token of this robot.
    pub fn alive_all(&self) -> String {
        self.key("alive/*")
    }

    /// [`ServiceHealth`](crate::ServiceHealth) of `service`.
    pub fn health(&self, service: Service) -> Topic<ServiceHealth> {
        Topic::new(self.key(&format!("health/{}", service.name())), Qos::Reliable)
    }

    /// Key expression matching every health topic of this robot.
    pub fn health_all(&self) -> Topic<ServiceHealth> {
        Topic::new(self.key("health/*"), Qos::Reliable)
    }

    /// Key expression matching every key of this robot (for monitors and fault injection).
    pub fn everything(&self) -> String {
        self.key("**")
    }

    /// The service named by a liveliness key of this robot, if it is one.
    pub fn service_of_alive_key(&self, key: &str) -> Option<Service> {
        let prefix = self.key("alive/");
        let name = key.strip_prefix(&prefix)?;
        Service::ALL.into_iter().find(|s| s.name() == name)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_namespaced_and_names_checked() {
        let k = Keys::new("spot-1").unwrap();
        assert_eq!(k.cmd_velocity(), "socrates/spot-1/cmd/velocity");
        assert_eq!(k.alive(Service::Perception), "socrates/spot-1/alive/perception");
        assert_eq!(k.service_of_alive_key(&k.alive(Service::Search)), Some(Service::Search));
        assert_eq!(k.service_of_alive_key("socrates/other/alive/search"), None);
        for bad in ["", "a/b", "a*", "with space", "**", &"x".repeat(65)] {
            assert!(Keys::new(bad).is_err(), "{bad:?} accepted");
        }
    }
}
