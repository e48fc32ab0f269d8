//! rmw_zenoh's wire conventions (ros2/rmw_zenoh `docs/design.md`): the key a topic's samples
//! travel on, the liveliness tokens that make nodes and endpoints visible to `ros2 topic list`,
//! the compact QoS string inside them, and the 33-byte attachment every sample carries.

use crate::types::{Distro, RosType};

/// The first chunk of every graph liveliness token (a Zenoh hermetic namespace).
pub const LIVELINESS_PREFIX: &str = "@ros2_lv";

/// A topic name is not a ROS 2 name socrates will put on a key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not a fully qualified ROS 2 name (/[A-Za-z0-9_/]+, no // and no trailing /)")]
pub struct BadName(pub String);

/// Checks a fully qualified name (`/map`, `/camera/image/compressed`) or namespace (`/`, `/robot1`).
fn check_name(name: &str, namespace: bool) -> Result<(), BadName> {
    let ok = name.starts_with('/')
        && (namespace && name == "/"
            || !name.ends_with('/')
                && !name.contains("//")
                && name.len() > 1
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/'));
    if ok {
        Ok(())
    } else {
        Err(BadName(name.to_owned()))
    }
}

/// `/` → `%`, and `%` for an empty (root) name, as in liveliness tokens.
pub fn mangle(name: &str) -> String {
    if name.is_empty() || name == "/" {
        "%".to_owned()
    } else {
        name.replace('/', "%")
    }
}

/// The data key of `topic` (fully qualified): `<domain>/<topic>/<dds type>/<hash>`.
pub fn topic_key(domain: u32, topic: &str, ty: &RosType, distro: Distro) -> Result<String, BadName> {
    check_name(topic, false)?;
    Ok(format!("{domain}/{}/{}/{}", &topic[1..], ty.dds_name(), ty.hash_for(distro)))
}

/// The same key with any type hash: what a subscriber uses to hear publishers of every distro.
pub fn topic_key_any_hash(domain: u32, topic: &str, ty: &RosType) -> Result<String, BadName> {
    check_name(topic, false)?;
    Ok(format!("{domain}/{}/{}/*", &topic[1..], ty.dds_name()))
}

/// `RELIABILITY`, with rmw's enum values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    Reliable = 1,
    BestEffort = 2,
}

/// `DURABILITY`, with rmw's enum values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    TransientLocal = 1,
    Volatile = 2,
}

/// The QoS of a `KEEP_LAST` endpoint with the default deadline, lifespan and liveliness (all
/// socrates uses).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QosProfile {
    pub reliability: Reliability,
    pub durability: Durability,
    pub depth: u32,
}

impl QosProfile {
    /// rclcpp's default: reliable, volatile, depth 10.
    pub const DEFAULT: Self = Self { reliability: Reliability::Reliable, durability: Durability::Volatile, depth: 10 };
    /// `rmw_qos_profile_sensor_data`: best effort, depth 5 (`/scan`, the camera).
    pub const SENSOR_DATA: Self =
        Self { reliability: Reliability::BestEffort, durability: Durability::Volatile, depth: 5 };
    /// What `/map` and `/tf_static` use: late joiners get the last sample.
    pub const LATCHED: Self =
        Self { reliability: Reliability::Reliable, durability: Durability::TransientLocal, depth: 1 };

    /// rmw_zenoh's `qos_to_keyexpr`: each field empty where it equals rmw_zenoh's default
    /// (reliable, volatile, keep-last, depth 42, infinite durations, automatic liveliness):
    /// `<rel>:<dur>:<hist>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<s>,<ns>`.
    pub fn to_keyexpr(&self) -> String {
        let rel = if self.reliability == Reliability::Reliable {
            String::new()
        } else {
            (self.reliability as u8).to_string()
        };
        let dur =
            if self.durability == Durability::Volatile { String::new() } else { (self.durability as u8).to_string() };
        let depth = if self.depth == 42 { String::new() } else { self.depth.to_string() };
        format!("{rel}:{dur}:,{depth}:,:,:,,")
    }
}

/// What an endpoint does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndpointKind {
    Publisher,
    Subscription,
}

