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
//! Three layers, each importing only from below (`tests/module_graph.rs`
//! checks it; docs/architecture.md has the map):
//!
//! - the math: [`compliant_pivot_core`] (and `compliant_pivot_sim`, the mock
//!   PR2's physics), no ROS;
//! - the ROS 2 plumbing, [`ros`]: `--ros-args`, the DDS context and QoS, the
//!   clock, TF, messages, logging, parameter files and services, held
//!   replies, the graph check, signals; it knows nothing of the estimator
//!   and takes what it needs from the node through traits;
//! - the node core, the sans-IO [`node_core`] and its stages:
//!   - [`inputs`], [`sync`], [`cycle`], [`outputs`], [`markers`], [`diagnostics`]: pure stages, unit-tested without DDS;
//!   - [`goals`] (and `event_loop::goal_server`): the `~/manipulate` and `~/calibrate` actions; [`services`]: `~/tare`, `~/stop`;
//!   - [`calibration`]: the `~/calibrate` goal, feedback, result and parameter file;
//!   - [`parameters`]: the node's side of the parameter files and services (the engine's Config);
//!   - [`topics`]: the resolved names of the interface; [`endpoints`]: every publisher, subscription, service and the action;
//!   - [`noise_file`]: the parameter files the node writes (`--noise-file`, a calibration's);
//!   - [`convert`]: messages to and from the engine's types; [`sample_time`]: the own time per sample, for `/diagnostics`;
//!
//! and on top the drivers: [`cli`] (command line, configuration, start-up),
//! [`event_loop`] (the live node: the poll loop, timers and shutdown, the
//! node's own reply queues), [`replay`] (MCAP), [`headless`] (no DDS), and
//! [`instrument`]: the benchmark's probes (features `count-alloc`,
//! `sample-phases`).

pub mod calibration;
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
