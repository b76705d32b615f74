//! One lap, from time-domain telemetry to the distance grid: the line crossings
//! ([`timing`]); distance s = ∫v dt, lap segmentation, classification and selection
//! ([`segment`]); the grid and closed-lap
//! profiles the optimal-control problems take ([`profile`]); the path curvature γ(s)
//! ([`curvature`]); the longitudinal acceleration of the g-g plane ([`accel`]); the
//! grip-limited set and the propulsive acceleration ([`grip`]); and the distance-domain
//! lap table that carries all of them ([`table`]).

pub mod accel;
pub mod curvature;
pub mod grip;
pub mod profile;
pub mod quality;
pub mod segment;
pub mod table;
pub mod timing;

pub use accel::{AccelLongReport, AccelLongSource};
pub use curvature::{CurvatureOptions, CurvatureReport, CurvatureSource, HeadingClosure};
pub use grip::{GripOptions, GripReport, GripRule};
pub use profile::{grid, GridProfile};
pub use segment::{LapInfo, LapKind, LapSamples};
pub use table::{LapTable, TableOptions};
pub use timing::{LapTiming, TimingSource};
