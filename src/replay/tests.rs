//! The replay on small MCAP files written here: a clean run, and each error.

use super::writer::{INFINITE, McapOut, csv_header, csv_row, encode, offered_qos_profiles};
use super::*;
use crate::ros::args::RosArgs;
use compliant_pivot_core::params::ParamValue;
use std::collections::BTreeMap;
use std::io::Cursor;

fn topics() -> (InputTopics, OutputTopics) {
    let names = Names::new("compliant_pivot", "/", &RosArgs::default()).unwrap();
    let t = Topics::resolve(&names).unwrap();
    (InputTopics::of(&t), OutputTopics::of(&t))
}

/// (topic, schema name, schema encoding, message encoding)
type Chan<'a> = (&'a str, &'a str, &'a str, &'a str);

const WRENCH: Chan = (
    "/compliant_pivot/wrench",
    "geometry_msgs/msg/WrenchStamped",
    "ros2msg",
    "cdr",
);
const EE: Chan = (
    "/compliant_pivot/ee_pose",
    "geometry_msgs/msg/PoseStamped",
    "ros2msg",
    "cdr",
);
const SURFACE: Chan = (
    "/compliant_pivot/surface_pose",
    "geometry_msgs/msg/PoseStamped",
    "ros2msg",
    "cdr",
);

fn pose(stamp: Time, z: f64) -> PoseStamped {
    let mut p = PoseStamped::default();
    p.header.stamp = stamp;
    p.pose.position.z = z;
    p.pose.orientation.w = 1.0;
    p
}

