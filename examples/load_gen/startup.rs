//! Start-up: spawn to first twist, first echo and first goal accepted, the peer already running.

use crate::Args;
use crate::clock::now_ns;
use crate::domain::reserve_domain;
use crate::feeder::{Turns, sender};
use crate::peer::{action_client, peer};
use crate::receiver::{Firsts, receiver};
use crate::run::alive;
use crate::target::{Bins, Kind, arm, spawn, stop};
use compliant_pivot::ros::msg::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::time::{Duration, Instant};

pub(crate) struct Startup {
    pub(crate) first_twist_ms: f64,
    pub(crate) first_echo_ms: f64,
    pub(crate) goal_accepted_ms: f64,
    pub(crate) refused: usize,
}

pub(crate) fn startup(args: &Args, b: &Bins) -> Result<Startup, String> {
    let domain = reserve_domain()?;
    let a = arm(Kind::Node, "/bench", b);
    let (mut peer, pubs, subs, diag) = peer(domain.id, std::slice::from_ref(&a))?;
    let client = action_client(&mut peer, a.action.as_deref().expect("node"))?;
    let stop_send = Arc::new(AtomicBool::new(false));
    let stop_recv = Arc::new(AtomicBool::new(false));
    let firsts = Arc::new(Firsts {
        any: vec![AtomicI64::new(0)],
        echo: vec![AtomicI64::new(0)],
    });
    let rate = args.rate;
    let s = stop_send.clone();
    let send = std::thread::spawn(move || sender(vec![pubs], rate, Turns::One, s));
    let (f, s) = (firsts.clone(), stop_recv.clone());
    let wrenches = vec![a.wrench.clone()];
    let recv = std::thread::spawn(move || receiver(subs, diag, wrenches, f, s));
    std::thread::sleep(Duration::from_millis(200));
    let mut t = spawn(&a, domain.id, args)?;
    let goal = ManipulateGoal {
        mode: ManipulateGoal::MODE_REGULATE,
        approach: true,
        x_d: 0.0,
        theta_d: 0.0,
        f_d: -1.0,
        duration: 10.0,
    };
    let mut pending = Vec::new();
    let mut refused = 0;
    let mut accepted = None;
    let mut last_send: Option<Instant> = None;
    let until = Instant::now() + Duration::from_secs(60);
    let mut outcome = Ok(());
    while accepted.is_none() {
        if Instant::now() > until {
            outcome = Err("no goal accepted within 60 s".to_string());
            break;
        }
        if let Err(e) = alive(std::slice::from_mut(&mut t)) {
            outcome = Err(e);
            break;
        }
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
    stop(&mut t);
    stop_send.store(true, Ordering::Relaxed);
    stop_recv.store(true, Ordering::Relaxed);
    let _ = send.join();
    let _ = recv.join();
    drop(client);
    drop(peer);
    outcome?;
    let ms = |ns: i64| {
        if ns == 0 {
            f64::NAN
        } else {
            (ns - t.spawned_ns) as f64 / 1e6
        }
    };
    Ok(Startup {
        first_twist_ms: ms(firsts.any[0].load(Ordering::Relaxed)),
        first_echo_ms: ms(firsts.echo[0].load(Ordering::Relaxed)),
        goal_accepted_ms: ms(accepted.unwrap_or(0)),
        refused,
    })
}
