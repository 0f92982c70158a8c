//! Measurement models p(z | x, m), one room each, named after the model.

pub mod beam;
pub mod landmark;
pub mod landmark_covariance;
pub mod likelihood_field;
pub mod map_matching;
