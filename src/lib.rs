//! The `compliant_pivot` ROS 2 node over ros2-client (RustDDS): I/O only, the
//! math is [`compliant_pivot_core`]. The data flow, one file a stage:
//!
//! ```text
//! wrench --> inputs (latest poses, staleness) --> Sample | Block
//!        --> Engine::step (core) --> Output { twist, report, events }
//!        --> outputs (decimation, messages), markers, diagnostics
//!        --> goal_server (feedback, results, statuses) and services
//! ```
//!
//! - [`cli`]: command line, configuration, start-up;
//! - [`args`]: `--ros-args` parsing and name resolution (ros2-client has none);
//! - [`context`]: the DDS context, QoS profiles, resolved names;
//! - [`endpoints`]: every publisher, subscription, service and the action;
//! - [`inputs`], [`sync`], [`cycle`], [`outputs`], [`markers`], [`diagnostics`]: pure stages, unit-tested without DDS;
//! - [`goals`] (and `event_loop::goal_server`): the `~/manipulate` action; [`services`]: `~/tare`, `~/stop`;
//! - [`parameters`]: the node's side of the parameter files and services (the engine's Config);
//! - [`replies`]: service replies held until the client can hear them (the node's own queues: `event_loop::replies`);
//! - [`noise_file`]: the parameter file a tare writes (`--noise-file`);
//! - [`event_loop`]: the poll loop, timers and shutdown;
//! - [`msg`], [`convert`], [`tf`], [`logging`], [`signal`]: message types and plumbing;
//! - [`alloc_count`]: allocations per sample (the `count-alloc` feature).

pub mod cli;
pub mod convert;
pub mod cycle;
pub mod diagnostics;
pub mod endpoints;
pub mod event_loop;
pub mod goals;
pub mod headless;
pub mod inputs;
pub mod instrument;
pub mod markers;
pub mod node_core;
pub mod noise_file;
pub mod outputs;
pub mod parameters;
pub mod replay;
pub mod ros;
pub mod sample_time;
pub mod services;
pub mod sync;
pub mod topics;
