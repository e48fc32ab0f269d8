//! ROS 2 on Zenoh without linking ROS.
//!
//! - [`cdr`]: the CDR encoding ROS 2 messages travel in;
//! - [`msg`]: the messages socrates speaks (TF, map, scan, compressed image, markers, twist);
//! - [`types`]: their names, REP-2016 type hashes per distribution and `.msg` definitions;
//! - [`rmw`]: rmw_zenoh's data keys, graph liveliness tokens, QoS strings and attachments;
//! - [`convert`]: socrates messages as ROS 2 messages, in the `map → odom → base_link` tree;
//! - [`recording`]: MCAP mission recordings and their timeline.

pub mod cdr;
pub mod convert;
pub mod msg;
pub mod recording;
pub mod rmw;
pub mod types;

pub use msg::RosMessage;
pub use types::{Distro, RosType};
