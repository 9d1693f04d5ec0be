//! Trajectory reader (to be written).
