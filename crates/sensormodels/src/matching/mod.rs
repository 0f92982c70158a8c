//! Scan matching on the likelihood field: a correlative search with branch and bound, then
//! Gauss-Newton refinement on the interpolated field. One file per method.

pub mod correlative;
pub mod gauss_newton;
