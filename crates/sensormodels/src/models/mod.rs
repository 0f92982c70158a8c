//! Measurement models p(z | x, m), one file each, named after the model.

pub mod beam;
pub mod beam_em;
pub mod beam_table;
pub mod likelihood_field;
pub mod motion_noise;
pub mod motion_odometry;
pub mod motion_velocity;
