//! The protobuf wire-format walk of a compiled [`ProtoPlan`]: tags, varints, fixed-width
//! values and length-delimited fields, each bounds-checked against the enclosing
//! message's end, with the offset of the first byte that does not fit in the fault.

use super::{Action, Node, Num, Out, ProtoPlan, Scalar, MAX_FIELD};
use crate::ingest::decode::Fault;

/// The walk's scratch state for one message.
struct State<'v> {
    values: &'v mut [Option<f64>],
    counters: &'v mut [usize],
    found: &'v mut [bool],
    sec: i64,
    nsec: i64,
}

fn varint(d: &[u8], pos: &mut usize, end: usize) -> Result<u64, Fault> {
    let start = *pos;
    let mut v: u64 = 0;
    for shift in 0..10 {
        if *pos >= end {
            return Err((start, "varint runs past the end of its message".into()));
        }
        let b = d[*pos];
        *pos += 1;
        if shift == 9 && b > 1 {
            return Err((start, "varint longer than 64 bits".into()));
        }
        v |= u64::from(b & 0x7f) << (7 * shift);
        if b & 0x80 == 0 {
            return Ok(v);
        }
    }
    Err((start, "varint longer than 10 bytes".into()))
}

fn fixed<const N: usize>(d: &[u8], pos: &mut usize, end: usize) -> Result<[u8; N], Fault> {
    if end - *pos < N {
        return Err((
            *pos,
            format!("{N}-byte value runs past the end of its message"),
        ));
    }
    let mut b = [0u8; N];
    b.copy_from_slice(&d[*pos..*pos + N]);
    *pos += N;
    Ok(b)
}

/// The end of a length-delimited field that starts at `pos` (after its length).
fn len_end(d: &[u8], pos: &mut usize, end: usize) -> Result<usize, Fault> {
    let at = *pos;
    let n = varint(d, pos, end)?;
    match usize::try_from(n) {
        Ok(n) if n <= end - *pos => Ok(*pos + n),
        _ => Err((
            at,
            format!(
                "length {n} runs past the end of its message ({} bytes left)",
                end - *pos
            ),
        )),
    }
}

fn read(d: &[u8], pos: &mut usize, end: usize, s: Scalar) -> Result<Num, Fault> {
    Ok(match s {
        Scalar::Double => Num::F(f64::from_le_bytes(fixed(d, pos, end)?)),
        Scalar::Float => Num::F(f64::from(f32::from_le_bytes(fixed(d, pos, end)?))),
        Scalar::Fixed32 => Num::U(u64::from(u32::from_le_bytes(fixed(d, pos, end)?))),
        Scalar::Sfixed32 => Num::I(i64::from(i32::from_le_bytes(fixed(d, pos, end)?))),
        Scalar::Fixed64 => Num::U(u64::from_le_bytes(fixed(d, pos, end)?)),
        Scalar::Sfixed64 => Num::I(i64::from_le_bytes(fixed(d, pos, end)?)),
        Scalar::Int32 | Scalar::Enum => Num::I(i64::from(varint(d, pos, end)? as i32)),
        Scalar::Int64 => Num::I(varint(d, pos, end)? as i64),
        Scalar::Uint32 => Num::U(u64::from(varint(d, pos, end)? as u32)),
        Scalar::Uint64 => Num::U(varint(d, pos, end)?),
        Scalar::Sint32 => {
            let v = varint(d, pos, end)? as u32;
            Num::I(i64::from((v >> 1) as i32 ^ -((v & 1) as i32)))
        }
        Scalar::Sint64 => {
            let v = varint(d, pos, end)?;
            Num::I((v >> 1) as i64 ^ -((v & 1) as i64))
        }
        Scalar::Bool => Num::U(u64::from(varint(d, pos, end)? != 0)),
    })
}

/// Skips one field of wire type `wt` (groups up to their matching end tag).
fn skip(d: &[u8], pos: &mut usize, end: usize, wt: u8, number: u64) -> Result<(), Fault> {
    let at = *pos;
    match wt {
        0 => {
            varint(d, pos, end)?;
        }
        1 => {
            fixed::<8>(d, pos, end)?;
        }
        2 => *pos = len_end(d, pos, end)?,
        5 => {
            fixed::<4>(d, pos, end)?;
        }
        3 => {
            // A group: nested fields until the end-group tag of the same number. Each
            // tag consumes at least one byte, so the walk ends with the message.
            let mut open = vec![number];
            while let Some(&top) = open.last() {
                let tag_at = *pos;
                let tag = varint(d, pos, end)?;
                let (n, w) = (tag >> 3, (tag & 7) as u8);
                match w {
                    3 => open.push(n),
                    4 if n == top => {
                        open.pop();
                    }
                    4 => return Err((tag_at, format!("end of group {n} inside group {top}"))),
                    _ => skip(d, pos, end, w, n)?,
                }
            }
        }
        _ => return Err((at, format!("invalid wire type {wt} of field {number}"))),
    }
    Ok(())
}

