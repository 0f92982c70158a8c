//! sensormodels: probabilistic measurement models of mobile robots, p(z | x, m).
//!
//! This is the pure Rust core: no Python, no I/O of file formats. It holds the geometry of
//! range finders ([`geometry`]), the occupancy grid ([`grid`]), exact grid traversal
//! ([`raycast::traversal`]) and occupancy grid mapping with known poses ([`mapping`]).
//! Units are SI (m, rad); poses are `[x, y, theta]` with theta counter-clockwise (ROS REP-103).
//!
//! The reference for every model is Thrun, Burgard & Fox, *Probabilistic Robotics*, MIT Press
//! 2005, cited as [PR] with the table or equation.

pub mod distance;
pub mod error;
pub mod features;
pub mod geometry;
pub mod grid;
pub mod interrupt;
pub mod mapping;
pub mod matching;
pub mod models;
pub mod motion;
pub mod raycast;
pub mod resampling;
mod rows;
pub mod sonar;
pub mod special;
#[cfg(test)]
mod testing;

pub use error::{Error, Result};
pub use geometry::{Frame, Pose2};
pub use grid::{CellState, Grid};
