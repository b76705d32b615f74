//! lapmcap: logged race-car laps (MCAP) → distance-domain lap → curvature and grip-limited
//! set → g-g envelope fit (Problem 2) → minimum-lap-time energy management SOCPs
//! (Problems 1 and 3) → comparison outputs. Modules mirror that pipeline; ARCHITECTURE.md
//! at the repository root says where each concept lives.
//!
//! The stages in pipeline order: [`ingest`] (MCAP + channel map → telemetry), [`lap`]
//! (laps, the distance grid, curvature, grip-limited set), [`envelope`] (the g-g
//! envelope and its fit), [`ocp`] (Problems 1 and 3), [`study`] (all of them as one
//! call), [`outputs`] (MCAP, Rerun, summary), [`compare`] (CI verdicts on studies),
//! [`report`] (figures and an HTML page), [`batch`] (a manifest of sessions as one Parquet
//! dataset). Beside them: [`logger`] (logger files into
//! MCAP), [`sim`] (the lap simulator),
//! [`vehicle`], [`numeric`] (shared numerics), [`csvio`] (small CSV tables), [`atomic`]
//! (safe file writes), [`schema`].

pub mod atomic;
pub mod batch;
pub mod compare;
pub mod csvio;
pub mod envelope;
pub mod error;
pub mod fuzzing;
pub mod ingest;
pub mod lap;
pub mod logger;
pub mod numeric;
pub mod ocp;
pub mod outputs;
pub mod report;
pub mod schema;
pub mod sim;
pub mod study;
pub mod vehicle;

pub use error::{Error, Result};
