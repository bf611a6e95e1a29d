//! The `compliant_pivot` ROS 2 node. See `compliant_pivot --help` and
//! docs/design.md §8 for its interface.

fn main() -> std::process::ExitCode {
    compliant_pivot::cli::main_with_args(std::env::args().collect())
}
