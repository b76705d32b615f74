//! The grip-limited set (paper eq. 64): samples where the driver is not at full throttle
//! (throttle below a threshold, since sensors saturate just below 100 %) and the car is
//! above a speed floor; and the propulsive acceleration a_p = a_long + F_d(v, γ, θ)/m that
//! places each sample in the g-g plane.

use serde::{Deserialize, Serialize};

use crate::vehicle::Vehicle;

/// Settings of the grip-limited classification.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GripOptions {
    /// A sample is grip-limited when throttle < this fraction.
    pub throttle_threshold: f64,
    /// ... and speed > this floor [m/s].
    pub min_speed_mps: f64,
}

impl Default for GripOptions {
    fn default() -> Self {
        GripOptions {
            throttle_threshold: 0.99,
            min_speed_mps: 15.0,
        }
    }
}

impl GripOptions {
    /// Whether a sample with this throttle and speed is grip-limited.
    pub fn is_grip_limited(&self, throttle: f64, v: f64) -> bool {
        throttle < self.throttle_threshold && v > self.min_speed_mps
    }
}

/// Propulsive acceleration per mass: a_p = a_long + F_d(v, γ, θ)/m.
pub fn propulsive_accel(vehicle: &Vehicle, a_long: f64, v: f64, gamma: f64, slope: f64) -> f64 {
    a_long + vehicle.drag_force(v, gamma, slope) / vehicle.chassis.mass_kg
}
