//! The document of `lapmcap plan --json` read back (`lapmcap report --plan PLAN.json`, and
//! the recording of `plan --out DIR`): [`PlanDocument`], every key the report and the
//! recording show, each checked for its type so that a file that is not a plan document
//! is refused in one line naming the file and the field (`laps[2].fuel_mj`, say).
//! [`PlanDocument::of`] reads a [`PlanReport`] through the same path, so the report of a
//! plan and its recording show the same numbers whether the plan was just run or read
//! from its file.

use std::path::Path;

use serde_json::{Map, Value};

use super::plan::{PlanReport, PLAN_SCHEMA_VERSION};
use crate::envelope::Envelope;
use crate::error::{Error, Result};

/// One lap of a plan document (the keys of `laps[i]`).
#[derive(Debug, Clone, PartialEq)]
pub struct LapDoc {
    pub lap: usize,
    pub fuel_mj: f64,
    pub fuel_used_mj: f64,
    pub battery_start_mj: f64,
    pub battery_delta_mj: f64,
    pub battery_end_mj: f64,
    pub mass_kg: f64,
    pub fuel_on_board_kg: f64,
    pub kappa: f64,
    pub lap_time_s: f64,
    pub dt_dfuel_s_per_mj: f64,
    pub dt_dbattery_s_per_mj: f64,
    pub dt_dbattery_start_s_per_mj: f64,
    pub dt_dmass_s_per_kg: f64,
    pub fuel_value_s_per_mj: f64,
    pub battery_value_s_per_mj: f64,
    pub deploy_mj: f64,
    pub recover_mj: f64,
    pub battery_low_mj: f64,
    pub battery_high_mj: f64,
    pub binding: Vec<String>,
    pub status: String,
    pub tight: bool,
    pub max_relaxation_gap: f64,
}

/// One outer iteration of a plan document (`iterations[i]`).
#[derive(Debug, Clone, PartialEq)]
pub struct IterationDoc {
    pub iteration: usize,
    /// "blocks" or "laps" (since 1.1; absent: "laps").
    pub stage: String,
    pub race_time_s: Option<f64>,
    pub predicted_s: f64,
    pub accepted: bool,
    pub box_fuel_mj: f64,
    pub box_battery_mj: f64,
}

/// The monolithic check of a plan document (`monolithic`).
#[derive(Debug, Clone, PartialEq)]
pub struct MonolithicDoc {
    pub race_time_s: f64,
    pub difference_s: f64,
    pub difference_rel: f64,
    pub status: String,
    pub n_variables: usize,
    pub n_constraints: usize,
    pub solve_time_s: f64,
    pub max_gap_5_13: f64,
    /// The monolithic race's lap times [s].
    pub lap_time_s: Vec<f64>,
}

/// A plan document, as the report and the recording show it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanDocument {
    pub schema_version: String,
    pub input: String,
    pub vehicle: String,
    pub envelope: Envelope,
    pub envelope_source: String,
    pub ds_m: f64,
    pub n_nodes: usize,
    pub lap_length_m: f64,
    pub race_laps: usize,
    pub fuel_total_mj: f64,
    pub battery_start_mj: f64,
    pub battery_end_min_mj: f64,
    /// The car's battery bounds [MJ] (schema 1.1; `None` in a 1.0 document).
    pub battery_min_mj: Option<f64>,
    pub battery_max_mj: Option<f64>,
    /// The car's per-lap MGU-K deploy and recover caps [MJ] (schema 1.1).
    pub mguk_deploy_max_mj: Option<f64>,
    pub mguk_recover_max_mj: Option<f64>,
    pub fuel_mass: bool,
    pub dry_mass_kg: f64,
    pub fuel_lhv_mj_per_kg: f64,
    pub fuel_lhv_source: String,
    pub kappa_first: f64,
    pub kappa_last: f64,
    pub grip_per_kg: f64,
    pub race_time_s: f64,
    pub equal_split_race_time_s: Option<f64>,
    pub gain_over_equal_split_s: Option<f64>,
    pub monolithic: Option<MonolithicDoc>,
    pub fuel_mass_s_per_kg_lap: f64,
    pub fuel_mass_with_grip_s_per_kg_lap: f64,
    pub fuel_mass_method: String,
    pub tyre_load_note: String,
    pub method: String,
    pub converged: bool,
    pub stop: String,
    pub iterations: Vec<IterationDoc>,
    pub lap_solves: usize,
    pub persistent_solves: usize,
    pub workers: usize,
    pub wall_s: f64,
    pub laps: Vec<LapDoc>,
}

