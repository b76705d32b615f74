//! Several laps of one session without reading the file again: [`SessionRead`] is the
//! read, the units and signs check and the lap split of one input; [`SessionRead::study`]
//! studies one of its laps (grid table, envelope, Problems 1 and 3, segments), and
//! [`study_laps`] the laps a [`LapChoice`] picks, in parallel on the rayon pool (the
//! pool also carries each lap's P1/P3 pair, so the cores are shared, not oversubscribed).

use std::sync::Arc;

use rayon::prelude::*;

use super::segments::{segment_table, SegmentOptions};
use super::{gate, identify, plausibility, refuse_unless_accepted};
use super::{Deltas, Input, MapChoice, Progress, Session, Stopwatch, Study, StudyOptions};
use crate::envelope::choose_envelope;
use crate::error::{Error, Result};
use crate::ingest::checks::{self, Consistency};
use crate::ingest::Signal;
use crate::lap::{LapSamples, LapTable};
use crate::numeric::stats::quantile_sorted;
use crate::study::solve::solve_lap;
use crate::vehicle::identify::Identified;

/// Which laps of a session to study.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LapChoice {
    /// The lap by number, or the fastest complete lap (`None`).
    One(Option<i64>),
    /// Every complete lap (flying, slow, or the whole file).
    All,
}

/// One input read, checked and split into laps.
#[derive(Debug, Clone)]
pub struct SessionRead {
    pub map: MapChoice,
    pub session: Arc<Session>,
    pub consistency: Consistency,
    /// The session's convention findings (accepted with `accept_warnings`).
    pub findings: Vec<checks::Finding>,
    /// The car identified from the whole session, when asked for.
    pub identified: Option<Identified>,
    pub warnings: Vec<String>,
    /// Wall time of the read [s].
    pub read_s: f64,
}

impl SessionRead {
    /// Reads `input` through the study's map and checks its units and signs (refused
    /// unless `opts.accept_warnings`).
    pub fn read(
        input: &Input,
        opts: &StudyOptions,
        progress: &dyn Progress,
    ) -> Result<SessionRead> {
        let mut clock = Stopwatch::default();
        let mut choice = input.map(opts.map.as_ref())?;
        if let Some(t) = opts.track_length_m {
            choice.map.track_length_m = Some(t);
        }
        let session = Session::from_bytes(&input.path, input.bytes(), &choice.map, &|d, t| {
            progress.update("reading", d, t)
        })?;
        progress.finish("reading");
        let (consistency, findings) = checks::check(&session.telemetry, &choice.map);
        let mut warnings: Vec<String> = findings.iter().map(|f| f.to_string()).collect();
        refuse_unless_accepted(&input.path, &warnings, opts.accept_warnings)?;
        warnings.extend(session.timing.note.iter().cloned());
        warnings.extend(session.notes.iter().cloned());
        warnings.extend(session.telemetry.repairs.iter().cloned());
        warnings.extend(session.telemetry.derived.iter().map(|d| d.how.clone()));
        // Repairs the logger conversion made (a logger clock rescaled to GPS time).
        if let Some(c) = &input.converted {
            warnings.extend(
                c.notes
                    .iter()
                    .filter(|n| n.starts_with("repaired:"))
                    .cloned(),
            );
        }
        // IMU axes repaired from the data by a built-in map: never silently.
        if let Some(b) = &choice.builtin {
            warnings.extend(
                b.axes
                    .iter()
                    .filter(|a| a.repaired())
                    .map(|a| a.text.clone()),
            );
        }
        clock.lap("read");
        let identified = match &opts.identify {
            Some(id) => Some(identify::identify_session(&session, &opts.table, id)?.0),
            None => None,
        };
        Ok(SessionRead {
            map: choice,
            session: Arc::new(session),
            consistency,
            findings,
            identified,
            warnings,
            read_s: clock.stages[0].1,
        })
    }

    /// The lap numbers `choice` picks, in lap order.
    pub fn lap_numbers(&self, choice: LapChoice) -> Result<Vec<i64>> {
        match choice {
            LapChoice::One(n) => {
                let info = crate::lap::segment::select(&self.session.laps, n, &self.session.path)?;
                Ok(vec![info.number])
            }
            LapChoice::All => {
                let v: Vec<i64> = self
                    .session
                    .laps
                    .iter()
                    .filter(|l| l.complete)
                    .map(|l| l.number)
                    .collect();
                if v.is_empty() {
                    return Err(Error::input(
                        &self.session.path,
                        "lap",
                        "the session has no complete lap",
                    ));
                }
                Ok(v)
            }
        }
    }

