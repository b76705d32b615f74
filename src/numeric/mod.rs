//! Shared numerics, one place each: interpolation ([`interp`]: on sorted abscissae, on
//! time series, on a periodic lap), periodic Gaussian smoothing over distance
//! ([`smooth`]), the closed path of a heading profile ([`path`]), quantiles, local slopes
//! and small least-squares fits ([`stats`]) and the seeded random generator of the
//! simulator and the synthetic test data ([`rng`]). Pure functions, no
//! I/O; every stage of the pipeline calls these instead of writing its own.

pub mod interp;
pub mod path;
pub mod rng;
pub mod smooth;
pub mod stats;
