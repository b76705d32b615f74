//! Shared numerics, one place each: interpolation ([`interp`]: on sorted abscissae, on
//! time series, on a periodic lap), Gaussian smoothing, periodic over distance or of a
//! uniform series ([`smooth`]), the closed path of a heading profile and heading
//! unwrapping ([`path`]), quantiles, local linear and quadratic slopes
//! and small least-squares fits ([`stats`]) and the seeded random generator of the
//! simulator and the synthetic test data ([`rng`]). Pure functions, no
//! I/O; every stage of the pipeline calls these instead of writing its own.

pub mod interp;
pub mod path;
pub mod rng;
pub mod smooth;
pub mod stats;
