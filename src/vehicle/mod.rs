//! Vehicle parameter sets: TOML files with the keys of `fixtures/vehicles/*.toml`
//! (chassis, power unit, per-lap energy targets). The F1 hybrid set is built in as the
//! default. Unknown or missing keys are errors naming the file and the key. [`identify`]
//! estimates a simple-power-unit car from its own log.

pub mod identify;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Standard gravity [m/s²].
pub const G: f64 = 9.81;

const BUILTIN_F1: &str = include_str!("../../fixtures/vehicles/f1-hybrid.toml");
const BUILTIN_GT: &str = include_str!("../../fixtures/vehicles/simple-gt.toml");

/// A complete vehicle description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    pub name: String,
    pub chassis: Chassis,
    pub powertrain: Powertrain,
    /// Per-lap energy targets (required for the f1-hybrid power unit).
    pub targets: Option<Targets>,
}

/// Mass, aerodynamic drag and rolling resistance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Chassis {
    pub mass_kg: f64,
    /// c_d0 in F_aero = (c_d0 + c_d1·|γ|)·v².
    pub drag_c0_ns2pm2: f64,
    /// c_d1 in F_aero = (c_d0 + c_d1·|γ|)·v².
    pub drag_c1_ns2pm: f64,
    /// c_roll.
    pub roll_coeff: f64,
    /// c_s: share of the power-unit force that reaches the road.
    pub wheel_slip_coeff: f64,
}

/// The power-unit model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", deny_unknown_fields)]
pub enum Powertrain {
    /// Paper eq. 40: P_min ≤ P ≤ P_max at the wheels.
    #[serde(rename = "simple")]
    Simple { power_max_w: f64, power_min_w: f64 },
    /// Paper eqs. 41–62: engine, MGU-K, MGU-H, battery.
    #[serde(rename = "f1-hybrid")]
    F1Hybrid(F1Hybrid),
}

/// Which power-unit model a [`Powertrain`] is, serialised as its TOML `kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PowertrainKind {
    #[serde(rename = "simple")]
    Simple,
    #[serde(rename = "f1-hybrid")]
    F1Hybrid,
}

impl std::fmt::Display for PowertrainKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PowertrainKind::Simple => "simple",
            PowertrainKind::F1Hybrid => "f1-hybrid",
        })
    }
}

impl Powertrain {
    /// The model's kind.
    pub fn kind(&self) -> PowertrainKind {
        match self {
            Powertrain::Simple { .. } => PowertrainKind::Simple,
            Powertrain::F1Hybrid(_) => PowertrainKind::F1Hybrid,
        }
    }
}

/// Parameters of the hybrid F1 power unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct F1Hybrid {
    pub fuel_flow_max_kgps: f64,
    pub fuel_lhv_jpkg: f64,
    pub willans_eff: f64,
    pub engine_drag_w: f64,
    pub mguh_eff: f64,
    pub mguk_power_max_w: f64,
    pub mguk_loss_coeff_pw: f64,
    pub mguh_loss_coeff_pw: f64,
    pub batt_loss_coeff_pw: f64,
    pub aux_power_w: f64,
    pub mguk_deploy_max_j: f64,
    pub mguk_recover_max_j: f64,
    pub batt_energy_init_j: f64,
    pub batt_energy_min_j: f64,
    pub batt_energy_max_j: f64,
}

/// Per-lap energy targets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Targets {
    /// E_f,target: fuel energy allowed per lap [J].
    pub fuel_energy_j: f64,
    /// ΔE_b,target: required net battery charge over the lap [J].
    pub batt_delta_j: f64,
}

impl Vehicle {
    /// The built-in F1 hybrid reference car (the default vehicle).
    pub fn f1_hybrid() -> Vehicle {
        Self::parse(BUILTIN_F1, Path::new("<built-in f1-hybrid>"))
            .unwrap_or_else(|e| unreachable!("built-in vehicle is valid: {e}"))
    }

    /// The built-in GT car with the simple power unit.
    pub fn simple_gt() -> Vehicle {
        Self::parse(BUILTIN_GT, Path::new("<built-in simple-gt>"))
            .unwrap_or_else(|e| unreachable!("built-in vehicle is valid: {e}"))
    }

