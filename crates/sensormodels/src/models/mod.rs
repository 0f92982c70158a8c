//! Measurement models p(z | x, m), one room each, named after the model.

pub mod beam;
pub mod likelihood_field;
