//! Ray casting on occupancy grids. [`traversal`] is the exact cell walk every caster and the
//! mapper build on.

pub mod traversal;