/// An object of the document at `at` (a field path), its keys read with their types.
struct Obj<'a> {
    file: &'a Path,
    at: String,
    map: &'a Map<String, Value>,
}

impl<'a> Obj<'a> {
    fn new(file: &'a Path, at: String, v: &'a Value) -> Result<Obj<'a>> {
        match v.as_object() {
            Some(map) => Ok(Obj { file, at, map }),
            None => Err(Error::input(
                file,
                if at.is_empty() { "plan" } else { &at },
                "not an object (not a document of `lapmcap plan --json`)",
            )),
        }
    }

    fn field(&self, key: &str) -> String {
        if self.at.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.at)
        }
    }

    fn bad(&self, key: &str, what: &str) -> Error {
        Error::input(self.file, self.field(key), what)
    }

    fn get(&self, key: &str) -> Result<&'a Value> {
        self.map
            .get(key)
            .ok_or_else(|| self.bad(key, "missing: not a document of `lapmcap plan --json`"))
    }

    fn f64(&self, key: &str) -> Result<f64> {
        self.get(key)?
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| self.bad(key, "not a finite number"))
    }

    /// A number or null (a missing key is null too).
    fn opt_f64(&self, key: &str) -> Result<Option<f64>> {
        match self.map.get(key) {
            None | Some(Value::Null) => Ok(None),
            Some(v) => v
                .as_f64()
                .filter(|x| x.is_finite())
                .map(Some)
                .ok_or_else(|| self.bad(key, "not a finite number or null")),
        }
    }

    fn usize(&self, key: &str) -> Result<usize> {
        self.get(key)?
            .as_u64()
            .and_then(|x| usize::try_from(x).ok())
            .ok_or_else(|| self.bad(key, "not a whole number >= 0"))
    }

    fn bool(&self, key: &str) -> Result<bool> {
        self.get(key)?
            .as_bool()
            .ok_or_else(|| self.bad(key, "not true or false"))
    }

    fn string(&self, key: &str) -> Result<String> {
        self.get(key)?
            .as_str()
            .map(str::to_string)
            .ok_or_else(|| self.bad(key, "not a string"))
    }

    /// A string, or None when the key is missing (keys added in a minor version).
    fn opt_string(&self, key: &str) -> Result<Option<String>> {
        match self.map.get(key) {
            None => Ok(None),
            Some(v) => v
                .as_str()
                .map(|x| Some(x.to_string()))
                .ok_or_else(|| self.bad(key, "not a string")),
        }
    }

    fn array(&self, key: &str) -> Result<&'a Vec<Value>> {
        self.get(key)?
            .as_array()
            .ok_or_else(|| self.bad(key, "not an array"))
    }

    /// The objects of array `key`, each as an [`Obj`] at `key[i]`.
    fn objects(&self, key: &str) -> Result<Vec<Obj<'a>>> {
        let at = self.field(key);
        self.array(key)?
            .iter()
            .enumerate()
            .map(|(i, v)| Obj::new(self.file, format!("{at}[{i}]"), v))
            .collect()
    }

    fn numbers(&self, key: &str) -> Result<Vec<f64>> {
        self.array(key)?
            .iter()
            .enumerate()
            .map(|(i, v)| {
                v.as_f64()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| self.bad(&format!("{key}[{i}]"), "not a finite number"))
            })
            .collect()
    }

    fn strings(&self, key: &str) -> Result<Vec<String>> {
        self.array(key)?
            .iter()
            .enumerate()
            .map(|(i, v)| {
                v.as_str()
                    .map(str::to_string)
                    .ok_or_else(|| self.bad(&format!("{key}[{i}]"), "not a string"))
            })
            .collect()
    }
}

