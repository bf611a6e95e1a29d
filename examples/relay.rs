//! A bare ros2-client relay, the baseline of `scripts/bench_latency.py`:
//! subscribe `geometry_msgs/WrenchStamped`, publish a `geometry_msgs/TwistStamped`
//! with the same stamp for every sample, with the node's QoS (input best
//! effort, output reliable, keep last 10) and the node's event loop shape (one
//! mio poll, no executor), but no engine, and no other topics than the
//! node's two pose inputs when it is given them (it drops their samples).
//!
//!     cargo run --release --example relay -- [WRENCH_TOPIC] [TWIST_TOPIC] [DEPTH] [POSE_TOPIC POSE_TOPIC]
//!
//! Defaults `/relay/wrench`, `/relay/cmd_twist` and the node's input depth
//! (keep last 10; a larger DEPTH shows whether samples are lost in the
//! reader's history, `examples/load_gen/`). Given two pose topics
//! (`geometry_msgs/PoseStamped`, the node's input QoS), it takes their
//! samples on their readiness, as the node does, and drops them: the
//! benchmark's peer sends the relay the node's whole input traffic, which
//! moves how often the scheduler preempts the twist's write (README
//! "Speed"). Honours `ROS_DOMAIN_ID`
//! and `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` like the node. Stops on
//! SIGINT/SIGTERM.
//!
//! Its own time per sample (taken to twist written, as the node's
//! `/diagnostics` report it, `src/sample_time.rs`) goes to stderr once a
//! second: `relay sample time: N P50 P99 MAX` [us], which `load_gen` reads.
//! Built with the `sample-phases` feature, it also splits that time as the
//! node does (`src/instrument/sample_phases.rs`) and prints the summary at exit.

use compliant_pivot::instrument::sample_phases::{self, Phases};
use compliant_pivot::ros::context::{self, output_qos, sensor_qos};
use compliant_pivot::ros::msg::{Header, PoseStamped, Twist, TwistStamped, WrenchStamped};
use compliant_pivot::ros::signal;
use compliant_pivot::sample_time::{self, SampleTimes};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use std::time::{Duration, Instant};

fn main() {
    env_logger::Builder::new()
        .parse_filters("warn,rustdds=error")
        .init();
    let args: Vec<String> = std::env::args().collect();
    let (wrench_topic, twist_topic, depth) = topics(&args);
    signal::install().expect("signal handlers");

    let context = context::make_context().expect("context");
    let mut node = relay_node(&context);
    // The node's own QoS, so the relay is the node's baseline.
    let sensor_qos = sensor_qos(depth);
    let publ = twist_publisher(&mut node, &twist_topic);

    let mut poll = Poll::new().unwrap();
    let sub = subscribe::<WrenchStamped>(
        &mut node,
        &poll,
        &wrench_topic,
        "WrenchStamped",
        &sensor_qos,
        0,
    );
    let pose_subs = pose_subscriptions(&mut node, &poll, &args, &sensor_qos);
    let mut events = Events::with_capacity(8);
    eprintln!("relay: {wrench_topic} -> {twist_topic}");
    let phases = relay(&mut poll, &mut events, &sub, &pose_subs, &publ);
    if sample_phases::ENABLED {
        eprintln!("{}", sample_phases::line("relay", &phases));
    }
    drop(sub);
    drop(publ);
    drop(node);
}

/// The wrench and twist topics and the input depth from the command line
/// (`args[1..=3]`), or their defaults.
fn topics(args: &[String]) -> (String, String, usize) {
    let wrench_topic = args
        .get(1)
        .cloned()
        .unwrap_or_else(|| "/relay/wrench".into());
    let twist_topic = args
        .get(2)
        .cloned()
        .unwrap_or_else(|| "/relay/cmd_twist".into());
    let depth: usize = args.get(3).and_then(|d| d.parse().ok()).unwrap_or(10);
    (wrench_topic, twist_topic, depth)
}

