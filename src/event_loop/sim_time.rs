//! `use_sim_time` set at run time, as rclcpp's TimeSource takes it: the
//! node's clock switches to `/clock` (subscribed with rclcpp's ClockQoS,
//! best effort, keep last 1) or back to the system clock (the `/clock`
//! subscription is dropped). Refused during a goal or a tare (parameters.rs):
//! a controller's clock must not jump under a goal. Every time the node
//! kept is of the old clock, so the switch starts them again
//! (`NodeCore::clock_switched`): until the first `/clock` the node behaves as
//! when started with `use_sim_time`, publishing nothing but the "waiting for
//! /clock" diagnostics.

use super::*;
use crate::ros::context::{name, sensor_qos};
use ros2_client::MessageTypeName;
use ros2_client::dds::rustdds::mio1::Interest;

impl Runtime {
    /// `use_sim_time` was set (it is in the configuration already): switch
    /// the clock if the value changed.
    pub(super) fn use_sim_time_set(&mut self) {
        let sim = self.cfg().general.use_sim_time;
        if sim == self.clock.is_sim() {
            return;
        }
        if let Err(e) = self.clock_subscription(sim) {
            // The node stays on the clock it is told, and says what it waits for.
            error!(target: "compliant_pivot", "use_sim_time: {e}");
        }
        self.clock = Clock::new(sim);
        let now = self.clock.now().unwrap_or_default();
        self.core.clock_switched(now);
        self.diag_window_start = now;
        self.sync = StampSync::default();
        self.clock_wait_reported = None;
        if sim {
            info!(target: "compliant_pivot", "use_sim_time: true: the node's time is {}'s from its first message; inputs forgotten", self.topics.clock);
        } else {
            info!(target: "compliant_pivot", "use_sim_time: false: the node's time is the system clock's; inputs forgotten");
        }
    }

    /// Subscribe to `/clock` (registered on the poll) or drop the subscription.
    fn clock_subscription(&mut self, sim: bool) -> Result<(), String> {
        let ep = self.ep.as_mut().expect("endpoints");
        if !sim {
            if let Some(mut sub) = ep.clock.take() {
                drop(self.poll.registry().deregister(&mut sub));
            }
            return Ok(());
        }
        if ep.clock.is_some() {
            return Ok(());
        }
        let node = self.node.as_mut().expect("node");
        let clock = &self.topics.clock;
        let qos = sensor_qos(1);
        let topic = node
            .create_topic(
                &name(clock)?,
                MessageTypeName::new("rosgraph_msgs", "Clock"),
                &qos,
            )
            .map_err(|e| format!("topic {clock}: {e:?}"))?;
        let mut sub = node
            .create_subscription::<crate::ros::msg::Clock>(&topic, Some(qos))
            .map_err(|e| format!("subscription {clock}: {e:?}"))?;
        self.poll
            .registry()
            .register(&mut sub, T_CLOCK, Interest::READABLE)
            .map_err(|e| format!("registering {clock}: {e}"))?;
        ep.clock = Some(sub);
        Ok(())
    }
}
