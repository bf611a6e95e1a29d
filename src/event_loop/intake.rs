//! The inputs of the loop: `/clock`, the poses (topics or TF) and the wrench
//! samples, each wrench through the per-sample path (`cycle`).

use super::*;
use crate::sync::Stream;

/// Poll period of the wait for a simulation step's clock and poses.
const SYNC_POLL: Duration = Duration::from_micros(50);
/// In real time, the poses are drained after a wrench only if they were not
/// for this long: their own readiness events drain them, and a notification
/// lost under load leaves them at most this much staler (the empty takes
/// after every wrench cost a third of the node's own time per sample).
const POSE_SWEEP: Duration = Duration::from_millis(5);

impl Runtime {
    // --- inputs --------------------------------------------------------------------------

    /// The node's time now, as a stamp (zero under simulated time before the first /clock).
    pub(super) fn stamp_now(&self) -> Time {
        self.clock.now().map(NodeTime::msg).unwrap_or_default()
    }

    pub(super) fn drain_clock(&mut self) {
        let Some(sub) = self.ep().clock.as_ref() else {
            return;
        };
        let mut last = None;
        for _ in 0..MAX_TAKE {
            match sub.take() {
                Ok(Some((m, _))) => last = Some(m.clock),
                _ => break,
            }
        }
        if let Some(t) = last {
            self.clock.on_clock(t);
            self.sync.seen(Stream::Clock, t.nanos());
        }
    }

    /// Under simulated time before the first /clock: nothing is published but
    /// this, once a second (wall clock), and a log line.
    pub(super) fn waiting_for_clock(&mut self) {
        let wall = Instant::now();
        if self
            .clock_wait_reported
            .is_some_and(|t| wall.saturating_duration_since(t) < Duration::from_secs(1))
        {
            return;
        }
        self.clock_wait_reported = Some(wall);
        let why = format!("use_sim_time: waiting for {}", self.topics.clock);
        if self.throttle.ready("clock", wall) {
            info!(target: "compliant_pivot", "{why}; publishing nothing until it comes");
        }
        let msg = diagnostics::waiting(&self.names.fqn(), &self.cfg().frames.sensor, &why);
        if self.ep().diagnostics.publish(msg).is_err() {
            self.counters.dropped_writes += 1;
        }
    }

    pub(super) fn drain_poses(&mut self) {
        // Before the first /clock, poses keep time zero (a /tf_static must not be lost).
        let now = self.clock.now().unwrap_or_default();
        let wall = Instant::now();
        self.poses_drained = wall;
        let mut outs = std::mem::take(&mut self.outs);
        let Runtime {
            ep,
            core,
            throttle,
            sync,
            ..
        } = self;
        let ep = ep.as_ref().expect("endpoints");
        for (is_ee, sub) in [(true, &ep.ee_pose), (false, &ep.surface_pose)] {
            let Some(sub) = sub else { continue };
            let (stream, key) = if is_ee {
                (Stream::EePose, "ee_reject")
            } else {
                (Stream::SurfacePose, "surface_reject")
            };
            for _ in 0..MAX_TAKE {
                match sub.take() {
                    Ok(Some((m, _))) => {
                        sync.seen(stream, m.header.stamp.nanos());
                        if let Err(why) = core.on_pose(is_ee, &m, now, &mut outs)
                            && throttle.ready(key, wall)
                        {
                            warn!(target: "compliant_pivot", "ignoring a pose message: {why}");
                        }
                    }
                    Ok(None) => break,
                    Err(e) => {
                        debug!(target: "compliant_pivot", "pose read error: {e:?}");
                        break;
                    }
                }
            }
        }
        drain_tf(ep, core, throttle, now, wall, &mut outs);
        self.publish(&mut outs);
        self.outs = outs;
    }

