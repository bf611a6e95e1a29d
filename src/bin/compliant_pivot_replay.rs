//! `compliant_pivot_replay FILE.mcap [--out OUT.mcap] [--csv OUT.csv] --ros-args ...`:
//! the node's estimator on a recording, faster than real time (src/replay).

fn main() -> std::process::ExitCode {
    compliant_pivot::replay::main_with_args(std::env::args().collect())
}
