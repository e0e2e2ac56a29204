//! Bounds every test shares.

/// A grasp force above this crushes the box: 3× the nominal grasp force of the
/// shipped two-arm scenarios (31.8 N with the 20 N squeeze and the box's weight),
/// asserted by every test whatever the machine.
pub const CRUSHED_N: f64 = 100.0;