    pub(super) fn drain_wrench(&mut self) {
        for _ in 0..MAX_TAKE {
            let m = match self.ep().wrench.take() {
                Ok(Some((m, _))) => m,
                Ok(None) => break,
                Err(e) => {
                    self.core.wrench_refused(format!("{e:?}"));
                    break;
                }
            };
            // Under simulated time the clock and the poses are read after the
            // wrench is taken, woken or not: whatever a peer published before
            // this wrench is in their queues by now (a lock-step simulation
            // publishes /clock and the poses of a step before its wrench). In
            // real time their own events drain them, and a sweep here after
            // POSE_SWEEP without one keeps a readiness notification lost
            // under load from leaving them stale.
            let taken = Instant::now();
            self.phases.taken(taken, m.header.stamp.nanos());
            if self.clock.is_sim()
                || taken.saturating_duration_since(self.poses_drained) >= POSE_SWEEP
            {
                self.drain_clock();
                self.drain_poses();
            }
            let waited = self.await_step(m.header.stamp.nanos());
            match self.clock.now() {
                Some(now) => {
                    // Timed to its twist's write (emit), the wait for a
                    // simulated step left out.
                    self.sample_taken = taken.checked_add(waited);
                    self.phases.step_starts();
                    self.on_wrench(m, now);
                    self.sample_taken = None;
                }
                None => self.core.wrench_refused("before the first /clock".into()),
            }
        }
    }

    /// Under simulated time, hold the wrench stamped `t` [ns] until the
    /// `/clock` tick and the poses due at its stamp are in (crate::sync), at
    /// most `timeouts.sim_sync` of wall time: the simulator is waiting for
    /// this sample's twist, so nothing else is kept waiting by it. Returns
    /// the time it waited.
    fn await_step(&mut self, t: i64) -> Duration {
        let bound = self.cfg().timeouts.sim_sync;
        if !self.clock.is_sim() || bound <= 0.0 {
            return Duration::ZERO;
        }
        if self.sync.pending(t).is_none() {
            self.sync.settled();
            return Duration::ZERO;
        }
        let start = Instant::now();
        let deadline = start + Duration::from_secs_f64(bound);
        loop {
            std::thread::sleep(SYNC_POLL);
            self.drain_clock();
            self.drain_poses();
            if self.sync.pending(t).is_none() {
                self.sync.settled();
                return start.elapsed();
            }
            if Instant::now() >= deadline {
                let waited = self.sync.pending(t).map_or("", |s| s.label());
                for s in self.sync.timed_out(t) {
                    info!(
                        target: "compliant_pivot",
                        "use_sim_time: {} is not stamped on the wrench's steps; not waiting for it any more",
                        s.label()
                    );
                }
                if self.throttle.ready("sim_sync", Instant::now()) {
                    warn!(
                        target: "compliant_pivot",
                        "use_sim_time: the {waited} of the wrench's step did not come within timeouts.sim_sync ({bound} s of wall time); going on without it"
                    );
                }
                return start.elapsed();
            }
        }
    }

    pub(super) fn on_wrench(&mut self, w: WrenchStamped, now: NodeTime) {
        let mut outs = std::mem::take(&mut self.outs);
        match self.core.on_wrench(&w, now, &mut outs) {
            Formed::Waiting(why) if self.throttle.ready("waiting", Instant::now()) => {
                info!(target: "compliant_pivot", "waiting for inputs: {why}");
            }
            _ => {}
        }
        self.publish(&mut outs);
        self.outs = outs;
    }
}

/// The TF messages (`/tf`, then `/tf_static`) into the core, at `now`
/// (`wall`: the throttle's time), its outputs into `outs`.
fn drain_tf(
    ep: &Endpoints,
    core: &mut NodeCore,
    throttle: &mut Throttle,
    now: NodeTime,
    wall: Instant,
    outs: &mut Vec<Out>,
) {
    for (is_static, sub) in [(false, &ep.tf), (true, &ep.tf_static)] {
        let Some(sub) = sub else { continue };
        for _ in 0..MAX_TAKE {
            match sub.take() {
                Ok(Some((m, _))) => {
                    if let Err(why) = core.on_tf(m, is_static, now, outs)
                        && throttle.ready("tf_reject", wall)
                    {
                        warn!(target: "compliant_pivot", "ignoring a {why}");
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    debug!(target: "compliant_pivot", "tf read error: {e:?}");
                    break;
                }
            }
        }
    }
}
