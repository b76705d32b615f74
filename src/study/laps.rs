//! Several laps of one session without reading the file again: [`SessionRead`] is the
//! read, the units and signs check and the lap split of one input; [`SessionRead::study`]
//! studies one of its laps (grid table, envelope, Problems 1 and 3, segments), and
//! [`study_laps`] the laps a [`LapChoice`] picks, in parallel on the rayon pool (the
//! pool also carries each lap's P1/P3 pair, so the cores are shared, not oversubscribed).

use std::sync::Arc;

use rayon::prelude::*;

use super::segments::{segment_table, SegmentOptions};
use super::{Deltas, Input, MapChoice, Progress, Session, Stopwatch, Study, StudyOptions};
use crate::envelope::choose_envelope;
use crate::error::{Error, Result};
use crate::ingest::checks::{self, Consistency};
use crate::study::solve::solve_lap;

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
        let choice = input.map(opts.map.as_ref())?;
        let session = Session::from_bytes(&input.path, input.bytes(), &choice.map, &|d, t| {
            progress.update("reading", d, t)
        })?;
        progress.finish("reading");
        let (consistency, findings) = checks::check(&session.telemetry, &choice.map);
        let mut warnings: Vec<String> = findings.iter().map(|f| f.to_string()).collect();
        if !warnings.is_empty() && !opts.accept_warnings {
            return Err(Error::Check(format!(
                "{}: {} (pass --accept-warnings to go on anyway)",
                input.path.display(),
                warnings.join("; ")
            )));
        }
        warnings.extend(session.timing.note.iter().cloned());
        clock.lap("read");
        Ok(SessionRead {
            map: choice,
            session: Arc::new(session),
            consistency,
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
        let (lap, table) = self.session.table(lap, &opts.vehicle, &opts.table)?;
        clock.lap("lap table");
        let envelope = choose_envelope(&table.gl_samples, &opts.envelope)?;
        clock.lap("envelope");
        let optimal = if opts.solve {
            progress.update("solving", 0, 2);
            let o = solve_lap(&table, &opts.vehicle, &envelope.envelope);
            progress.finish("solving");
            clock.lap("solve p1 + p3");
            Some(o?)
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
            vehicle: opts.vehicle.clone(),
            session: Arc::clone(&self.session),
            lap,
            table,
            envelope,
            optimal,
            deltas,
            segments,
            consistency: self.consistency.clone(),
            warnings: self.warnings.clone(),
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