fn wrong_wire(at: usize, number: u64, wt: u8, want: &str) -> Fault {
    (
        at,
        format!("field {number} has wire type {wt}, its schema type is {want}"),
    )
}

impl ProtoPlan {
    /// Decodes one payload.
    pub(in crate::ingest::decode) fn extract(
        &self,
        data: &[u8],
        values: &mut [Option<f64>],
    ) -> Result<Option<i64>, Fault> {
        values.iter_mut().for_each(|v| *v = None);
        let mut c_buf = [0usize; 16];
        let mut c_vec = Vec::new();
        let counters: &mut [usize] = if self.n_counters <= 16 {
            &mut c_buf[..self.n_counters]
        } else {
            c_vec.resize(self.n_counters, 0);
            &mut c_vec
        };
        let mut f_buf = [false; 16];
        let mut f_vec = Vec::new();
        let found: &mut [bool] = if self.n_anchors <= 16 {
            &mut f_buf[..self.n_anchors]
        } else {
            f_vec.resize(self.n_anchors, false);
            &mut f_vec
        };
        let mut st = State {
            values,
            counters,
            found,
            sec: 0,
            nsec: 0,
        };
        run(data, 0, data.len(), &self.root, &mut st)?;
        for &(i, d, anchor) in &self.defaults {
            if st.values[i].is_none() && anchor.is_none_or(|a| st.found[a]) {
                st.values[i] = Some(d);
            }
        }
        if self.has_time {
            return crate::ingest::decode::stamp_ns(st.sec, st.nsec, data.len()).map(Some);
        }
        Ok(None)
    }
}

fn put(st: &mut State<'_>, outs: &[Out], v: Num) {
    for o in outs {
        match o {
            Out::Field(i) => st.values[*i] = Some(v.f64()),
            Out::Sec | Out::Nsec => {
                let x = match v {
                    Num::I(x) => x,
                    Num::U(x) => i64::try_from(x).unwrap_or(i64::MAX),
                    Num::F(x) => x as i64,
                };
                if *o == Out::Sec {
                    st.sec = x;
                } else {
                    st.nsec = x;
                }
            }
        }
    }
}

/// Walks the message in `d[pos..end]` with `node`.
fn run(d: &[u8], mut pos: usize, end: usize, node: &Node, st: &mut State<'_>) -> Result<(), Fault> {
    st.counters[node.counters.clone()]
        .iter_mut()
        .for_each(|c| *c = 0);
    while pos < end {
        let tag_at = pos;
        let tag = varint(d, &mut pos, end)?;
        let (number, wt) = (tag >> 3, (tag & 7) as u8);
        if number == 0 || number > MAX_FIELD {
            return Err((tag_at, format!("invalid field number {number}")));
        }
        let Some(action) = node.find(number) else {
            if wt == 4 {
                return Err((tag_at, format!("end of group {number} without its start")));
            }
            skip(d, &mut pos, end, wt, number)?;
            continue;
        };
        match action {
            Action::Scalar(s, outs) => {
                if wt != s.wire() {
                    return Err(wrong_wire(tag_at, number, wt, s.name()));
                }
                let v = read(d, &mut pos, end, *s)?;
                put(st, outs, v);
            }
            Action::Msg(sub) => {
                if wt != 2 {
                    return Err(wrong_wire(tag_at, number, wt, "a message"));
                }
                let stop = len_end(d, &mut pos, end)?;
                run(d, pos, stop, sub, st)?;
                pos = stop;
            }
            Action::RepScalar { s, picks, counter } => {
                let one = |st: &mut State<'_>, v: Num| {
                    let i = st.counters[*counter];
                    st.counters[*counter] += 1;
                    if let Ok(k) = picks.binary_search_by_key(&i, |(j, _)| *j) {
                        put(st, &picks[k].1, v);
                    }
                };
                if wt == 2 {
                    let stop = len_end(d, &mut pos, end)?;
                    while pos < stop {
                        let v = read(d, &mut pos, stop, *s)?;
                        one(st, v);
                    }
                } else if wt == s.wire() {
                    let v = read(d, &mut pos, end, *s)?;
                    one(st, v);
                } else {
                    return Err(wrong_wire(tag_at, number, wt, s.name()));
                }
            }
            Action::RepMsg { picks, counter } => {
                if wt != 2 {
                    return Err(wrong_wire(tag_at, number, wt, "a message"));
                }
                let stop = len_end(d, &mut pos, end)?;
                let i = st.counters[*counter];
                st.counters[*counter] += 1;
                if let Ok(k) = picks.binary_search_by_key(&i, |(j, _, _)| *j) {
                    let (_, sub, anchor) = &picks[k];
                    st.found[*anchor] = true;
                    run(d, pos, stop, sub, st)?;
                }
                pos = stop;
            }
        }
    }
    Ok(())
}
