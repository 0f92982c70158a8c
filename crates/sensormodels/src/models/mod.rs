//! Measurement models p(z | x, m), one room each, named after the model.

pub mod beam;
pub mod landmark;
pub mod likelihood_field;