fn lap(o: &Obj) -> Result<LapDoc> {
    Ok(LapDoc {
        lap: o.usize("lap")?,
        fuel_mj: o.f64("fuel_mj")?,
        fuel_used_mj: o.f64("fuel_used_mj")?,
        battery_start_mj: o.f64("battery_start_mj")?,
        battery_delta_mj: o.f64("battery_delta_mj")?,
        battery_end_mj: o.f64("battery_end_mj")?,
        mass_kg: o.f64("mass_kg")?,
        fuel_on_board_kg: o.f64("fuel_on_board_kg")?,
        kappa: o.f64("kappa")?,
        lap_time_s: o.f64("lap_time_s")?,
        dt_dfuel_s_per_mj: o.f64("dT_dfuel_s_per_mj")?,
        dt_dbattery_s_per_mj: o.f64("dT_dbattery_s_per_mj")?,
        dt_dbattery_start_s_per_mj: o.f64("dT_dbattery_start_s_per_mj")?,
        dt_dmass_s_per_kg: o.f64("dT_dmass_s_per_kg")?,
        fuel_value_s_per_mj: o.f64("fuel_value_s_per_mj")?,
        battery_value_s_per_mj: o.f64("battery_value_s_per_mj")?,
        deploy_mj: o.f64("deploy_mj")?,
        recover_mj: o.f64("recover_mj")?,
        battery_low_mj: o.f64("battery_low_mj")?,
        battery_high_mj: o.f64("battery_high_mj")?,
        binding: o.strings("binding")?,
        status: o.string("status")?,
        tight: o.bool("tight")?,
        max_relaxation_gap: o.f64("max_relaxation_gap")?,
    })
}

fn iteration(o: &Obj) -> Result<IterationDoc> {
    Ok(IterationDoc {
        iteration: o.usize("iteration")?,
        stage: o.opt_string("stage")?.unwrap_or_else(|| "laps".to_string()),
        race_time_s: o.opt_f64("race_time_s")?,
        predicted_s: o.f64("predicted_s")?,
        accepted: o.bool("accepted")?,
        box_fuel_mj: o.f64("box_fuel_mj")?,
        box_battery_mj: o.f64("box_battery_mj")?,
    })
}

fn monolithic(o: &Obj) -> Result<MonolithicDoc> {
    let sol = Obj::new(o.file, o.field("solution"), o.get("solution")?)?;
    Ok(MonolithicDoc {
        race_time_s: o.f64("race_time_s")?,
        difference_s: o.f64("difference_s")?,
        difference_rel: o.f64("difference_rel")?,
        status: sol.string("status")?,
        n_variables: sol.usize("n_variables")?,
        n_constraints: sol.usize("n_constraints")?,
        solve_time_s: sol.f64("solve_time_s")?,
        max_gap_5_13: sol.f64("max_gap_5_13")?,
        lap_time_s: sol.numbers("lap_time_s")?,
    })
}

