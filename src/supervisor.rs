//! The mode machine (idle -> approach -> regulate or pivot -> hold; any -> fault).

/// Operating mode; the numbers are ContactState's MODE_* constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    #[default]
    Idle = 0,
    Approach = 1,
    Regulate = 2,
    Pivot = 3,
    Hold = 4,
    Fault = 5,
}

/// What a goal asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalKind {
    Regulate,
    Pivot,
}

/// A `~/manipulate` goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    pub kind: GoalKind,
    /// Approach along the normal until contact first.
    pub approach: bool,
    pub x_d: f64,
    pub theta_d: f64,
    pub f_d: f64,
    /// Seconds of regulation or pivoting, then success.
    pub duration: f64,
}

/// How a goal ended.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalOutcome {
    pub success: bool,
    pub message: String,
}
