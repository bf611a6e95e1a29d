//! The `compliant_pivot` ROS 2 node. See `compliant_pivot --help` and
//! docs/design.md §8 for its interface.

/// `--features count-alloc`: every allocation counted (compliant_pivot::instrument::alloc_count).
#[cfg(feature = "count-alloc")]
#[global_allocator]
static ALLOC: compliant_pivot::instrument::alloc_count::Counting =
    compliant_pivot::instrument::alloc_count::Counting;

fn main() -> std::process::ExitCode {
    compliant_pivot::cli::main_with_args(std::env::args().collect())
}