impl PlanDocument {
    /// The document in `v`; `file` names it in errors. Refuses another schema major
    /// version, a missing key or one of the wrong type, and laps that are not 1..L.
    pub fn from_value(file: &Path, v: &Value) -> Result<PlanDocument> {
        let o = Obj::new(file, String::new(), v)?;
        let major = |s: &str| s.split('.').next().and_then(|m| m.parse::<u64>().ok());
        let ours = major(PLAN_SCHEMA_VERSION);
        let version = o.string("schema_version")?;
        if major(&version) != ours {
            return Err(o.bad(
                "schema_version",
                &format!(
                    "the plan is schema {version}, this lapmcap reads major version {} ({PLAN_SCHEMA_VERSION}); run the plan again with this lapmcap",
                    ours.unwrap_or(0)
                ),
            ));
        }
        let envelope: Envelope = serde_json::from_value(o.get("envelope")?.clone())
            .map_err(|e| o.bad("envelope", &e.to_string()))?;
        let monolithic = match o.map.get("monolithic") {
            None | Some(Value::Null) => None,
            Some(m) => Some(monolithic(&Obj::new(file, "monolithic".into(), m)?)?),
        };
        let doc = PlanDocument {
            schema_version: version,
            input: o.string("input")?,
            vehicle: o.string("vehicle")?,
            envelope,
            envelope_source: o.string("envelope_source")?,
            ds_m: o.f64("ds_m")?,
            n_nodes: o.usize("n_nodes")?,
            lap_length_m: o.f64("lap_length_m")?,
            race_laps: o.usize("race_laps")?,
            fuel_total_mj: o.f64("fuel_total_mj")?,
            battery_start_mj: o.f64("battery_start_mj")?,
            battery_end_min_mj: o.f64("battery_end_min_mj")?,
            battery_min_mj: o.opt_f64("battery_min_mj")?,
            battery_max_mj: o.opt_f64("battery_max_mj")?,
            mguk_deploy_max_mj: o.opt_f64("mguk_deploy_max_mj")?,
            mguk_recover_max_mj: o.opt_f64("mguk_recover_max_mj")?,
            fuel_mass: o.bool("fuel_mass")?,
            dry_mass_kg: o.f64("dry_mass_kg")?,
            fuel_lhv_mj_per_kg: o.f64("fuel_lhv_mj_per_kg")?,
            fuel_lhv_source: o.string("fuel_lhv_source")?,
            kappa_first: o.f64("kappa_first")?,
            kappa_last: o.f64("kappa_last")?,
            grip_per_kg: o.f64("grip_per_kg")?,
            race_time_s: o.f64("race_time_s")?,
            equal_split_race_time_s: o.opt_f64("equal_split_race_time_s")?,
            gain_over_equal_split_s: o.opt_f64("gain_over_equal_split_s")?,
            monolithic,
            fuel_mass_s_per_kg_lap: o.f64("fuel_mass_s_per_kg_lap")?,
            fuel_mass_with_grip_s_per_kg_lap: o.f64("fuel_mass_with_grip_s_per_kg_lap")?,
            fuel_mass_method: o.string("fuel_mass_method")?,
            tyre_load_note: o.string("tyre_load_note")?,
            method: o.string("method")?,
            converged: o.bool("converged")?,
            stop: o.string("stop")?,
            iterations: o
                .objects("iterations")?
                .iter()
                .map(iteration)
                .collect::<Result<_>>()?,
            lap_solves: o.usize("lap_solves")?,
            persistent_solves: o.usize("persistent_solves")?,
            workers: o.usize("workers")?,
            wall_s: o.f64("wall_s")?,
            laps: o.objects("laps")?.iter().map(lap).collect::<Result<_>>()?,
        };
        if doc.laps.is_empty() || doc.laps.len() != doc.race_laps {
            return Err(o.bad(
                "laps",
                &format!("{} laps for race_laps = {}", doc.laps.len(), doc.race_laps),
            ));
        }
        if let Some(i) = doc
            .laps
            .iter()
            .enumerate()
            .position(|(i, l)| l.lap != i + 1)
        {
            return Err(o.bad(
                &format!("laps[{i}].lap"),
                &format!(
                    "is {}, expected {} (laps numbered 1..L in order)",
                    doc.laps[i].lap,
                    i + 1
                ),
            ));
        }
        Ok(doc)
    }

    /// The document of a plan just run (its JSON read back: the same numbers as its file).
    pub fn of(report: &PlanReport) -> Result<PlanDocument> {
        let v = serde_json::to_value(report)
            .map_err(|e| Error::model("plan document", e.to_string()))?;
        PlanDocument::from_value(Path::new("<plan>"), &v)
    }

    /// One row (lap number, `f` of the lap) per lap: a series of the plan lap by lap.
    pub fn per_lap(&self, f: impl Fn(&LapDoc) -> f64) -> Vec<(f64, f64)> {
        self.laps.iter().map(|l| (l.lap as f64, f(l))).collect()
    }
}