/// `n` 1 kHz ticks of wrench, ee pose and surface pose on the given channels.
fn recording(chans: &[Chan], n: u64, wrench_payload: Option<Vec<u8>>) -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let mut ids = Vec::new();
    for (topic, schema, senc, menc) in chans {
        let s = w.add_schema(schema, senc, b"").unwrap();
        // The wrench as rosbag2 records a best-effort sensor (the graph
        // reports no history); the poses without the key, as older files.
        let mut meta = BTreeMap::new();
        if topic.ends_with("wrench") {
            meta.insert("offered_qos_profiles".to_string(), SENSOR_OFFER.to_string());
        }
        ids.push(w.add_channel(s, topic, menc, &meta).unwrap());
    }
    let t0 = 1_700_000_000_000_000_000u64;
    let mut seq = 0;
    for k in 0..n {
        let log_time = t0 + k * 1_000_000;
        let stamp = Time::from_nanos(log_time as i64);
        for (i, (topic, ..)) in chans.iter().enumerate() {
            let data = if topic.ends_with("wrench") {
                let mut m = WrenchStamped::default();
                m.header.stamp = stamp;
                m.wrench.force.z = -2.0 - 0.001 * k as f64;
                wrench_payload
                    .clone()
                    .unwrap_or_else(|| encode(&m).unwrap())
            } else if topic.ends_with("ee_pose") {
                encode(&pose(stamp, 0.8)).unwrap()
            } else {
                encode(&pose(stamp, 0.7)).unwrap()
            };
            seq += 1;
            let h = mcap::records::MessageHeader {
                channel_id: ids[i],
                sequence: seq,
                log_time,
                publish_time: log_time,
            };
            w.write_to_known_channel(&h, &data).unwrap();
        }
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

/// An `offered_qos_profiles` as `ros2 bag record` (Jazzy) writes it for a
/// best-effort publisher seen through the graph.
const SENSOR_OFFER: &str = "- history: unknown
  depth: 0
  reliability: best_effort
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false";

fn run(bytes: &[u8]) -> Result<(Summary, Vec<ContactState>), ReplayError> {
    let (inputs, _) = topics();
    let cfg = Config::default();
    let surface = cfg.frames.surface.clone();
    let mut states = Vec::new();
    let s = replay(Cursor::new(bytes), cfg, inputs, REORDER_WINDOW, &mut |c| {
        states.push(convert::contact_state(&c.output.report, c.stamp, &surface));
        Ok(())
    })?;
    Ok((s, states))
}

#[test]
fn a_clean_recording_gives_one_state_per_wrench_on_the_wrench_stamps() {
    let bytes = recording(&[WRENCH, EE, SURFACE], 50, None);
    let (s, states) = run(&bytes).unwrap();
    assert_eq!(s.wrenches, 50);
    assert_eq!(s.poses, 100);
    // The first wrench comes before the first poses (same tick, file order).
    assert_eq!(s.waiting, 1);
    assert_eq!(s.samples, 49);
    assert_eq!(states.len(), 50);
    assert_eq!(
        states[1].header.stamp.nanos() - states[0].header.stamp.nanos(),
        1_000_000
    );
    assert_eq!(s.faults, 0);
    // The recorded QoS of each input is reported; a channel without it replays the same.
    assert_eq!(
        s.input_qos,
        [
            ("/compliant_pivot/wrench", "best_effort volatile"),
            ("/compliant_pivot/ee_pose", "none recorded"),
            ("/compliant_pivot/surface_pose", "none recorded"),
        ]
        .map(|(a, b)| (a.to_string(), b.to_string()))
    );
    // The same file replayed twice gives the same numbers, bit for bit.
    let (_, again) = run(&bytes).unwrap();
    assert_eq!(states, again);
}

#[test]
fn a_missing_topic_is_named_with_the_topics_there_are() {
    let bytes = recording(&[WRENCH, EE], 5, None);
    match run(&bytes) {
        Err(e @ ReplayError::MissingTopic { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("surface pose topic /compliant_pivot/surface_pose"),
                "{text}"
            );
            assert!(
                text.contains("/compliant_pivot/ee_pose [geometry_msgs/msg/PoseStamped]"),
                "{text}"
            );
        }
        other => panic!("{other:?}"),
    }
    let none = recording(&[], 0, None);
    assert!(matches!(
        run(&none),
        Err(ReplayError::MissingTopic { what: "wrench", .. })
    ));
}

#[test]
fn an_unknown_schema_encoding_or_type_or_message_encoding_is_refused() {
    let json_schema = (WRENCH.0, WRENCH.1, "jsonschema", "cdr");
    match run(&recording(&[json_schema, EE, SURFACE], 3, None)) {
        Err(ReplayError::UnknownSchema {
            topic, encoding, ..
        }) => {
            assert_eq!(topic, WRENCH.0);
            assert_eq!(encoding, "jsonschema");
        }
        other => panic!("{other:?}"),
    }
    let wrong_type = (WRENCH.0, "geometry_msgs/msg/PoseStamped", "ros2msg", "cdr");
    let e = run(&recording(&[wrong_type, EE, SURFACE], 3, None)).unwrap_err();
    assert!(
        e.to_string()
            .contains("expected geometry_msgs/msg/WrenchStamped"),
        "{e}"
    );
    let json = (WRENCH.0, WRENCH.1, "ros2msg", "json");
    assert!(matches!(
        run(&recording(&[json, EE, SURFACE], 3, None)),
        Err(ReplayError::UnknownEncoding { .. })
    ));
    // Topics the node does not read may be anything.
    let other = ("/camera/image", "foo/msg/Bar", "protobuf", "protobuf");
    assert!(run(&recording(&[WRENCH, EE, SURFACE, other], 3, None)).is_ok());
}

#[test]
fn a_truncated_file_or_not_an_mcap_file_is_an_error_saying_so() {
    let bytes = recording(&[WRENCH, EE, SURFACE], 200, None);
    for cut in [bytes.len() / 2, bytes.len() - 10, 40] {
        match run(&bytes[..cut]) {
            Err(e @ ReplayError::Truncated { .. }) => {
                assert!(e.to_string().starts_with("truncated file"), "{e}");
            }
            other => panic!("cut at {cut}: {other:?}"),
        }
    }
    assert_eq!(
        run(b"not an mcap file at all").unwrap_err(),
        ReplayError::NotMcap
    );
}

#[test]
fn a_payload_that_does_not_decode_is_an_error_naming_topic_and_type() {
    let bad = vec![0, 1, 0, 0, 1, 2, 3];
    match run(&recording(&[WRENCH, EE, SURFACE], 2, Some(bad))) {
        Err(e @ ReplayError::Decode { .. }) => {
            let t = e.to_string();
            assert!(t.contains(WRENCH.0) && t.contains("WrenchStamped"), "{t}");
        }
        other => panic!("{other:?}"),
    }
    let xcdr2 = vec![0, 7, 0, 0, 0, 0, 0, 0];
    assert!(
        decode::<WrenchStamped>(&xcdr2)
            .unwrap_err()
            .contains("not plain CDR")
    );
}

#[test]
fn the_output_file_reads_back_with_its_schemas_and_the_csv_has_every_column() {
    let bytes = recording(&[WRENCH, EE, SURFACE], 20, None);
    let (inputs, outs) = topics();
    let cfg = Config::default();
    let dir = std::env::temp_dir().join(format!("cp_replay_test_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (out, csv) = (dir.join("out.mcap"), dir.join("out.csv"));
    let mut sinks = Sinks::new(&cfg, Some(&out), "zstd", Some(&csv), &outs).unwrap();
    replay(Cursor::new(&bytes), cfg, inputs, 0.0, &mut |c| {
        sinks.write(c)
    })
    .unwrap();
    sinks.finish().unwrap();
    let mut r = Reader::new(std::fs::File::open(&out).unwrap());
    let mut topics_seen = Vec::new();
    let mut states = 0;
    while let Some(ev) = r.next_event().unwrap() {
        match ev {
            Event::Channel(c) => {
                assert_eq!(
                    (c.message_encoding.as_str(), c.schema_encoding.as_str()),
                    ("cdr", "ros2msg")
                );
                // The node's output QoS (context::output_qos) on every channel.
                assert_eq!(
                    c.offered_qos_profiles,
                    offered_qos_profiles(&[crate::ros::context::output_qos()]),
                    "{}",
                    c.topic
                );
                assert_eq!(
                    reader::offered_qos(&c.offered_qos_profiles).unwrap(),
                    [reader::OfferedQos {
                        history: "keep_last".into(),
                        depth: 10,
                        reliability: "reliable".into(),
                        durability: "volatile".into(),
                    }]
                );
                topics_seen.push((c.topic, c.schema_name));
            }
            Event::Message(m) => {
                if r.channel(m.channel_id).unwrap().topic == outs.state {
                    let s: ContactState = decode(&m.data).unwrap();
                    assert_eq!(encode(&s).unwrap(), m.data);
                    states += 1;
                }
            }
        }
    }
    assert_eq!(states, 20);
    assert!(topics_seen.contains(&(
        "/compliant_pivot/state".into(),
        "compliant_pivot_msgs/msg/ContactState".into()
    )));
    assert_eq!(topics_seen.len(), 4);
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 21);
    assert_eq!(lines[0], csv_header());
    let n = csv_header().split(',').count();
    assert!(lines[1..].iter().all(|l| l.split(',').count() == n));
    assert_eq!(csv_row(&ContactState::default()).split(',').count(), n);
    assert!(matches!(
        McapOut::create(&dir.join("x.mcap"), "gzip"),
        Err(ReplayError::Params(_))
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn messages_are_taken_in_log_order_within_the_window() {
    // The surface pose written after the wrench but received before it.
    let mut w = mcap::WriteOptions::new()
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let mut ch = Vec::new();
    for (topic, schema, ..) in [WRENCH, EE, SURFACE] {
        let s = w.add_schema(schema, "ros2msg", b"").unwrap();
        ch.push(w.add_channel(s, topic, "cdr", &BTreeMap::new()).unwrap());
    }
    let t = 1_700_000_000_000_000_000u64;
    let stamp = Time::from_nanos(t as i64);
    let mut wrench = WrenchStamped::default();
    wrench.header.stamp = stamp;
    let put = |w: &mut mcap::Writer<Cursor<Vec<u8>>>, c: u16, log: u64, data: Vec<u8>| {
        let h = mcap::records::MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: log,
            publish_time: log,
        };
        w.write_to_known_channel(&h, &data).unwrap();
    };
    put(&mut w, ch[1], t, encode(&pose(stamp, 0.8)).unwrap());
    put(&mut w, ch[0], t + 2_000_000, encode(&wrench).unwrap());
    put(
        &mut w,
        ch[2],
        t + 1_000_000,
        encode(&pose(stamp, 0.7)).unwrap(),
    );
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let (inputs, _) = topics();
    let run_with = |window| {
        replay(
            Cursor::new(&bytes),
            Config::default(),
            inputs.clone(),
            window,
            &mut |_| Ok(()),
        )
        .unwrap()
    };
    let in_order = run_with(REORDER_WINDOW);
    assert_eq!(
        (in_order.samples, in_order.waiting, in_order.out_of_order),
        (1, 0, 0)
    );
    let file_order = run_with(0.0);
    assert_eq!(
        (
            file_order.samples,
            file_order.waiting,
            file_order.out_of_order
        ),
        (0, 1, 1)
    );
}

#[test]
fn under_use_sim_time_the_recorded_clock_is_the_nodes_clock() {
    let mut cfg = Config::default();
    cfg.set_many(&[("use_sim_time".into(), ParamValue::Bool(true))])
        .unwrap();
    let (inputs, _) = topics();
    // Without /clock in the file: named.
    let bytes = recording(&[WRENCH, EE, SURFACE], 5, None);
    let e = replay(
        Cursor::new(&bytes),
        cfg.clone(),
        inputs.clone(),
        0.0,
        &mut |_| Ok(()),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("clock (use_sim_time) topic /clock"),
        "{e}"
    );
    // Simulated time from t = 100 s, the samples stamped on it; a wrench before the first /clock is refused.
    let mut w = mcap::WriteOptions::new()
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let mut ch = Vec::new();
    for (topic, schema) in [
        ("/clock", "rosgraph_msgs/msg/Clock"),
        (WRENCH.0, WRENCH.1),
        (EE.0, EE.1),
        (SURFACE.0, SURFACE.1),
    ] {
        let s = w.add_schema(schema, "ros2msg", b"").unwrap();
        ch.push(w.add_channel(s, topic, "cdr", &BTreeMap::new()).unwrap());
    }
    let wall = 1_700_000_000_000_000_000u64;
    for k in 0..20u64 {
        let sim = Time::from_nanos(100_000_000_000 + (k * 1_000_000) as i64);
        let mut wrench = WrenchStamped::default();
        wrench.header.stamp = sim;
        let mut msgs = vec![
            (ch[2], encode(&pose(sim, 0.8)).unwrap()),
            (ch[3], encode(&pose(sim, 0.7)).unwrap()),
            (ch[1], encode(&wrench).unwrap()),
        ];
        if k > 0 {
            msgs.insert(0, (ch[0], encode(&Clock { clock: sim }).unwrap()));
        }
        for (i, (c, data)) in msgs.into_iter().enumerate() {
            let log = wall + k * 1_000_000 + i as u64;
            let h = mcap::records::MessageHeader {
                channel_id: c,
                sequence: 0,
                log_time: log,
                publish_time: log,
            };
            w.write_to_known_channel(&h, &data).unwrap();
        }
    }
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let mut stamps = Vec::new();
    let s = replay(Cursor::new(&bytes), cfg, inputs, REORDER_WINDOW, &mut |c| {
        stamps.push(c.stamp);
        Ok(())
    })
    .unwrap();
    assert_eq!(
        (s.wrenches, s.before_clock, s.samples, s.faults),
        (20, 1, 19, 0)
    );
    assert_eq!(stamps[0].sec, 100);
}

#[test]
fn offered_qos_profiles_is_rosbag2s_yaml_for_each_publisher() {
    use ros2_client::QosProfile;
    use ros2_client::qos::{Durability, History, Reliability, WhenFull};
    use std::time::Duration;
    // The node's outputs, byte for byte what rosbag2's YAML::Dump gives.
    let expected = "- history: keep_last
  depth: 10
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false";
    assert_eq!(
        offered_qos_profiles(&[crate::ros::context::output_qos()]),
        expected
    );
    // Two publishers, one best effort, transient local, keep last 5, with a deadline.
    let other = QosProfile {
        deadline: Some(Duration::from_millis(1500)),
        ..QosProfile::subscription_default()
            .durability(Durability::TransientLocal)
            .history(History::KeepLast { depth: 5 })
    };
    let reliable_all = QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Block,
        })
        .history(History::KeepAll);
    let text = offered_qos_profiles(&[other, reliable_all]);
    let v: serde_yaml::Value = serde_yaml::from_str(&text).unwrap();
    let p = v.as_sequence().unwrap();
    assert_eq!(p.len(), 2);
    let s = |i: usize, k: &str| p[i][k].as_str().unwrap().to_string();
    let n = |i: usize, k: &str, f: &str| p[i][k][f].as_u64().unwrap();
    assert_eq!(
        (s(0, "history"), p[0]["depth"].as_u64(), s(0, "reliability")),
        ("keep_last".into(), Some(5), "best_effort".into())
    );
    assert_eq!(s(0, "durability"), "transient_local");
    assert_eq!(
        (n(0, "deadline", "sec"), n(0, "deadline", "nsec")),
        (1, 500_000_000)
    );
    assert_eq!(
        (n(0, "lifespan", "sec"), n(0, "lifespan", "nsec") as u32),
        INFINITE
    );
    assert_eq!(s(0, "liveliness"), "automatic");
    assert_eq!(
        p[0]["avoid_ros_namespace_conventions"].as_bool(),
        Some(false)
    );
    assert_eq!(
        (s(1, "history"), s(1, "reliability"), s(1, "durability")),
        ("keep_all".into(), "reliable".into(), "volatile".into())
    );
    assert_eq!(offered_qos_profiles(&[]), "[]");
    assert_eq!(reader::offered_qos("[]").unwrap(), []);
}

#[test]
fn the_reader_takes_both_rosbag2_qos_forms_and_never_fails_on_them() {
    let v9 = reader::offered_qos(SENSOR_OFFER).unwrap();
    assert_eq!(
        v9,
        [reader::OfferedQos {
            history: "unknown".into(),
            depth: 0,
            reliability: "best_effort".into(),
            durability: "volatile".into(),
        }]
    );
    // Metadata version 8 and before (Humble, Iron): the rmw enum values.
    let v8 = "- history: 1\n  depth: 7\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 0\n    nsec: 0\n";
    assert_eq!(
        reader::offered_qos(v8).unwrap(),
        [reader::OfferedQos {
            history: "keep_last".into(),
            depth: 7,
            reliability: "reliable".into(),
            durability: "transient_local".into(),
        }]
    );
    assert_eq!(reader::describe_qos(""), "none recorded");
    assert_eq!(reader::describe_qos("[]"), "no publisher recorded");
    assert!(reader::describe_qos("- history: [").starts_with("unreadable"));
    assert!(reader::describe_qos("- depth: 3").contains("without history"));
    let two = format!(
        "{SENSOR_OFFER}\n{}",
        offered_qos_profiles(&[crate::ros::context::output_qos()])
    );
    assert_eq!(
        reader::describe_qos(&two),
        "best_effort volatile + reliable volatile"
    );
}