impl EndpointKind {
    fn code(self) -> &'static str {
        match self {
            Self::Publisher => "MP",
            Self::Subscription => "MS",
        }
    }
}

/// A ROS 2 node's identity on the graph.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    pub domain: u32,
    /// The Zenoh session id, as its `Display` writes it.
    pub zid: String,
    /// The node's id within the session.
    pub node_id: u32,
    /// `/` for none.
    pub namespace: String,
    pub name: String,
}

impl NodeIdentity {
    pub fn new(
        domain: u32,
        zid: impl Into<String>,
        node_id: u32,
        namespace: &str,
        name: &str,
    ) -> Result<Self, BadName> {
        check_name(namespace, true)?;
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(BadName(name.to_owned()));
        }
        Ok(Self { domain, zid: zid.into(), node_id, namespace: namespace.to_owned(), name: name.to_owned() })
    }

    /// `@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>` (no enclave: `%`).
    pub fn node_token(&self) -> String {
        let Self { domain, zid, node_id, namespace, name } = self;
        format!("{LIVELINESS_PREFIX}/{domain}/{zid}/{node_id}/{node_id}/NN/%/{}/{name}", mangle(namespace))
    }

    /// The token of endpoint `entity_id` on `topic` (fully qualified).
    pub fn endpoint_token(
        &self,
        entity_id: u32,
        kind: EndpointKind,
        topic: &str,
        ty: &RosType,
        distro: Distro,
        qos: QosProfile,
    ) -> Result<String, BadName> {
        check_name(topic, false)?;
        let Self { domain, zid, node_id, namespace, name } = self;
        Ok(format!(
            "{LIVELINESS_PREFIX}/{domain}/{zid}/{node_id}/{entity_id}/{}/%/{}/{name}/{}/{}/{}/{}",
            kind.code(),
            mangle(namespace),
            mangle(topic),
            ty.dds_name(),
            ty.hash_for(distro),
            qos.to_keyexpr()
        ))
    }
}

/// The attachment of every rmw_zenoh sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    pub sequence: i64,
    /// Nanoseconds since the UNIX epoch.
    pub source_timestamp_ns: i64,
    pub gid: [u8; 16],
}

/// Bytes that are not an rmw_zenoh attachment.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BadAttachment {
    #[error("an rmw_zenoh attachment has 33 bytes, this one {0}")]
    Length(usize),
    #[error("the GID length byte is {0}, not 16")]
    GidLength(u8),
}

impl Attachment {
    pub const LEN: usize = 33;

    /// Sequence number (i64 LE), source timestamp (i64 LE), the GID's length (16) and the GID.
    pub fn encode(&self) -> [u8; Self::LEN] {
        let mut b = [0u8; Self::LEN];
        b[..8].copy_from_slice(&self.sequence.to_le_bytes());
        b[8..16].copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        b[16] = 16;
        b[17..].copy_from_slice(&self.gid);
        b
    }

    pub fn decode(bytes: &[u8]) -> Result<Self, BadAttachment> {
        if bytes.len() != Self::LEN {
            return Err(BadAttachment::Length(bytes.len()));
        }
        if bytes[16] != 16 {
            return Err(BadAttachment::GidLength(bytes[16]));
        }
        let mut le = [0u8; 8];
        le.copy_from_slice(&bytes[..8]);
        let sequence = i64::from_le_bytes(le);
        le.copy_from_slice(&bytes[8..16]);
        let source_timestamp_ns = i64::from_le_bytes(le);
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..]);
        Ok(Self { sequence, source_timestamp_ns, gid })
    }
}