/// Reads the plan document at `path` (what `lapmcap plan --json` wrote).
pub fn read_plan_json(path: &Path) -> Result<PlanDocument> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| Error::input(path, "plan", format!("not JSON: {e}")))?;
    PlanDocument::from_value(path, &v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lap_json(n: usize) -> Value {
        serde_json::json!({
            "lap": n, "fuel_mj": 10.0 + n as f64, "fuel_used_mj": 10.0, "battery_start_mj": 2.0,
            "battery_delta_mj": -0.25, "battery_end_mj": 1.75, "mass_kg": 800.5,
            "fuel_on_board_kg": 0.5, "kappa": 1.0, "lap_time_s": 19.5,
            "dT_dfuel_s_per_mj": -0.17, "dT_dbattery_s_per_mj": 0.33,
            "dT_dbattery_start_s_per_mj": -0.0002, "dT_dmass_s_per_kg": 0.0013,
            "fuel_value_s_per_mj": -0.175, "battery_value_s_per_mj": 0.332,
            "deploy_mj": 0.6, "recover_mj": 0.4, "battery_low_mj": 1.7,
            "battery_high_mj": 2.0, "binding": ["mguk_deploy"], "status": "Solved",
            "tight": true, "max_relaxation_gap": 1e-8
        })
    }

    fn doc_json() -> Value {
        serde_json::json!({
            "schema_version": "1.1.0", "input": "oval.csv", "vehicle": "f1-hybrid",
            "envelope": {"c1": 5e-3, "c2": 0.02, "c3": 18.0, "r_pos": 0.55, "r_neg": 1.05},
            "envelope_source": "env.json", "ds_m": 10.0, "n_nodes": 98, "lap_length_m": 977.0,
            "race_laps": 2, "fuel_total_mj": 23.0, "battery_start_mj": 2.0,
            "battery_end_min_mj": 1.5, "battery_min_mj": 0.0, "battery_max_mj": 4.0,
            "fuel_mass": true, "dry_mass_kg": 800.0, "fuel_lhv_mj_per_kg": 43.0,
            "fuel_lhv_source": "x", "kappa_first": 1.0, "kappa_last": 0.99, "grip_per_kg": 0.0,
            "race_time_s": 39.0, "equal_split_race_time_s": 39.1,
            "gain_over_equal_split_s": 0.1, "monolithic_race_time_s": null, "monolithic": null,
            "fuel_mass_s_per_kg_lap": 0.0013, "fuel_mass_with_grip_s_per_kg_lap": 0.0013,
            "fuel_mass_method": "m", "tyre_load_note": "n", "method": "k", "converged": true,
            "stop": "s", "iterations": [{"iteration": 1, "race_time_s": null,
            "predicted_s": 39.0, "accepted": false, "box_fuel_mj": 1.0, "box_battery_mj": 0.5}],
            "lap_solves": 9, "persistent_solves": 9, "workers": 2, "wall_s": 0.5,
            "laps": [lap_json(1), lap_json(2)]
        })
    }

    #[test]
    fn a_plan_document_is_read_with_its_laps_and_iterations() {
        let d = PlanDocument::from_value(Path::new("p.json"), &doc_json()).unwrap();
        assert_eq!(d.laps.len(), 2);
        assert_eq!(d.laps[1].fuel_mj, 12.0);
        assert_eq!(d.laps[0].binding, ["mguk_deploy"]);
        assert_eq!(d.battery_max_mj, Some(4.0));
        assert_eq!(d.mguk_deploy_max_mj, None);
        assert_eq!(d.iterations[0].race_time_s, None);
        assert_eq!(d.gain_over_equal_split_s, Some(0.1));
        assert!(d.monolithic.is_none());
        assert_eq!(d.per_lap(|l| l.fuel_mj), [(1.0, 11.0), (2.0, 12.0)]);
    }

    #[test]
    fn what_is_not_a_plan_document_is_refused_naming_the_field() {
        let file = Path::new("p.json");
        type Edit = fn(&mut Value);
        let cases: [(Edit, &str); 7] = [
            (|v| v["schema_version"] = "2.0.0".into(), "schema_version"),
            (
                |v| {
                    v.as_object_mut().unwrap().remove("schema_version");
                },
                "schema_version",
            ),
            (|v| v["race_time_s"] = "fast".into(), "race_time_s"),
            (|v| v["laps"][1]["fuel_mj"] = Value::Null, "laps[1].fuel_mj"),
            (
                |v| v["laps"][0]["binding"] = serde_json::json!([1]),
                "laps[0].binding[0]",
            ),
            (|v| v["race_laps"] = 3.into(), "laps"),
            (|v| v["laps"][1]["lap"] = 3.into(), "laps[1].lap"),
        ];
        for (edit, field) in cases {
            let mut v = doc_json();
            edit(&mut v);
            match PlanDocument::from_value(file, &v) {
                Err(Error::Input { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        assert!(matches!(
            PlanDocument::from_value(file, &serde_json::json!([1])),
            Err(Error::Input { .. })
        ));
    }
}