    /// Studies lap `lap` (`None`: the fastest complete one) of this session.
    pub fn study(
        &self,
        input: &Input,
        lap: Option<i64>,
        opts: &StudyOptions,
        progress: &dyn Progress,
    ) -> Result<Study> {
        let mut clock = Stopwatch::default();
        clock.stages.push(("read".to_string(), self.read_s));
        let vehicle = self
            .identified
            .as_ref()
            .map_or(&opts.vehicle, |i| &i.vehicle)
            .clone();
        let mut warnings = self.warnings.clone();
        let (lap, samples) = self.session.lap(lap)?;
        let path = &input.path;
        let accept = |findings: Vec<String>, what: &str, warnings: &mut Vec<String>| {
            gate(path, findings, what, opts.accept_warnings, warnings)
        };
        warnings.extend(self.session.skipped_notes(&lap));
        warnings.extend(
            lap.repairs
                .iter()
                .map(|r| format!("lap {}: repaired: {r}", lap.number)),
        );
        accept(
            lap.refusals.clone(),
            &format!("lap {} is refused", lap.number),
            &mut warnings,
        )?;
        // The same conventions on the lap alone (a sign can flip within a session).
        let lap_consistency = checks::consistency_of(&samples.t, &samples.cols);
        let lap_findings: Vec<checks::Finding> = checks::findings(&lap_consistency, &self.map.map)
            .into_iter()
            .filter(|f| {
                !self
                    .findings
                    .iter()
                    .any(|g| g.signal == f.signal && g.fix == f.fix)
            })
            .collect();
        let lap_text: Vec<String> = lap_findings
            .iter()
            .map(|f| format!("lap {}: {f}", lap.number))
            .collect();
        refuse_unless_accepted(&input.path, &lap_text, opts.accept_warnings)?;
        warnings.extend(lap_text);
        let table = LapTable::build(&samples, &vehicle, &opts.table, &self.session.path)?;
        // Curvature sources that turn the lap opposite ways with no sign finding above
        // (too few cornering samples for the ratios): refused all the same.
        let sign_found = self.findings.iter().chain(&lap_findings).any(|f| {
            matches!(
                f.signal,
                Signal::AccelLat | Signal::YawRate | Signal::Course
            )
        });
        if let (Some(conflict), false) = (table.curvature.sign_conflict(), sign_found) {
            let fix = format!(
                "lap {}: {conflict}; fix: negate the scale of [accel_lat] or of [yaw_rate] in the map, whichever is not left-positive (ISO 8855: left-hand corners positive), or of [course], which turns clockwise",
                lap.number
            );
            refuse_unless_accepted(
                &input.path,
                std::slice::from_ref(&fix),
                opts.accept_warnings,
            )?;
            warnings.push(fix);
        }
        warnings.extend(table.curvature.notes.iter().cloned());
        accept(
            slow_gps_curvature(&samples, &table),
            &format!("lap {}", lap.number),
            &mut warnings,
        )?;
        let telemetry = &self.session.telemetry;
        accept(
            plausibility::grip_share(&table, telemetry, &opts.table),
            &format!("lap {}", lap.number),
            &mut warnings,
        )?;
        clock.lap("lap table");
        // What the car achieved bounds its traction limit from below (the fit's
        // physical bounds): every node of the lap, full throttle too.
        let mut request = opts.envelope.clone();
        if request.fit.bounds.percentile_margin.is_some() {
            request.fit.bounds.achieved_traction = crate::envelope::check::traction_bands(
                &table.v_mps,
                &table.a_p_mps2,
                request.fit.bounds.band_mps,
                request.fit.bounds.min_band_points,
            );
        }
        let envelope = choose_envelope(&table.gl_samples, &request).map_err(|e| {
            plausibility::explain_fit_error(e, path, telemetry, &table, &opts.table)
        })?;
        if envelope.fit.is_some() {
            accept(
                plausibility::envelope(&envelope.envelope, &table),
                &format!("the envelope fitted to lap {}", lap.number),
                &mut warnings,
            )?;
        }
        clock.lap("envelope");
        let optimal = if opts.solve {
            progress.update("solving", 0, 2);
            let o = solve_lap(&table, &vehicle, &envelope.envelope);
            progress.finish("solving");
            clock.lap("solve p1 + p3");
            let o = o?;
            for (name, sol) in [
                ("the optimal lap of Problem 1", &o.p1),
                ("the optimal lap of Problem 3", &o.p3),
            ] {
                warnings.extend(plausibility::slower_optimum(name, sol, &table, &vehicle));
            }
            warnings.extend(plausibility::faster_p3(
                &o.p3,
                &table,
                &vehicle,
                self.identified.is_some(),
            ));
            Some(o)
        } else {
            None
        };
        let deltas = Deltas::new(
            &table,
            optimal.as_ref().map(|o| o.p1.v_mps.as_slice()),
            optimal.as_ref().map(|o| o.p3.v_mps.as_slice()),
        );
        let segments = segment_table(&table, optimal.as_ref(), &SegmentOptions::default())?;
        Ok(Study {
            input: input.path.clone(),
            map_name: self.map.name.clone(),
            builtin_map: self.map.builtin.clone(),
            converted: input.converted.clone(),
            vehicle,
            identified: self.identified.clone(),
            session: Arc::clone(&self.session),
            lap,
            table,
            envelope,
            optimal,
            deltas,
            segments,
            consistency: self.consistency.clone(),
            lap_consistency,
            warnings,
            timings: clock,
        })
    }
}

