//! Motion models p(x_t | u_t, x_t-1), [PR] chapter 5: odometry and velocity, with the noise
//! draw they share.

pub mod noise;
pub mod odometry;
pub mod velocity;
