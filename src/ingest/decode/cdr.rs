//! ROS 2 CDR payloads (`cdr` message encoding, `ros2msg` schema): the compiled plan that
//! pulls the wanted fields out of one message in a single forward pass.
//!
//! Wire format (OMG CDR / XCDR1, as rmw and mcap-ros2-support write it): a 4-byte
//! encapsulation header (`00 00` big endian, `00 01` little endian, then two option
//! bytes), then the fields in schema order, each primitive aligned to its size (at most
//! 8) relative to the first byte after the header. Strings are a `uint32` length that
//! counts the terminating NUL, then the bytes; sequences (`T[]`, `T[<=N]`) a `uint32`
//! count, then the elements; fixed arrays only the elements. A non-empty array of
//! primitives is aligned once before its first element. Nested messages are inline.
//!
//! The plan reads only what it must: arrays of primitives and strings are skipped in
//! O(1), fields after the last wanted one are not visited. Every length is checked
//! against the bytes left before it is used, so a corrupt length is an error at its
//! offset, never an allocation or a long loop.

mod walk;

use super::path::{self, Out, Seg, WantVal};
use super::ros2msg::{self, Base, Dim, Prim, Registry};
use super::{ChannelSchema, DecodeError, Leaf, NSEC_NAMES, SEC_NAMES};

/// Listing stops after this many leaves (a hostile schema can nest combinatorially).
const MAX_LEAVES: usize = 10_000;

/// A parsed `ros2msg` schema.
#[derive(Debug)]
pub struct CdrSchema {
    name: String,
    reg: Registry,
    /// Fewest bytes a value of each type can take (alignment not counted).
    min_size: Vec<usize>,
}

/// What to do with one field of a message, in wire order.
#[derive(Debug)]
enum Step {
    Skip(Base, Option<Dim>),
    Leaf(Prim, Vec<Out>),
    Msg(Node),
    /// An array with wanted elements (sorted by index); `tail`: nothing is wanted after
    /// the last pick, so the rest of the array need not be walked.
    Array {
        base: Base,
        dim: Dim,
        picks: Vec<(usize, Pick)>,
        tail: bool,
    },
}

#[derive(Debug)]
enum Pick {
    Leaf(Vec<Out>),
    Msg(Node),
}

/// A message's fields up to the last one the plan needs (all of them when something
/// follows the message on the wire).
#[derive(Debug)]
struct Node {
    steps: Vec<Step>,
}

/// The compiled field paths of a CDR channel.
#[derive(Debug)]
pub struct CdrPlan {
    schema: CdrSchemaRef,
    root: Node,
    has_time: bool,
}

/// The types a plan skips through (a copy of the schema's table: plans outlive nothing).
#[derive(Debug)]
struct CdrSchemaRef {
    reg: Registry,
    min_size: Vec<usize>,
}

type Want = path::Want<usize>;

fn min_sizes(reg: &Registry) -> Vec<usize> {
    // Types are acyclic: resolve by repeated passes in dependency order (bounded by the
    // number of types).
    let mut size: Vec<Option<usize>> = vec![None; reg.defs.len()];
    for _ in 0..=reg.defs.len() {
        for d in 0..reg.defs.len() {
            if size[d].is_some() {
                continue;
            }
            let mut total = Some(0usize);
            for f in &reg.defs[d].fields {
                let one = match f.base {
                    Base::Prim(p) => Some(p.size()),
                    Base::Str(_) | Base::WStr => Some(4),
                    Base::Msg(m) => size[m],
                };
                let v = match (f.dim, one) {
                    (_, None) => None,
                    (None, Some(s)) => Some(s),
                    (Some(Dim::Fixed(n)), Some(s)) => Some(s.saturating_mul(n)),
                    (Some(_), Some(_)) => Some(4),
                };
                total = match (total, v) {
                    (Some(t), Some(v)) => Some(t.saturating_add(v)),
                    _ => None,
                };
            }
            size[d] = total;
        }
    }
    size.into_iter().map(|s| s.unwrap_or(0)).collect()
}

impl CdrSchema {
    /// Parses the channel's `ros2msg` schema.
    pub fn parse(ch: &ChannelSchema<'_>) -> Result<CdrSchema, DecodeError> {
        let err = |msg: String| DecodeError::Schema {
            topic: ch.topic.to_string(),
            schema: ch.schema_name.to_string(),
            msg,
        };
        if ch.schema_name.is_empty() {
            return Err(err("the channel has no schema name".into()));
        }
        let text = std::str::from_utf8(ch.schema_data)
            .map_err(|e| err(format!("schema text is not UTF-8: {e}")))?;
        let reg = ros2msg::parse(ch.schema_name, text).map_err(err)?;
        let min_size = min_sizes(&reg);
        Ok(CdrSchema {
            name: ch.schema_name.to_string(),
            reg,
            min_size,
        })
    }

