//! Start-up: spawn to first twist, first echo and first goal accepted, the peer already running.

use crate::Args;
use crate::clock::now_ns;
use crate::domain::reserve_domain;
use crate::peer::{Manipulate, action_client, peer};
use crate::run::{Threads, alive};
use crate::target::{Bins, Kind, Target, arm, spawn, stop};
use compliant_pivot::ros::msg::*;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

pub(crate) struct Startup {
    pub(crate) first_twist_ms: f64,
    pub(crate) first_echo_ms: f64,
    pub(crate) goal_accepted_ms: f64,
    pub(crate) refused: usize,
}

/// One start of the node with the peer already running: spawn to the first
/// twist, the first echo and the first goal accepted.
pub(crate) fn startup(args: &Args, b: &Bins) -> Result<Startup, String> {
    let domain = reserve_domain()?;
    let a = arm(Kind::Node, "/bench", b);
    let (mut peer, pubs, subs, diag) = peer(domain.id, std::slice::from_ref(&a))?;
    let client = action_client(&mut peer, a.action.as_deref().expect("node"))?;
    let th = Threads::start(std::slice::from_ref(&a), pubs, subs, diag, args.rate);
    std::thread::sleep(Duration::from_millis(200));
    let mut t = spawn(&a, domain.id, args)?;
    let outcome = first_goal(&client, &mut t);
    stop(&mut t);
    th.stop_send.store(true, Ordering::Relaxed);
    th.stop_recv.store(true, Ordering::Relaxed);
    let _ = th.send.join();
    let _ = th.recv.join();
    drop(client);
    drop(peer);
    let (accepted, refused) = outcome?;
    let ms = |ns: i64| {
        if ns == 0 {
            f64::NAN
        } else {
            (ns - t.spawned_ns) as f64 / 1e6
        }
    };
    Ok(Startup {
        first_twist_ms: ms(th.firsts.any[0].load(Ordering::Relaxed)),
        first_echo_ms: ms(th.firsts.echo[0].load(Ordering::Relaxed)),
        goal_accepted_ms: ms(accepted.unwrap_or(0)),
        refused,
    })
}

/// The goal sent until one is accepted: regulate, with an approach.
fn regulate_goal() -> ManipulateGoal {
    ManipulateGoal {
        mode: ManipulateGoal::MODE_REGULATE,
        approach: true,
        x_d: 0.0,
        theta_d: 0.0,
        f_d: -1.0,
        duration: 10.0,
    }
}

/// Send the goal every 50 ms until one is accepted, for at most 60 s, while
/// the target `t` lives: when it was accepted [ns, wall clock], and how many
/// were refused before.
fn first_goal(client: &Manipulate, t: &mut Target) -> Result<(Option<i64>, usize), String> {
    let goal = regulate_goal();
    let mut pending = Vec::new();
    let mut refused = 0;
    let mut accepted = None;
    let mut last_send: Option<Instant> = None;
    let until = Instant::now() + Duration::from_secs(60);
    while accepted.is_none() {
        if Instant::now() > until {
            return Err("no goal accepted within 60 s".to_string());
        }
        alive(std::slice::from_mut(t))?;
        if last_send.is_none_or(|l| l.elapsed() > Duration::from_millis(50)) {
            if let Ok((req, _)) = client.send_goal(goal.clone()) {
                pending.push(req);
            }
            last_send = Some(Instant::now());
        }
        while let Ok(Some((req, resp))) = client.goal_client().receive_response() {
            if !pending.contains(&req) {
                continue;
            }
            if resp.accepted {
                accepted = Some(now_ns());
            } else {
                refused += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok((accepted, refused))
}
