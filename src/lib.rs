//! lapmcap: logged race-car laps (MCAP) → distance-domain lap → curvature and grip-limited
//! set → g-g envelope fit (Problem 2) → minimum-lap-time energy management SOCPs
//! (Problems 1 and 3) → comparison outputs. Modules mirror that pipeline; the README's
//! "Architecture" section says where each concept lives.

mod csvtext;
pub mod curvature;
pub mod envelope;
pub mod error;
pub mod grip;
pub mod ingest;
pub mod lap;
pub mod logger;
pub mod ocp;
pub mod output;
pub mod outputs;
pub mod pipeline;
pub mod qss;
pub mod schema;
pub mod sim;
pub mod table;
pub mod track;
pub mod vehicle;

pub use error::{Error, Result};