    /// The type table (for tests and `inspect`).
    pub fn registry(&self) -> &Registry {
        &self.reg
    }

    /// Every numeric (and bool) leaf in wire order.
    pub fn leaves(&self) -> Vec<Leaf> {
        let mut out = Vec::new();
        let mut prefix = Vec::new();
        let mut dims = Vec::new();
        self.leaves_of(self.reg.root, &mut prefix, &mut dims, &mut out);
        out
    }

    fn leaves_of(
        &self,
        d: usize,
        prefix: &mut Vec<String>,
        dims: &mut Vec<Option<usize>>,
        out: &mut Vec<Leaf>,
    ) {
        for f in &self.reg.defs[d].fields {
            if out.len() >= MAX_LEAVES {
                return;
            }
            prefix.push(f.name.clone());
            if let Some(dim) = f.dim {
                prefix.push("*".into());
                dims.push(match dim {
                    Dim::Fixed(n) => Some(n),
                    _ => None,
                });
            }
            match f.base {
                Base::Prim(p) => out.push(Leaf {
                    path: prefix.join("."),
                    ty: p.name(),
                    dims: dims.clone(),
                }),
                Base::Msg(m) => self.leaves_of(m, prefix, dims, out),
                Base::Str(_) | Base::WStr => {}
            }
            if f.dim.is_some() {
                prefix.pop();
                dims.pop();
            }
            prefix.pop();
        }
    }

    /// Resolves the paths against the schema.
    pub fn compile(
        &self,
        topic: &str,
        fields: &[&str],
        time_field: Option<&str>,
    ) -> Result<CdrPlan, DecodeError> {
        let mut want = Want::default();
        for (i, f) in fields.iter().enumerate() {
            self.insert(topic, &mut want, f, Out::Field(i), false)?;
        }
        if let Some(t) = time_field {
            self.insert(topic, &mut want, t, Out::Sec, true)?;
        }
        let root = self.lower(self.reg.root, &want, true);
        Ok(CdrPlan {
            schema: CdrSchemaRef {
                reg: self.reg.clone(),
                min_size: self.min_size.clone(),
            },
            root,
            has_time: time_field.is_some(),
        })
    }

    /// Adds one path to the tree; `time`: the path names a time message, whose second
    /// and nanosecond fields are added instead.
    fn insert(
        &self,
        topic: &str,
        root: &mut Want,
        p: &str,
        out: Out,
        time: bool,
    ) -> Result<(), DecodeError> {
        let fail = |msg: String| DecodeError::Field {
            topic: topic.to_string(),
            path: p.to_string(),
            msg,
        };
        let segs = path::split(p).ok_or_else(|| fail("empty path segment".into()))?;
        let field_names = |d: usize| -> Vec<String> {
            self.reg.defs[d]
                .fields
                .iter()
                .map(|f| f.name.clone())
                .collect()
        };
        let mut d = self.reg.root;
        let mut node = root;
        let mut k = 0;
        loop {
            let def = &self.reg.defs[d];
            let at = path::prefix(&segs, k);
            let scope = if at.is_empty() {
                self.name.clone()
            } else {
                format!("'{at}' ({})", def.name)
            };
            let name = match &segs[k] {
                Seg::Name(n) => n,
                Seg::Index(i) => {
                    return Err(fail(format!(
                        "{scope} is a message, not an array: no element {i}"
                    )))
                }
            };
            let Some(fi) = def.fields.iter().position(|f| &f.name == name) else {
                return Err(fail(format!(
                    "{scope} has no field '{name}'{}",
                    path::hint(name, &field_names(d))
                )));
            };
            let f = &def.fields[fi];
            k += 1;
            let index = match f.dim {
                None => None,
                Some(dim) => {
                    let here = path::prefix(&segs, k);
                    let Some(Seg::Index(i)) = segs.get(k) else {
                        return Err(fail(format!(
                            "'{here}' is an array: add an element index, e.g. '{here}.0'"
                        )));
                    };
                    if let Dim::Fixed(n) | Dim::Bounded(n) = dim {
                        if *i >= n {
                            return Err(fail(format!(
                                "'{here}' has at most {n} elements, index {i} is beyond it"
                            )));
                        }
                    }
                    k += 1;
                    Some(*i)
                }
            };
            let here = path::prefix(&segs, k);
            let last = k == segs.len();
            let make = match f.base {
                Base::Str(_) | Base::WStr => {
                    return Err(fail(format!("'{here}' is a string, not a number")))
                }
                Base::Prim(p) if !last => {
                    return Err(fail(format!(
                        "'{here}' is a {}, it has no field '{}'",
                        p.name(),
                        segs[k].text()
                    )))
                }
                Base::Prim(p) if time => {
                    return Err(fail(format!(
                        "'{here}' is a {}, a time field must be a time message (sec, nanosec)",
                        p.name()
                    )))
                }
                Base::Msg(m) if last && !time => {
                    return Err(fail(format!(
                        "'{here}' is a message ({}), not a number; its fields: {}",
                        self.reg.defs[m].name,
                        field_names(m).join(", ")
                    )))
                }
                Base::Prim(_) => || WantVal::Leaf(Vec::new()),
                Base::Msg(_) => || WantVal::Msg(Want::default()),
            };
            let wf = node.fields.entry(fi).or_default();
            let val = match index {
                None => wf.whole.get_or_insert_with(make),
                Some(i) => wf.elems.entry(i).or_insert_with(make),
            };
            match (val, f.base) {
                (WantVal::Leaf(v), _) => {
                    v.push(out);
                    return Ok(());
                }
                (WantVal::Msg(w), Base::Msg(m)) => {
                    if last {
                        return self.insert_time(m, w, &fail, &here);
                    }
                    d = m;
                    node = w;
                }
                (WantVal::Msg(_), _) => return Err(fail("conflicting uses of one field".into())),
            }
        }
    }

