//! Time alignment of signals recorded at different rates: sorting, de-duplication, rate
//! estimation, and resampling onto a base time axis (linear interpolation, or the previous
//! value for discrete signals). Outside a signal's span its edge value is held.

/// Sorts by time (stable) and keeps the last value of equal timestamps.
pub fn sort_dedup(s: &mut Vec<(u64, f64)>) {
    s.sort_by_key(|p| p.0);
    let mut out: Vec<(u64, f64)> = Vec::with_capacity(s.len());
    for &(t, v) in s.iter() {
        match out.last_mut() {
            Some(last) if last.0 == t => last.1 = v,
            _ => out.push((t, v)),
        }
    }
    *s = out;
}

/// Mean sample rate over the series' span [Hz].
pub fn rate_hz(s: &[(u64, f64)]) -> Option<f64> {
    match (s.first(), s.last()) {
        (Some(a), Some(b)) if b.0 > a.0 => Some((s.len() - 1) as f64 / ((b.0 - a.0) as f64 * 1e-9)),
        _ => None,
    }
}

/// Linear interpolation of a sorted series at sorted times `at`.
pub fn linear(s: &[(u64, f64)], at: &[u64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(at.len());
    let mut j = 0;
    for &t in at {
        while j + 1 < s.len() && s[j + 1].0 <= t {
            j += 1;
        }
        let v = if t <= s[0].0 {
            s[0].1
        } else if j + 1 >= s.len() {
            s[s.len() - 1].1
        } else {
            let (t0, v0) = s[j];
            let (t1, v1) = s[j + 1];
            v0 + (v1 - v0) * ((t - t0) as f64 / (t1 - t0) as f64)
        };
        out.push(v);
    }
    out
}

/// The last value at or before each time (the first value before the series starts).
pub fn previous(s: &[(u64, f64)], at: &[u64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(at.len());
    let mut j = 0;
    for &t in at {
        while j + 1 < s.len() && s[j + 1].0 <= t {
            j += 1;
        }
        out.push(s[j].1);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligns_a_slow_signal_onto_a_fast_base() {
        let mut slow = vec![(20, 2.0), (0, 0.0), (20, 4.0), (40, 8.0)];
        sort_dedup(&mut slow);
        assert_eq!(slow, vec![(0, 0.0), (20, 4.0), (40, 8.0)]);
        let at = [0, 10, 20, 30, 40, 50];
        assert_eq!(linear(&slow, &at), vec![0.0, 2.0, 4.0, 6.0, 8.0, 8.0]);
        assert_eq!(previous(&slow, &at), vec![0.0, 0.0, 4.0, 4.0, 8.0, 8.0]);
        assert!((rate_hz(&slow).unwrap() - 2.0 / 40e-9).abs() < 1.0);
    }
}
