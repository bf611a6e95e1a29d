//! ROS 2 plumbing any Rust node over ros2-client needs, with no knowledge of
//! the estimator: nothing here names the node's own modules or the engine
//! (`tests/module_graph.rs` checks it). What a part needs from the node it
//! takes through a trait or a generic.
//!
//! - [`args`]: `--ros-args` parsing and name resolution (ros2-client has none);
//! - [`context`]: the DDS context (`ROS_DOMAIN_ID`, discovery range) and QoS profiles;
//! - [`clock`]: the node's clock (system or `/clock`);
//! - [`graph`]: one node per name: the start-up look at the ROS graph (`ros_discovery_info`);
//! - [`logging`]: rcutils' console lines, `RUST_LOG` / `--log-level` filtering, `/rosout`;
//! - [`msg`]: the ROS 2 message types the node speaks;
//! - [`param_file`]: ROS 2 parameter files, sections matched as rcl matches them;
//! - [`param_service`]: the six `rcl_interfaces` parameter services and `/parameter_events`;
//! - [`replies`]: service replies held until the client can hear them;
//! - [`signal`]: SIGINT/SIGTERM as a flag;
//! - [`tf`]: a `/tf` + `/tf_static` buffer and lookups.

pub mod args;
pub mod clock;
pub mod context;
pub mod graph;
pub mod logging;
pub mod msg;
pub mod param_file;
pub mod param_service;
pub mod replies;
pub mod signal;
pub mod tf;
