//! The ROS 2 types socrates speaks: their names, their REP-2016 type hashes per distribution and
//! their `ros2msg` definitions.
//!
//! The hashes were computed with `rosbags` (its `hash_rihs01`, an implementation independent of
//! ROS's `rosidl`) for Humble, Jazzy and Kilted; `std_msgs/msg/String`'s matches the example in
//! rmw_zenoh's design document. They are the same in the three distributions for these types.
//! rmw_zenoh on Humble puts no hash in its keys (`TypeHashNotSupported`). The test
//! `tests/ros2_bridge.rs` recomputes every hash and definition with `rosbags`.

use std::fmt;
use std::str::FromStr;

/// A ROS 2 distribution, as far as rmw_zenoh's keys differ between them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Distro {
    /// No type hashes in keys.
    Humble,
    #[default]
    Jazzy,
    Kilted,
}

impl Distro {
    pub const ALL: [Distro; 3] = [Self::Humble, Self::Jazzy, Self::Kilted];

    pub fn name(self) -> &'static str {
        match self {
            Self::Humble => "humble",
            Self::Jazzy => "jazzy",
            Self::Kilted => "kilted",
        }
    }
}

impl fmt::Display for Distro {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A distribution name that is not one of [`Distro::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown ROS 2 distribution {0:?} (known: humble, jazzy, kilted)")]
pub struct UnknownDistro(pub String);

impl FromStr for Distro {
    type Err = UnknownDistro;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.into_iter().find(|d| d.name() == s).ok_or_else(|| UnknownDistro(s.to_owned()))
    }
}

/// What rmw_zenoh puts where a Humble key's type hash would be.
pub const NO_TYPE_HASH: &str = "TypeHashNotSupported";

/// A message type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosType {
    /// `package/msg/Name`.
    pub name: &'static str,
    /// `RIHS01_…` for Jazzy and Kilted.
    pub hash: &'static str,
    /// The `.msg` definition with its dependencies, as MCAP's `ros2msg` schema encoding wants.
    pub definition: &'static str,
}

impl RosType {
    /// The type hash in a `distro` key.
    pub fn hash_for(&self, distro: Distro) -> &'static str {
        match distro {
            Distro::Humble => NO_TYPE_HASH,
            Distro::Jazzy | Distro::Kilted => self.hash,
        }
    }

    /// The DDS type name: `nav_msgs::msg::dds_::OccupancyGrid_`.
    pub fn dds_name(&self) -> String {
        let mut parts = self.name.split('/');
        let (pkg, kind, name) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""), parts.next().unwrap_or(""));
        format!("{pkg}::{kind}::dds_::{name}_")
    }
}

pub const TF_MESSAGE: RosType = RosType {
    name: "tf2_msgs/msg/TFMessage",
    hash: "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    definition: include_str!("../schemas/tf2_msgs__TFMessage.msg"),
};
pub const TWIST: RosType = RosType {
    name: "geometry_msgs/msg/Twist",
    hash: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    definition: include_str!("../schemas/geometry_msgs__Twist.msg"),
};
pub const OCCUPANCY_GRID: RosType = RosType {
    name: "nav_msgs/msg/OccupancyGrid",
    hash: "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7",
    definition: include_str!("../schemas/nav_msgs__OccupancyGrid.msg"),
};
pub const LASER_SCAN: RosType = RosType {
    name: "sensor_msgs/msg/LaserScan",
    hash: "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
    definition: include_str!("../schemas/sensor_msgs__LaserScan.msg"),
};
pub const COMPRESSED_IMAGE: RosType = RosType {
    name: "sensor_msgs/msg/CompressedImage",
    hash: "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a",
    definition: include_str!("../schemas/sensor_msgs__CompressedImage.msg"),
};
pub const MARKER_ARRAY: RosType = RosType {
    name: "visualization_msgs/msg/MarkerArray",
    hash: "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
    definition: include_str!("../schemas/visualization_msgs__MarkerArray.msg"),
};

/// Every type in this crate.
pub const ALL: [RosType; 6] = [TF_MESSAGE, TWIST, OCCUPANCY_GRID, LASER_SCAN, COMPRESSED_IMAGE, MARKER_ARRAY];

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn dds_names_and_hashes_per_distro() {
        assert_eq!(OCCUPANCY_GRID.dds_name(), "nav_msgs::msg::dds_::OccupancyGrid_");
        assert_eq!(TWIST.hash_for(Distro::Humble), "TypeHashNotSupported");
        assert_eq!(TWIST.hash_for(Distro::Kilted), TWIST.hash);
        for t in ALL {
            assert!(t.hash.starts_with("RIHS01_") && t.hash.len() == 7 + 64, "{}", t.name);
            assert!(!t.definition.is_empty());
        }
        assert_eq!("jazzy".parse::<Distro>().unwrap(), Distro::Jazzy);
        assert!("iron".parse::<Distro>().is_err());
    }
}