/// Studies the laps `choice` picks of one input, read once; `found(n)` is called when the
/// n laps to study are known, `done()` after each lap. The studies come back in lap order;
/// the first failure (in lap order) is returned.
pub fn study_laps(
    input: &Input,
    choice: LapChoice,
    opts: &StudyOptions,
    found: &(dyn Fn(usize) + Sync),
    done: &(dyn Fn() + Sync),
) -> Result<Vec<Study>> {
    let read = SessionRead::read(input, opts, &super::NoProgress)?;
    let laps = read.lap_numbers(choice)?;
    found(laps.len());
    laps.par_iter()
        .map(|&n| {
            let s = read.study(input, Some(n), opts, &super::NoProgress);
            done();
            s
        })
        .collect::<Vec<_>>()
        .into_iter()
        .collect()
}

/// The finding of a lap whose curvature comes from a GPS too slow to resolve its corners
/// ([`crate::ingest::SLOW_GPS_HZ`]): its fixes lie tens of metres apart, so a corner is a
/// few straight chords and every γ, a_lat and envelope made of them is a guess.
fn slow_gps_curvature(samples: &LapSamples, table: &LapTable) -> Vec<String> {
    use crate::lap::curvature::{from_gps, CurvatureSource};
    let Some(gps) = samples.slow_gps() else {
        return Vec::new();
    };
    let c = &table.curvature;
    let what = match c.source {
        CurvatureSource::Fused => match &c.fusion {
            Some(f) if from_gps(samples, f.inertial) => {
                "the GPS path fused with an a_lat computed from the same GPS"
            }
            _ => return Vec::new(),
        },
        CurvatureSource::Xy => "the GPS path",
        CurvatureSource::YawRate if samples.derived.contains(&Signal::YawRate) => {
            "a yaw rate derived from the GPS course"
        }
        CurvatureSource::Course => "the GPS course",
        CurvatureSource::ALat if samples.derived.contains(&Signal::AccelLat) => {
            "a_lat derived from the GPS path"
        }
        CurvatureSource::ALat if samples.from_gps.contains(&Signal::AccelLat) => {
            "an a_lat the logger computes from its GPS"
        }
        _ => return Vec::new(),
    };
    let mut v: Vec<f64> = table
        .v_mps
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    v.sort_by(f64::total_cmp);
    let spacing = if v.is_empty() {
        String::new()
    } else {
        let (lo, hi) = (quantile_sorted(&v, 0.1), quantile_sorted(&v, 0.9));
        format!(
            ": at {lo:.0}–{hi:.0} m/s (the lap's 10th to 90th percentile of speed) its fixes lie {:.0}–{:.0} m apart",
            lo / gps.hz,
            hi / gps.hz
        )
    };
    // A sensor of the lap's own that the choice could have taken (the source was asked for).
    let sensor = c
        .closures
        .iter()
        .map(|h| h.source)
        .find(|s| !from_gps(samples, *s) && *s != CurvatureSource::Fused);
    let fix = match sensor {
        Some(s) => format!("--curvature-source auto (or {s}) takes the lap's own {s} instead"),
        None => format!(
            "the lap needs a GPS of {} Hz or more (10 Hz follows a corner), or a yaw-rate gyro or an accelerometer",
            crate::ingest::SLOW_GPS_HZ
        ),
    };
    vec![format!(
        "the curvature comes from {what}, and the GPS updates at {}{spacing}, too far apart to rebuild the corners; {fix}",
        gps.describe(),
    )]
}
