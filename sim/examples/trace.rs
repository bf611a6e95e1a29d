//! The physics stepped by a script, for the equivalence test with the
//! Python mock (tests/python/test_sim_equivalence.py).
//!
//! cargo run -p compliant_pivot_sim --example trace -- PARAMS.yaml < SCRIPT
//!
//! PARAMS.yaml: the `physics:` mapping of `mock_pr2.py --print-config` (or
//! a file holding it under `physics:`). SCRIPT: one step a line, `dt vx vy
//! vz wx wy wz base|ee`. Output: one line a step (the state after the
//! initial pose first): in_contact x_c theta_c f_c k_s x_e y_e theta_e
//! deflection, the ee position and quaternion, then the true and the noisy
//! reading, every number in Rust's shortest round-trip form.

use compliant_pivot_sim::{Physics, PhysicsParams, TwistFrame};
use std::io::{BufRead, Write};

fn line(s: &Physics) -> String {
    let t = s.true_state();
    let (p, q) = s.ee_pose();
    let mut v = vec![
        f64::from(u8::from(t.in_contact)),
        t.x_c,
        t.theta_c,
        t.f_c,
        t.k_s,
        t.x_e,
        t.y_e,
        t.theta_e,
        t.deflection,
    ];
    v.extend(p);
    v.extend(q);
    v.extend(s.sensor_wrench(false));
    v.extend(s.sensor_wrench(true));
    v.iter()
        .map(|x| format!("{x:?}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn main() -> Result<(), String> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: trace PARAMS.yaml < SCRIPT")?;
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{path}: {e}"))?;
    let doc: serde_yaml::Value = serde_yaml::from_str(&text).map_err(|e| e.to_string())?;
    let phys = doc.get("physics").cloned().unwrap_or(doc);
    let params: PhysicsParams = serde_yaml::from_value(phys).map_err(|e| format!("{path}: {e}"))?;
    let mut sim = Physics::new(params)?;
    let out = std::io::stdout();
    let mut out = out.lock();
    writeln!(out, "{}", line(&sim)).map_err(|e| e.to_string())?;
    for l in std::io::stdin().lock().lines() {
        let l = l.map_err(|e| e.to_string())?;
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.len() != 8 {
            return Err(format!(
                "script line '{l}': dt, six twist components, base|ee"
            ));
        }
        let num = |s: &str| s.parse::<f64>().map_err(|e| format!("'{s}': {e}"));
        let dt = num(f[0])?;
        let mut tw = [0.0; 6];
        for (i, s) in f[1..7].iter().enumerate() {
            tw[i] = num(s)?;
        }
        let frame = if f[7] == "ee" {
            TwistFrame::Ee
        } else {
            TwistFrame::Base
        };
        sim.step(dt, tw, frame);
        writeln!(out, "{}", line(&sim)).map_err(|e| e.to_string())?;
    }
    Ok(())
}