/// A publisher's GID: 16 bytes derived from its liveliness token (unique per endpoint and
/// session, stable for its life), FNV-1a 128.
pub fn gid_of(token: &str) -> [u8; 16] {
    const OFFSET: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    let h = token.bytes().fold(OFFSET, |h, b| (h ^ u128::from(b)).wrapping_mul(PRIME));
    h.to_le_bytes()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// `std_msgs/msg/String`, the type of rmw_zenoh's design-document examples.
    const STRING: RosType = RosType {
        name: "std_msgs/msg/String",
        hash: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
        definition: "string data\n",
    };

    #[test]
    fn keys_and_tokens_match_the_design_document_examples() {
        assert_eq!(
            topic_key(0, "/chatter", &STRING, Distro::Jazzy).unwrap(),
            "0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert_eq!(
            topic_key(0, "/robot1/chatter", &STRING, Distro::Jazzy).unwrap(),
            "0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        let listener = NodeIdentity::new(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "/", "listener").unwrap();
        assert_eq!(listener.node_token(), "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener");
        assert_eq!(
            listener
                .endpoint_token(10, EndpointKind::Subscription, "/chatter", &STRING, Distro::Jazzy, QosProfile::DEFAULT)
                .unwrap(),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
        );
        let talker = NodeIdentity::new(2, "8b20917502ee955ac4476e0266340d5c", 0, "/", "talker").unwrap();
        let depth7 = QosProfile { depth: 7, ..QosProfile::DEFAULT };
        assert_eq!(
            talker.endpoint_token(10, EndpointKind::Publisher, "/chatter", &STRING, Distro::Jazzy, depth7).unwrap(),
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,"
        );
    }

    #[test]
    fn qos_fields_are_empty_where_they_are_rmw_zenoh_defaults() {
        assert_eq!(QosProfile::LATCHED.to_keyexpr(), ":1:,1:,:,:,,");
        assert_eq!(QosProfile::SENSOR_DATA.to_keyexpr(), "2::,5:,:,:,,");
        assert_eq!(QosProfile { depth: 42, ..QosProfile::DEFAULT }.to_keyexpr(), "::,:,:,:,,");
    }

    #[test]
    fn humble_keys_carry_no_hash_and_namespaces_are_mangled() {
        assert_eq!(
            topic_key(3, "/camera/image/compressed", &crate::types::COMPRESSED_IMAGE, Distro::Humble).unwrap(),
            "3/camera/image/compressed/sensor_msgs::msg::dds_::CompressedImage_/TypeHashNotSupported"
        );
        let n = NodeIdentity::new(0, "1f", 1, "/spot1", "socrates").unwrap();
        assert_eq!(n.node_token(), "@ros2_lv/0/1f/1/1/NN/%/%spot1/socrates");
        let t = n
            .endpoint_token(
                4,
                EndpointKind::Publisher,
                "/spot1/map",
                &crate::types::OCCUPANCY_GRID,
                Distro::Humble,
                QosProfile::LATCHED,
            )
            .unwrap();
        assert_eq!(
            t,
            "@ros2_lv/0/1f/1/4/MP/%/%spot1/socrates/%spot1%map/nav_msgs::msg::dds_::OccupancyGrid_/TypeHashNotSupported/:1:,1:,:,:,,"
        );
    }

    #[test]
    fn bad_names_are_refused() {
        for bad in ["map", "/", "/map/", "//map", "/ma p", "/map*", ""] {
            assert!(topic_key(0, bad, &crate::types::TWIST, Distro::Jazzy).is_err(), "{bad:?}");
        }
        assert!(NodeIdentity::new(0, "1", 0, "ns", "n").is_err());
        assert!(NodeIdentity::new(0, "1", 0, "/", "a/b").is_err());
    }

    #[test]
    fn the_attachment_is_33_bytes_and_round_trips() {
        let a = Attachment { sequence: 7, source_timestamp_ns: 1_700_000_000_123_456_789, gid: gid_of("x") };
        let b = a.encode();
        assert_eq!(b.len(), 33);
        assert_eq!(&b[..8], &7i64.to_le_bytes());
        assert_eq!(b[16], 0x10);
        assert_eq!(Attachment::decode(&b).unwrap(), a);
        assert_eq!(Attachment::decode(&b[..32]).unwrap_err(), BadAttachment::Length(32));
        let mut c = b;
        c[16] = 8;
        assert_eq!(Attachment::decode(&c).unwrap_err(), BadAttachment::GidLength(8));
        assert_ne!(gid_of("a"), gid_of("b"));
    }
}
