//! Time alignment of signals recorded at different rates: sorting, de-duplication and
//! rate estimation; resampling onto the base time axis is [`crate::numeric::interp`]'s
//! (linear interpolation, or the previous value for discrete signals).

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorts_dedups_and_estimates_the_rate() {
        let mut slow = vec![(20, 2.0), (0, 0.0), (20, 4.0), (40, 8.0)];
        sort_dedup(&mut slow);
        assert_eq!(slow, vec![(0, 0.0), (20, 4.0), (40, 8.0)]);
        assert!((rate_hz(&slow).unwrap() - 2.0 / 40e-9).abs() < 1.0);
    }
}
