//! Time alignment of signals recorded at different rates: clock repair (a block of
//! samples stamped early or late, bracketed by two matching jumps), sorting,
//! de-duplication, rate estimation and the gaps of a series; resampling onto the base
//! time axis is [`crate::numeric::interp`]'s (linear interpolation, or the previous value
//! for discrete signals).

/// The longest block of samples that [`repair_clock`] re-stamps.
pub const MAX_CLOCK_BLOCK: usize = 1000;

/// A block of samples whose time stamps were off by one constant (a logger clock that
/// jumped and came back), found in file order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockBlock {
    /// Corrected time of the block's first sample [ns].
    pub t_ns: u64,
    pub samples: usize,
    /// How much the stamps were off: negative = stamped early [ns].
    pub offset_ns: i64,
    /// False when no matching jump back was found within [`MAX_CLOCK_BLOCK`] samples:
    /// the stamps are left as they were (and sorting then interleaves them).
    pub repaired: bool,
}

/// Finds and re-stamps blocks of samples stamped early or late in `s` (in file order,
/// before sorting): a backward step of the clock followed, within
/// [`MAX_CLOCK_BLOCK`] samples, by a forward jump of the same size (one nominal period
/// of tolerance), or the reverse. A backward step without its match is reported
/// unrepaired.
pub fn repair_clock(s: &mut [(u64, f64)]) -> Vec<ClockBlock> {
    let n = s.len();
    let mut out = Vec::new();
    if n < 3 {
        return out;
    }
    let d = |s: &[(u64, f64)], i: usize| s[i].0 as i128 - s[i - 1].0 as i128;
    let mut pos: Vec<i128> = (1..n).map(|i| d(s, i)).filter(|&x| x > 0).collect();
    if pos.is_empty() {
        return out;
    }
    pos.sort_unstable();
    let p = pos[pos.len() / 2];
    let mut i = 1;
    while i < n {
        let di = d(s, i);
        if di < 0 {
            // Early from i on by `off` = where it should be minus where it is.
            let off = s[i - 1].0 as i128 + p - s[i].0 as i128;
            let end = (i + MAX_CLOCK_BLOCK + 1).min(n);
            match (i + 1..end).find(|&j| (d(s, j) - (off + p)).abs() <= p) {
                Some(j) => {
                    for x in &mut s[i..j] {
                        x.0 = (x.0 as i128 + off).max(0) as u64;
                    }
                    out.push(ClockBlock {
                        t_ns: s[i].0,
                        samples: j - i,
                        offset_ns: -(off as i64),
                        repaired: true,
                    });
                    i = j + 1;
                }
                None => {
                    out.push(ClockBlock {
                        t_ns: s[i - 1].0,
                        samples: 0,
                        offset_ns: di as i64,
                        repaired: false,
                    });
                    i += 1;
                }
            }
            continue;
        }
        if di > 3 * p {
            // Late from i on by `off`, if a backward step of the same size follows.
            let off = di - p;
            let end = (i + MAX_CLOCK_BLOCK + 1).min(n);
            if let Some(j) = (i + 1..end).find(|&j| {
                let dj = d(s, j);
                dj < 0 && (dj - (p - off)).abs() <= p
            }) {
                for x in &mut s[i..j] {
                    x.0 = (x.0 as i128 - off).max(0) as u64;
                }
                out.push(ClockBlock {
                    t_ns: s[i].0,
                    samples: j - i,
                    offset_ns: off as i64,
                    repaired: true,
                });
                i = j + 1;
                continue;
            }
        }
        i += 1;
    }
    out
}

/// The gaps of a sorted series longer than `min_ns` and than 5 nominal periods:
/// (time of the last sample before the gap [ns], gap length [ns]).
pub fn gaps(s: &[(u64, f64)], min_ns: u64) -> Vec<(u64, u64)> {
    if s.len() < 3 {
        return Vec::new();
    }
    let mut d: Vec<u64> = s.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let gaps_at: Vec<(u64, u64)> = s.windows(2).map(|w| (w[0].0, w[1].0 - w[0].0)).collect();
    d.sort_unstable();
    let p = d[d.len() / 2];
    let lim = min_ns.max(p.saturating_mul(5));
    gaps_at.into_iter().filter(|&(_, g)| g > lim).collect()
}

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
    fn a_block_stamped_early_is_restamped_and_an_unmatched_step_reported() {
        let ms = 1_000_000u64;
        // 10 ms samples; samples 100..150 stamped 1 s early.
        let mut s: Vec<(u64, f64)> = (0..300u64)
            .map(|k| (10_000 * ms + k * 10 * ms, k as f64))
            .collect();
        let truth = s.clone();
        for x in &mut s[100..150] {
            x.0 -= 1000 * ms;
        }
        let r = repair_clock(&mut s);
        assert_eq!(r.len(), 1, "{r:?}");
        assert_eq!(
            (r[0].samples, r[0].offset_ns, r[0].repaired),
            (50, -1_000_000_000, true)
        );
        assert_eq!(s, truth);
        // Late by 0.5 s.
        for x in &mut s[200..220] {
            x.0 += 500 * ms;
        }
        let r = repair_clock(&mut s);
        assert_eq!((r[0].samples, r[0].offset_ns), (20, 500_000_000));
        assert_eq!(s, truth);
        // A clock that steps back once and never returns.
        for x in &mut s[250..] {
            x.0 -= 2000 * ms;
        }
        let r = repair_clock(&mut s);
        assert_eq!(r.len(), 1);
        assert!(!r[0].repaired);
        // Gaps.
        let mut g = truth.clone();
        g.drain(50..250);
        assert_eq!(gaps(&g, 250 * ms), vec![(truth[49].0, 2010 * ms)]);
        assert!(gaps(&truth, 250 * ms).is_empty());
    }

    #[test]
    fn sorts_dedups_and_estimates_the_rate() {
        let mut slow = vec![(20, 2.0), (0, 0.0), (20, 4.0), (40, 8.0)];
        sort_dedup(&mut slow);
        assert_eq!(slow, vec![(0, 0.0), (20, 4.0), (40, 8.0)]);
        assert!((rate_hz(&slow).unwrap() - 2.0 / 40e-9).abs() < 1.0);
    }
}
