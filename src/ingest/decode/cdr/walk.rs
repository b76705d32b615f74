//! The CDR walk of a compiled [`CdrPlan`]: the encapsulation header, aligned primitive
//! reads in either byte order, and the skipping of unwanted fields, each bounds-checked
//! with the offset of the read that does not fit in the fault.

use super::{Base, CdrPlan, Dim, Node, Out, Pick, Prim, Step};
use crate::ingest::decode::Fault;

/// A bounds-checked CDR cursor over a whole payload (header included).
struct Reader<'a> {
    d: &'a [u8],
    pos: usize,
    le: bool,
}

impl<'a> Reader<'a> {
    fn left(&self) -> usize {
        self.d.len().saturating_sub(self.pos)
    }

    fn short(&self, need: usize, what: &str) -> Fault {
        (
            self.pos,
            format!(
                "{what} needs {need} bytes, the message has {} left",
                self.left()
            ),
        )
    }

    /// Skips padding to a multiple of `n` counted from the end of the 4-byte header.
    fn align(&mut self, n: usize) -> Result<(), Fault> {
        let pad = (n - (self.pos - 4) % n) % n;
        if pad > self.left() {
            return Err(self.short(pad, "alignment padding"));
        }
        self.pos += pad;
        Ok(())
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], Fault> {
        if n > self.left() {
            return Err(self.short(n, what));
        }
        let s = &self.d[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn bytes<const N: usize>(&mut self, what: &str) -> Result<[u8; N], Fault> {
        let s = self.take(N, what)?;
        let mut b = [0u8; N];
        b.copy_from_slice(s);
        if self.le == cfg!(target_endian = "big") {
            b.reverse();
        }
        Ok(b)
    }

    fn u32(&mut self, what: &str) -> Result<u32, Fault> {
        self.align(4)?;
        Ok(u32::from_ne_bytes(self.bytes::<4>(what)?))
    }

    /// A primitive widened to f64 (bool 0/1).
    fn prim(&mut self, p: Prim) -> Result<f64, Fault> {
        self.align(p.size())?;
        let w = p.name();
        Ok(match p {
            Prim::Bool => f64::from(u8::from(self.take(1, w)?[0] != 0)),
            Prim::Byte | Prim::Char | Prim::U8 => f64::from(self.take(1, w)?[0]),
            Prim::I8 => f64::from(self.take(1, w)?[0] as i8),
            Prim::I16 => f64::from(i16::from_ne_bytes(self.bytes(w)?)),
            Prim::U16 => f64::from(u16::from_ne_bytes(self.bytes(w)?)),
            Prim::I32 => f64::from(i32::from_ne_bytes(self.bytes(w)?)),
            Prim::U32 => f64::from(u32::from_ne_bytes(self.bytes(w)?)),
            Prim::I64 => i64::from_ne_bytes(self.bytes(w)?) as f64,
            Prim::U64 => u64::from_ne_bytes(self.bytes(w)?) as f64,
            Prim::F32 => f64::from(f32::from_ne_bytes(self.bytes(w)?)),
            Prim::F64 => f64::from_ne_bytes(self.bytes(w)?),
        })
    }

    /// An integer primitive exactly (time stamps).
    fn int(&mut self, p: Prim) -> Result<i64, Fault> {
        self.align(p.size())?;
        let at = self.pos;
        let w = p.name();
        Ok(match p {
            Prim::Byte | Prim::Char | Prim::U8 => i64::from(self.take(1, w)?[0]),
            Prim::I8 => i64::from(self.take(1, w)?[0] as i8),
            Prim::I16 => i64::from(i16::from_ne_bytes(self.bytes(w)?)),
            Prim::U16 => i64::from(u16::from_ne_bytes(self.bytes(w)?)),
            Prim::I32 => i64::from(i32::from_ne_bytes(self.bytes(w)?)),
            Prim::U32 => i64::from(u32::from_ne_bytes(self.bytes(w)?)),
            Prim::I64 => i64::from_ne_bytes(self.bytes(w)?),
            Prim::U64 => i64::try_from(u64::from_ne_bytes(self.bytes(w)?))
                .map_err(|_| (at, "uint64 time value beyond int64".to_string()))?,
            Prim::Bool | Prim::F32 | Prim::F64 => {
                return Err((at, format!("{w} is not an integer time field")))
            }
        })
    }
}

/// The decoded time parts and the field outputs of one message.
struct Sink<'v> {
    values: &'v mut [Option<f64>],
    sec: i64,
    nsec: i64,
}

impl CdrPlan {
    /// Decodes one payload (header included).
    pub(in crate::ingest::decode) fn extract(
        &self,
        data: &[u8],
        values: &mut [Option<f64>],
    ) -> Result<Option<i64>, Fault> {
        if data.len() < 4 {
            return Err((
                0,
                format!("{} bytes, shorter than the 4-byte CDR header", data.len()),
            ));
        }
        let le = match (data[0], data[1]) {
            (0, 0) => false,
            (0, 1) => true,
            (0, 2) | (0, 3) => {
                return Err((0, "parameter-list CDR (PL_CDR) is not supported".into()))
            }
            (0, 6..=11) => return Err((0, "XCDR2 encapsulation is not supported".into())),
            (a, b) => return Err((0, format!("unknown CDR encapsulation {a:02x} {b:02x}"))),
        };
        values.iter_mut().for_each(|v| *v = None);
        let mut r = Reader {
            d: data,
            pos: 4,
            le,
        };
        let mut sink = Sink {
            values,
            sec: 0,
            nsec: 0,
        };
        self.run(&mut r, &self.root, &mut sink)?;
        if self.has_time {
            return crate::ingest::decode::stamp_ns(sink.sec, sink.nsec, r.pos).map(Some);
        }
        Ok(None)
    }

