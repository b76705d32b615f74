//! lapmcap: logged race-car laps (MCAP) → distance-domain lap → curvature and grip-limited
//! set → g-g envelope fit (Problem 2) → minimum-lap-time energy management SOCPs
//! (Problems 1 and 3) → comparison outputs. Modules mirror that pipeline; see
//! ARCHITECTURE in the README for where each concept lives.

pub mod envelope;
pub mod error;
pub mod ocp;
pub mod qss;
pub mod track;
pub mod vehicle;

pub use error::{Error, Result};
