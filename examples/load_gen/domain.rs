//! Private ROS domains: a domain id reserved for a run with a lock file.

use crate::clock::now_ns;
use std::fs::File;

/// A ROS domain id held for a run: an exclusive lock on
/// `$TMPDIR/compliant_pivot_domains/<id>.lock`, as `cp_ros.env.reserved_domain`
/// takes it (released when dropped).
pub(crate) struct Domain {
    pub(crate) id: u16,
    _lock: File,
}

pub(crate) fn reserve_domain() -> Result<Domain, String> {
    let dir = std::env::temp_dir().join("compliant_pivot_domains");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    // Ids 1..=101 (the DDS ports of higher ones fall in the ephemeral range),
    // from a start that differs between processes.
    let start = (std::process::id() as u64 ^ now_ns() as u64) % 101;
    for k in 0..101u64 {
        let id = ((start + k) % 101 + 1) as u16;
        let f = File::create(dir.join(format!("{id}.lock"))).map_err(|e| e.to_string())?;
        use std::os::fd::AsRawFd;
        // SAFETY: a valid open descriptor.
        if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
            return Ok(Domain { id, _lock: f });
        }
    }
    Err("no free ROS_DOMAIN_ID in 1..101".into())
}