    /// Reads and validates a vehicle TOML file.
    pub fn from_file(path: &Path) -> Result<Vehicle> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, path)
    }

    /// Parses and validates vehicle TOML text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Vehicle> {
        let v: Vehicle = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            Error::input(path, "vehicle", msg)
        })?;
        v.validate(path)?;
        Ok(v)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        let c = &self.chassis;
        let pos = |name: &str, x: f64| -> Result<()> {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(Error::input(path, name, format!("must be > 0, got {x}")))
            }
        };
        let nonneg = |name: &str, x: f64| -> Result<()> {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err(Error::input(path, name, format!("must be >= 0, got {x}")))
            }
        };
        pos("chassis.mass_kg", c.mass_kg)?;
        nonneg("chassis.drag_c0_ns2pm2", c.drag_c0_ns2pm2)?;
        nonneg("chassis.drag_c1_ns2pm", c.drag_c1_ns2pm)?;
        nonneg("chassis.roll_coeff", c.roll_coeff)?;
        pos("chassis.wheel_slip_coeff", c.wheel_slip_coeff)?;
        match &self.powertrain {
            Powertrain::Simple {
                power_max_w,
                power_min_w,
            } => {
                pos("powertrain.power_max_w", *power_max_w)?;
                if !power_min_w.is_finite() || *power_min_w > *power_max_w {
                    return Err(Error::input(
                        path,
                        "powertrain.power_min_w",
                        "must be finite and <= power_max_w",
                    ));
                }
            }
            Powertrain::F1Hybrid(p) => {
                pos("powertrain.fuel_flow_max_kgps", p.fuel_flow_max_kgps)?;
                pos("powertrain.fuel_lhv_jpkg", p.fuel_lhv_jpkg)?;
                pos("powertrain.willans_eff", p.willans_eff)?;
                nonneg("powertrain.engine_drag_w", p.engine_drag_w)?;
                nonneg("powertrain.mguh_eff", p.mguh_eff)?;
                pos("powertrain.mguk_power_max_w", p.mguk_power_max_w)?;
                nonneg("powertrain.mguk_loss_coeff_pw", p.mguk_loss_coeff_pw)?;
                nonneg("powertrain.mguh_loss_coeff_pw", p.mguh_loss_coeff_pw)?;
                nonneg("powertrain.batt_loss_coeff_pw", p.batt_loss_coeff_pw)?;
                nonneg("powertrain.aux_power_w", p.aux_power_w)?;
                nonneg("powertrain.mguk_deploy_max_j", p.mguk_deploy_max_j)?;
                nonneg("powertrain.mguk_recover_max_j", p.mguk_recover_max_j)?;
                nonneg("powertrain.batt_energy_min_j", p.batt_energy_min_j)?;
                if !(p.batt_energy_min_j <= p.batt_energy_init_j
                    && p.batt_energy_init_j <= p.batt_energy_max_j)
                {
                    return Err(Error::input(
                        path,
                        "powertrain.batt_energy_init_j",
                        "must lie within [batt_energy_min_j, batt_energy_max_j]",
                    ));
                }
                match &self.targets {
                    None => {
                        return Err(Error::input(
                            path,
                            "targets",
                            "missing section [targets] (required for kind = \"f1-hybrid\")",
                        ))
                    }
                    Some(t) => {
                        pos("targets.fuel_energy_j", t.fuel_energy_j)?;
                        if !t.batt_delta_j.is_finite() {
                            return Err(Error::input(
                                path,
                                "targets.batt_delta_j",
                                "must be finite",
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Peak power at the wheels used for simulation and for a_p bounds [W]:
    /// P_max for the simple unit; engine at full fuel flow plus MGU-K for the hybrid.
    pub fn peak_power_w(&self) -> f64 {
        match &self.powertrain {
            Powertrain::Simple { power_max_w, .. } => *power_max_w,
            Powertrain::F1Hybrid(p) => {
                p.willans_eff * p.fuel_lhv_jpkg * p.fuel_flow_max_kgps - p.engine_drag_w
                    + p.mguk_power_max_w
            }
        }
    }

    /// Resistance force F_d(v, γ, θ) [N] of DESIGN.md:
    /// (c_d0 + c_d1·|γ|)·v² + m·g·sin θ + c_roll·m·g·cos θ.
    pub fn drag_force(&self, v: f64, gamma: f64, slope: f64) -> f64 {
        let c = &self.chassis;
        (c.drag_c0_ns2pm2 + c.drag_c1_ns2pm * gamma.abs()) * v * v
            + c.mass_kg * G * slope.sin()
            + c.roll_coeff * c.mass_kg * G * slope.cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_parse() {
        let f1 = Vehicle::f1_hybrid();
        assert_eq!(f1.chassis.mass_kg, 800.0);
        assert!(matches!(f1.powertrain, Powertrain::F1Hybrid(_)));
        let gt = Vehicle::simple_gt();
        assert!(
            matches!(gt.powertrain, Powertrain::Simple { power_max_w, .. } if power_max_w == 400e3)
        );
    }

    #[test]
    fn unknown_key_is_an_error() {
        let text = BUILTIN_GT.replace("roll_coeff", "rol_coeff");
        let e = Vehicle::parse(&text, Path::new("x.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.toml") && e.contains("rol_coeff"), "{e}");
    }

    #[test]
    fn missing_key_is_an_error() {
        let text = BUILTIN_F1.replace("mguh_eff = 0.03", "");
        let e = Vehicle::parse(&text, Path::new("y.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("y.toml") && e.contains("mguh_eff"), "{e}");
    }

    #[test]
    fn drag_matches_hand_value() {
        let f1 = Vehicle::f1_hybrid();
        // 1.0·80² + 0.015·800·9.81 on the flat, no curvature.
        let f = f1.drag_force(80.0, 0.0, 0.0);
        assert!((f - (6400.0 + 0.015 * 800.0 * 9.81)).abs() < 1e-9);
    }
}
