//! The comparison series of an optimal lap against the measured one on the shared grid:
//! the Euler lap time along s, Δv per node and the cumulative ΔT at the N+1 states. One
//! definition for every output (MCAP channels, Rerun recording, summary, compare).

use crate::lap::LapTable;

/// Euler lap time along s: t_k = Σ_{j<k} Δs / v_j, k = 0..N (N+1 entries).
pub fn euler_time(ds: f64, v: &[f64]) -> Vec<f64> {
    let mut t = Vec::with_capacity(v.len() + 1);
    let mut acc = 0.0;
    t.push(0.0);
    for x in v {
        acc += ds / x;
        t.push(acc);
    }
    t
}

/// Comparison series of an optimal lap against the measured one.
#[derive(Debug, Clone)]
pub struct Delta {
    /// v_opt − v_measured per node [m/s].
    pub dv: Vec<f64>,
    /// t_opt(s_k) − t_measured(s_k) at the states k = 0..N [s]; the last entry is the
    /// difference of the two Euler lap times.
    pub dt: Vec<f64>,
    /// The optimal lap's Euler time at each state k = 0..N [s].
    pub t_opt: Vec<f64>,
}

impl Delta {
    /// Δv and cumulative ΔT of `v_opt` against the measured table.
    pub fn new(table: &LapTable, v_opt: &[f64]) -> Delta {
        let tm = euler_time(table.ds, &table.v_mps);
        let to = euler_time(table.ds, v_opt);
        let n = table.n().min(v_opt.len());
        Delta {
            dv: (0..n).map(|k| v_opt[k] - table.v_mps[k]).collect(),
            dt: (0..=n).map(|k| to[k] - tm[k]).collect(),
            t_opt: to[..=n].to_vec(),
        }
    }

    /// (mean, min, max) of Δv [m/s].
    pub fn dv_stats(&self) -> (f64, f64, f64) {
        let n = self.dv.len().max(1) as f64;
        let mean = self.dv.iter().sum::<f64>() / n;
        let min = self.dv.iter().copied().fold(f64::INFINITY, f64::min);
        let max = self.dv.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (mean, min, max)
    }

    /// RMS of Δv [m/s].
    pub fn dv_rms(&self) -> f64 {
        (self.dv.iter().map(|x| x * x).sum::<f64>() / self.dv.len().max(1) as f64).sqrt()
    }
}

/// The comparison series of a study.
#[derive(Debug, Clone)]
pub struct Deltas {
    /// Measured Euler time at each node k = 0..N-1 [s].
    pub t_measured: Vec<f64>,
    /// Problems 1 and 3 against the measurement, when solved.
    pub p1: Option<Delta>,
    pub p3: Option<Delta>,
}

impl Deltas {
    /// The series of a measured lap and its optima.
    pub fn new(table: &LapTable, v_p1: Option<&[f64]>, v_p3: Option<&[f64]>) -> Deltas {
        let t = euler_time(table.ds, &table.v_mps);
        Deltas {
            t_measured: t[..table.n()].to_vec(),
            p1: v_p1.map(|v| Delta::new(table, v)),
            p3: v_p3.map(|v| Delta::new(table, v)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cumulative_dt_ends_at_the_lap_time_difference() {
        let v_meas = [50.0, 60.0, 40.0];
        let v_opt = [55.0, 60.0, 44.0];
        let tm = euler_time(5.0, &v_meas);
        let to = euler_time(5.0, &v_opt);
        assert_eq!(tm.len(), 4);
        let t_opt: f64 = v_opt.iter().map(|v| 5.0 / v).sum();
        let t_meas: f64 = v_meas.iter().map(|v| 5.0 / v).sum();
        assert!((to[3] - tm[3] - (t_opt - t_meas)).abs() < 1e-12);
        assert!(to[1] - tm[1] < 0.0 && ((to[2] - tm[2]) - (to[1] - tm[1])).abs() < 1e-15);
    }
}