    /// The second and nanosecond leaves of time message `d`.
    fn insert_time(
        &self,
        d: usize,
        node: &mut Want,
        fail: &dyn Fn(String) -> DecodeError,
        here: &str,
    ) -> Result<(), DecodeError> {
        let def = &self.reg.defs[d];
        let find = |names: &[&str]| {
            def.fields.iter().position(|f| {
                names.contains(&f.name.as_str())
                    && f.dim.is_none()
                    && matches!(f.base, Base::Prim(p) if p.is_integer())
            })
        };
        let (Some(s), Some(n)) = (find(&SEC_NAMES), find(&NSEC_NAMES)) else {
            return Err(fail(format!(
                "'{here}' ({}) is not a time message: it needs integer 'sec' and 'nanosec' fields",
                def.name
            )));
        };
        for (fi, out) in [(s, Out::Sec), (n, Out::Nsec)] {
            node.leaf(fi, out).map_err(fail)?;
        }
        Ok(())
    }

    /// The steps of message `d` for the wanted tree `w`; `tail`: nothing follows this
    /// message on the wire that the plan needs, so its steps end at its last wanted field.
    fn lower(&self, d: usize, w: &Want, tail: bool) -> Node {
        let fields = &self.reg.defs[d].fields;
        let last_wanted = w.fields.keys().next_back().copied();
        let end = match (tail, last_wanted) {
            (true, Some(l)) => l + 1,
            (true, None) => 0,
            (false, _) => fields.len(),
        };
        let lower_val = |v: &WantVal<usize>, base: Base, tail: bool| match (v, base) {
            (WantVal::Msg(sub), Base::Msg(m)) => Pick::Msg(self.lower(m, sub, tail)),
            (WantVal::Leaf(outs), _) => Pick::Leaf(outs.clone()),
            (WantVal::Msg(_), _) => Pick::Leaf(Vec::new()),
        };
        let mut steps = Vec::with_capacity(end);
        for (fi, f) in fields.iter().enumerate().take(end) {
            let is_tail = tail && Some(fi) == last_wanted;
            let step = match (w.fields.get(&fi), f.dim) {
                (None, dim) => Step::Skip(f.base, dim),
                (Some(wf), None) => {
                    match wf.whole.as_ref().map(|v| lower_val(v, f.base, is_tail)) {
                        Some(Pick::Leaf(outs)) => match f.base {
                            Base::Prim(p) => Step::Leaf(p, outs),
                            _ => Step::Skip(f.base, None),
                        },
                        Some(Pick::Msg(node)) => Step::Msg(node),
                        None => Step::Skip(f.base, None),
                    }
                }
                (Some(wf), Some(dim)) => {
                    let n = wf.elems.len();
                    let picks = wf
                        .elems
                        .iter()
                        .enumerate()
                        .map(|(j, (&i, v))| (i, lower_val(v, f.base, is_tail && j + 1 == n)))
                        .collect();
                    Step::Array {
                        base: f.base,
                        dim,
                        picks,
                        tail: is_tail,
                    }
                }
            };
            steps.push(step);
        }
        Node { steps }
    }
}