    fn put(r: &mut Reader<'_>, p: Prim, outs: &[Out], sink: &mut Sink<'_>) -> Result<(), Fault> {
        if outs.iter().any(|o| !matches!(o, Out::Field(_))) {
            let v = r.int(p)?;
            for o in outs {
                match o {
                    Out::Field(i) => sink.values[*i] = Some(v as f64),
                    Out::Sec => sink.sec = v,
                    Out::Nsec => sink.nsec = v,
                }
            }
        } else {
            let v = r.prim(p)?;
            for o in outs {
                if let Out::Field(i) = o {
                    sink.values[*i] = Some(v);
                }
            }
        }
        Ok(())
    }

    fn run(&self, r: &mut Reader<'_>, node: &Node, sink: &mut Sink<'_>) -> Result<(), Fault> {
        for step in &node.steps {
            match step {
                Step::Skip(base, dim) => self.skip_field(r, *base, *dim)?,
                Step::Leaf(p, outs) => Self::put(r, *p, outs, sink)?,
                Step::Msg(sub) => self.run(r, sub, sink)?,
                Step::Array {
                    base,
                    dim,
                    picks,
                    tail,
                } => {
                    let n = self.count(r, *dim)?;
                    self.check_room(r, *base, n)?;
                    match base {
                        Base::Prim(p) => {
                            if n > 0 {
                                r.align(p.size())?;
                                // Alignment may have used some of the room checked above.
                                if n * p.size() > r.left() {
                                    return Err(r.short(n * p.size(), "array"));
                                }
                            }
                            let start = r.pos;
                            for (i, pick) in picks {
                                if *i >= n {
                                    break;
                                }
                                r.pos = start + i * p.size();
                                if let Pick::Leaf(outs) = pick {
                                    Self::put(r, *p, outs, sink)?;
                                }
                            }
                            r.pos = start + n * p.size();
                        }
                        _ => {
                            let mut next = 0;
                            for (i, pick) in picks {
                                if *i >= n {
                                    break;
                                }
                                for _ in next..*i {
                                    self.skip_one(r, *base)?;
                                }
                                match pick {
                                    Pick::Msg(sub) => self.run(r, sub, sink)?,
                                    Pick::Leaf(_) => self.skip_one(r, *base)?,
                                }
                                next = i + 1;
                            }
                            let done = picks.last().is_some_and(|(i, _)| *i < n);
                            if !(*tail && done) {
                                for _ in next.min(n)..n {
                                    self.skip_one(r, *base)?;
                                }
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// The element count of an array field (a sequence's count is checked against its bound).
    fn count(&self, r: &mut Reader<'_>, dim: Dim) -> Result<usize, Fault> {
        match dim {
            Dim::Fixed(n) => Ok(n),
            Dim::Bounded(b) => {
                let at = r.pos;
                let n = r.u32("sequence length")? as usize;
                if n > b {
                    return Err((
                        at,
                        format!("sequence of {n} elements exceeds its bound {b}"),
                    ));
                }
                Ok(n)
            }
            Dim::Unbounded => Ok(r.u32("sequence length")? as usize),
        }
    }

    /// Refuses a count whose elements cannot fit in the bytes left.
    fn check_room(&self, r: &Reader<'_>, base: Base, n: usize) -> Result<(), Fault> {
        let each = match base {
            Base::Prim(p) => p.size(),
            Base::Str(_) | Base::WStr => 4,
            Base::Msg(m) => self.schema.min_size[m],
        };
        match each.checked_mul(n) {
            Some(need) if need <= r.left() => Ok(()),
            _ => Err((
                r.pos,
                format!(
                    "{n} array elements cannot fit in the {} bytes left",
                    r.left()
                ),
            )),
        }
    }

    fn skip_field(&self, r: &mut Reader<'_>, base: Base, dim: Option<Dim>) -> Result<(), Fault> {
        let Some(dim) = dim else {
            return self.skip_one(r, base);
        };
        let n = self.count(r, dim)?;
        self.check_room(r, base, n)?;
        match base {
            Base::Prim(p) => {
                if n > 0 {
                    r.align(p.size())?;
                    r.take(n * p.size(), "array")?;
                }
            }
            Base::Msg(m) if self.schema.min_size[m] == 0 => {} // nothing on the wire
            _ => {
                for _ in 0..n {
                    self.skip_one(r, base)?;
                }
            }
        }
        Ok(())
    }

    fn skip_one(&self, r: &mut Reader<'_>, base: Base) -> Result<(), Fault> {
        match base {
            Base::Prim(p) => {
                r.align(p.size())?;
                r.take(p.size(), p.name())?;
            }
            Base::Str(_) => {
                let n = r.u32("string length")? as usize;
                r.take(n, "string")?;
            }
            Base::WStr => return Err((r.pos, "wstring fields are not supported".into())),
            Base::Msg(m) => {
                for f in &self.schema.reg.defs[m].fields {
                    self.skip_field(r, f.base, f.dim)?;
                }
            }
        }
        Ok(())
    }
}