/// The relay's node: no rosout, no parameter services.
fn relay_node(context: &Context) -> Node {
    context
        .new_node(
            NodeName::new("/", "relay").unwrap(),
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .expect("node")
}

/// The twist's publisher on `twist_topic`, with the node's output QoS.
fn twist_publisher(node: &mut Node, twist_topic: &str) -> Publisher<TwistStamped> {
    let output_qos = output_qos();
    let tt = node
        .create_topic(
            &Name::parse(twist_topic).unwrap(),
            MessageTypeName::new("geometry_msgs", "TwistStamped"),
            &output_qos,
        )
        .unwrap();
    node.create_publisher::<TwistStamped>(&tt, Some(output_qos))
        .unwrap()
}

/// The pose subscriptions (`args[4..=5]`, none when not given), under the
/// tokens after the wrench's.
fn pose_subscriptions(
    node: &mut Node,
    poll: &Poll,
    args: &[String],
    sensor_qos: &QosProfile,
) -> Vec<Subscription<PoseStamped>> {
    args.iter()
        .skip(4)
        .take(2)
        .enumerate()
        .map(|(i, topic)| {
            subscribe::<PoseStamped>(node, poll, topic, "PoseStamped", sensor_qos, 1 + i)
        })
        .collect()
}

/// The event loop until SIGINT/SIGTERM: the poses drained on their events,
/// then every wrench taken and its twist published, the own time reported
/// once a second; returns the phases (`sample_phases`).
///
/// Its per-sample path (take, twist, publish, with the own time and the
/// phases around it) is the benchmark's baseline: the loop stays whole, the
/// same calls in the same order as when it was `main`'s.
fn relay(
    poll: &mut Poll,
    events: &mut Events,
    sub: &Subscription<WrenchStamped>,
    pose_subs: &[Subscription<PoseStamped>],
    publ: &Publisher<TwistStamped>,
) -> Phases {
    let mut times = SampleTimes::default();
    let mut reported = Instant::now();
    let mut phases = Phases::default();
    while signal::received().is_none() {
        if let Err(e) = poll.poll(events, Some(Duration::from_millis(10)))
            && e.kind() != std::io::ErrorKind::Interrupted
        {
            panic!("poll: {e}");
        }
        // The poses first, as the node drains them on their own events.
        if events.iter().any(|ev| ev.token() != Token(0)) {
            for ps in pose_subs {
                while let Ok(Some(_)) = ps.take() {}
            }
        }
        while let Ok(Some((w, _))) = sub.take() {
            let taken = Instant::now();
            phases.taken(taken, w.header.stamp.nanos());
            phases.step_starts();
            let msg = TwistStamped {
                header: Header {
                    stamp: w.header.stamp,
                    frame_id: "base_link".into(),
                },
                twist: Twist::default(),
            };
            phases.write_starts();
            let _ = publ.publish(msg);
            times.record(taken.elapsed());
            phases.write_ends();
        }
        if reported.elapsed() >= Duration::from_secs(1) {
            reported = Instant::now();
            eprintln!("{}", sample_time::line("relay", &times.take()));
        }
    }
    phases
}

/// A subscription to `name` (`geometry_msgs/TY`) with `qos`, registered with
/// `poll` under `token`.
fn subscribe<M: serde::de::DeserializeOwned + 'static>(
    node: &mut Node,
    poll: &Poll,
    name: &str,
    ty: &'static str,
    qos: &QosProfile,
    token: usize,
) -> Subscription<M> {
    let topic = node
        .create_topic(
            &Name::parse(name).unwrap(),
            MessageTypeName::new("geometry_msgs", ty),
            qos,
        )
        .unwrap();
    let mut sub = node
        .create_subscription::<M>(&topic, Some(qos.clone()))
        .unwrap();
    poll.registry()
        .register(&mut sub, Token(token), Interest::READABLE)
        .unwrap();
    sub
}
