//! Protobuf payloads (`protobuf` message encoding, FileDescriptorSet schema): the schema
//! through `prost-reflect` (`DescriptorPool::decode`, the message by the schema name),
//! the payload by a compiled plan that walks the wire format once.
//!
//! Semantics are those of a protobuf reader: the last occurrence of a singular field
//! wins (a repeated occurrence of a message field merges into it), repeated scalars may
//! arrive packed or not, elements of a repeated field are counted across occurrences,
//! and a field absent from the message reads as its default (zero, or a proto2
//! `[default = …]`; an absent message's fields likewise). Only an element index beyond
//! a repeated field's length is missing (`None`). Unknown fields (and groups) are
//! skipped. Every varint and length is checked against the bytes left.

mod wire;

use prost_reflect::{DescriptorPool, FieldDescriptor, Kind, MessageDescriptor, Value};

use super::path::{self, Out, Seg, WantVal};
use super::{ChannelSchema, DecodeError, Leaf, NSEC_NAMES, SEC_NAMES};

/// Recursive message types are listed to this depth.
const MAX_LIST_DEPTH: usize = 8;
/// Listing stops after this many leaves.
const MAX_LEAVES: usize = 10_000;
/// The largest valid field number.
const MAX_FIELD: u64 = (1 << 29) - 1;

/// A protobuf schema: the message descriptor named by the channel's schema.
#[derive(Debug)]
pub struct ProtoSchema {
    desc: MessageDescriptor,
}

/// A numeric protobuf type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    Double,
    Float,
    Int32,
    Int64,
    Uint32,
    Uint64,
    Sint32,
    Sint64,
    Fixed32,
    Fixed64,
    Sfixed32,
    Sfixed64,
    Bool,
    Enum,
}

impl Scalar {
    fn of(kind: &Kind) -> Option<Scalar> {
        Some(match kind {
            Kind::Double => Scalar::Double,
            Kind::Float => Scalar::Float,
            Kind::Int32 => Scalar::Int32,
            Kind::Int64 => Scalar::Int64,
            Kind::Uint32 => Scalar::Uint32,
            Kind::Uint64 => Scalar::Uint64,
            Kind::Sint32 => Scalar::Sint32,
            Kind::Sint64 => Scalar::Sint64,
            Kind::Fixed32 => Scalar::Fixed32,
            Kind::Fixed64 => Scalar::Fixed64,
            Kind::Sfixed32 => Scalar::Sfixed32,
            Kind::Sfixed64 => Scalar::Sfixed64,
            Kind::Bool => Scalar::Bool,
            Kind::Enum(_) => Scalar::Enum,
            Kind::String | Kind::Bytes | Kind::Message(_) => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            Scalar::Double => "double",
            Scalar::Float => "float",
            Scalar::Int32 => "int32",
            Scalar::Int64 => "int64",
            Scalar::Uint32 => "uint32",
            Scalar::Uint64 => "uint64",
            Scalar::Sint32 => "sint32",
            Scalar::Sint64 => "sint64",
            Scalar::Fixed32 => "fixed32",
            Scalar::Fixed64 => "fixed64",
            Scalar::Sfixed32 => "sfixed32",
            Scalar::Sfixed64 => "sfixed64",
            Scalar::Bool => "bool",
            Scalar::Enum => "enum",
        }
    }

    /// The wire type of one value.
    fn wire(self) -> u8 {
        match self {
            Scalar::Double | Scalar::Fixed64 | Scalar::Sfixed64 => 1,
            Scalar::Float | Scalar::Fixed32 | Scalar::Sfixed32 => 5,
            _ => 0,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::Double | Scalar::Float | Scalar::Bool)
    }
}

/// A decoded scalar, exact until it is widened.
#[derive(Debug, Clone, Copy)]
enum Num {
    I(i64),
    U(u64),
    F(f64),
}

impl Num {
    fn f64(self) -> f64 {
        match self {
            Num::I(v) => v as f64,
            Num::U(v) => v as f64,
            Num::F(v) => v,
        }
    }
}

#[derive(Debug)]
enum Action {
    Scalar(Scalar, Vec<Out>),
    Msg(Node),
    /// Wanted elements of a repeated scalar (sorted by index); `counter`: its element
    /// count's slot in the walk's counters.
    RepScalar {
        s: Scalar,
        picks: Vec<(usize, Vec<Out>)>,
        counter: usize,
    },
    /// Wanted elements of a repeated message, each with its anchor (set when found, so
    /// the element's absent fields read as defaults).
    RepMsg {
        picks: Vec<(usize, Node, usize)>,
        counter: usize,
    },
}

/// The wanted fields of one message, by field number (sorted).
#[derive(Debug)]
struct Node {
    actions: Vec<(u32, Action)>,
    /// The counters this node's repeated actions use (reset on entry).
    counters: std::ops::Range<usize>,
}

impl Node {
    fn find(&self, number: u64) -> Option<&Action> {
        if self.actions.len() <= 8 {
            return self
                .actions
                .iter()
                .find(|(n, _)| u64::from(*n) == number)
                .map(|(_, a)| a);
        }
        let n = u32::try_from(number).ok()?;
        self.actions
            .binary_search_by_key(&n, |(k, _)| *k)
            .ok()
            .map(|i| &self.actions[i].1)
    }
}

/// The compiled field paths of a protobuf channel.
#[derive(Debug)]
pub struct ProtoPlan {
    root: Node,
    n_counters: usize,
    n_anchors: usize,
    /// (field, default, anchor): the value of a field the message does not carry.
    defaults: Vec<(usize, f64, Option<usize>)>,
    has_time: bool,
}

type Want = path::Want<u32>;

fn default_f64(f: &FieldDescriptor) -> f64 {
    match f.default_value() {
        Value::Bool(b) => f64::from(u8::from(b)),
        Value::I32(v) | Value::EnumNumber(v) => f64::from(v),
        Value::I64(v) => v as f64,
        Value::U32(v) => f64::from(v),
        Value::U64(v) => v as f64,
        Value::F32(v) => f64::from(v),
        Value::F64(v) => v,
        _ => 0.0,
    }
}

std::thread_local! {
    static GUARDED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f`, turning a panic into `None`. prost-reflect 0.16.5 indexes out of bounds
/// while labelling some errors of a malformed FileDescriptorSet (found by fuzzing, kept in
/// `tests/it/fuzz/regressions.rs`); a hostile schema must be an error, not a crash. The
/// panic message of a guarded call is not printed (a hook installed once passes every
/// other panic to the hook that was there before).
fn guarded<T>(f: impl FnOnce() -> T) -> Option<T> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !GUARDED.with(|g| g.get()) {
                prev(info);
            }
        }));
    });
    GUARDED.with(|g| g.set(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    GUARDED.with(|g| g.set(false));
    r.ok()
}

impl ProtoSchema {
    /// Decodes the channel's FileDescriptorSet and finds the schema's message in it.
    pub fn parse(ch: &ChannelSchema<'_>) -> Result<ProtoSchema, DecodeError> {
        let err = |msg: String| DecodeError::Schema {
            topic: ch.topic.to_string(),
            schema: ch.schema_name.to_string(),
            msg,
        };
        let malformed = || {
            err(
                "a malformed FileDescriptorSet (prost-reflect fails on it while reporting \
                 an inconsistency)"
                    .to_string(),
            )
        };
        let pool = match guarded(|| DescriptorPool::decode(ch.schema_data)).ok_or_else(malformed)? {
            Ok(p) => p,
            Err(first) => {
                // Sets that leave out the well-known types they import.
                let mut p = DescriptorPool::global();
                guarded(|| p.decode_file_descriptor_set(ch.schema_data))
                    .ok_or_else(malformed)?
                    .map_err(|_| err(format!("not a usable FileDescriptorSet: {first}")))?;
                p
            }
        };
        let name = ch.schema_name.trim_start_matches('.');
        let desc = pool.get_message_by_name(name).ok_or_else(|| {
            let names: Vec<String> = pool
                .all_messages()
                .map(|m| m.full_name().to_string())
                .collect();
            err(format!(
                "no message '{name}' in the FileDescriptorSet{}",
                path::hint(name, &names)
            ))
        })?;
        Ok(ProtoSchema { desc })
    }

    /// Every numeric (and bool, enum) leaf in field order.
    pub fn leaves(&self) -> Vec<Leaf> {
        let mut out = Vec::new();
        let mut prefix = Vec::new();
        let mut dims = Vec::new();
        leaves_of(&self.desc, &mut prefix, &mut dims, &mut out, 0);
        out
    }

    /// Resolves the paths against the message descriptor.
    pub fn compile(
        &self,
        topic: &str,
        fields: &[&str],
        time_field: Option<&str>,
    ) -> Result<ProtoPlan, DecodeError> {
        let mut want = Want::default();
        for (i, f) in fields.iter().enumerate() {
            self.insert(topic, &mut want, f, Out::Field(i), false)?;
        }
        if let Some(t) = time_field {
            self.insert(topic, &mut want, t, Out::Sec, true)?;
        }
        let mut plan = ProtoPlan {
            root: Node {
                actions: Vec::new(),
                counters: 0..0,
            },
            n_counters: 0,
            n_anchors: 0,
            defaults: Vec::new(),
            has_time: time_field.is_some(),
        };
        plan.root = plan.lower(&self.desc, &want, None);
        Ok(plan)
    }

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
        let mut desc = self.desc.clone();
        let mut node = root;
        let mut k = 0;
        loop {
            let at = path::prefix(&segs, k);
            let scope = if at.is_empty() {
                desc.full_name().to_string()
            } else {
                format!("'{at}' ({})", desc.full_name())
            };
            let name = match &segs[k] {
                Seg::Name(n) => n.as_str(),
                Seg::Index(i) => {
                    return Err(fail(format!(
                        "{scope} is a message, not an array: no element {i}"
                    )))
                }
            };
            let Some(f) = desc.get_field_by_name(name) else {
                let names: Vec<String> = desc.fields().map(|f| f.name().to_string()).collect();
                return Err(fail(format!(
                    "{scope} has no field '{name}'{}",
                    path::hint(name, &names)
                )));
            };
            k += 1;
            let here = path::prefix(&segs, k);
            if f.is_map() {
                return Err(fail(format!(
                    "'{here}' is a map field: maps are not supported"
                )));
            }
            let index = if f.is_list() {
                let Some(Seg::Index(i)) = segs.get(k) else {
                    return Err(fail(format!(
                        "'{here}' is a repeated field: add an element index, e.g. '{here}.0'"
                    )));
                };
                k += 1;
                Some(*i)
            } else {
                None
            };
            let here = path::prefix(&segs, k);
            let last = k == segs.len();
            let kind = f.kind();
            let sub = match (&kind, Scalar::of(&kind)) {
                (Kind::Message(m), _) => {
                    if last && !time {
                        let names: Vec<String> = m.fields().map(|f| f.name().to_string()).collect();
                        return Err(fail(format!(
                            "'{here}' is a message ({}), not a number; its fields: {}",
                            m.full_name(),
                            names.join(", ")
                        )));
                    }
                    Some(m.clone())
                }
                (_, Some(s)) => {
                    if !last {
                        return Err(fail(format!(
                            "'{here}' is a {}, it has no field '{}'",
                            s.name(),
                            segs[k].text()
                        )));
                    }
                    if time {
                        return Err(fail(format!(
                            "'{here}' is a {}, a time field must be a time message (seconds, nanos)",
                            s.name()
                        )));
                    }
                    None
                }
                _ => return Err(fail(format!("'{here}' is a string or bytes, not a number"))),
            };
            let make: fn() -> WantVal<u32> = if sub.is_some() {
                || WantVal::Msg(Want::default())
            } else {
                || WantVal::Leaf(Vec::new())
            };
            let wf = node.fields.entry(f.number()).or_default();
            let val = match index {
                None => wf.whole.get_or_insert_with(make),
                Some(i) => wf.elems.entry(i).or_insert_with(make),
            };
            match (val, sub) {
                (WantVal::Leaf(v), None) => {
                    v.push(out);
                    return Ok(());
                }
                (WantVal::Msg(w), Some(m)) => {
                    if last {
                        return insert_time(&m, w, &fail, &here);
                    }
                    desc = m;
                    node = w;
                }
                _ => return Err(fail("conflicting uses of one field".into())),
            }
        }
    }
}

/// The seconds and nanoseconds leaves of time message `m`.
fn insert_time(
    m: &MessageDescriptor,
    node: &mut Want,
    fail: &dyn Fn(String) -> DecodeError,
    here: &str,
) -> Result<(), DecodeError> {
    let find = |names: &[&str]| {
        m.fields().find(|f| {
            names.contains(&f.name())
                && !f.is_list()
                && Scalar::of(&f.kind()).is_some_and(Scalar::is_integer)
        })
    };
    let (Some(s), Some(n)) = (find(&SEC_NAMES), find(&NSEC_NAMES)) else {
        return Err(fail(format!(
            "'{here}' ({}) is not a time message: it needs integer seconds and nanoseconds fields",
            m.full_name()
        )));
    };
    for (f, out) in [(s, Out::Sec), (n, Out::Nsec)] {
        node.leaf(f.number(), out).map_err(fail)?;
    }
    Ok(())
}

fn leaves_of(
    m: &MessageDescriptor,
    prefix: &mut Vec<String>,
    dims: &mut Vec<Option<usize>>,
    out: &mut Vec<Leaf>,
    depth: usize,
) {
    if depth > MAX_LIST_DEPTH {
        return;
    }
    for f in m.fields() {
        if out.len() >= MAX_LEAVES {
            return;
        }
        if f.is_map() {
            continue;
        }
        prefix.push(f.name().to_string());
        if f.is_list() {
            prefix.push("*".into());
            dims.push(None);
        }
        let kind = f.kind();
        match (&kind, Scalar::of(&kind)) {
            (Kind::Message(sub), _) => leaves_of(sub, prefix, dims, out, depth + 1),
            (_, Some(s)) => out.push(Leaf {
                path: prefix.join("."),
                ty: s.name(),
                dims: dims.clone(),
            }),
            _ => {}
        }
        if f.is_list() {
            prefix.pop();
            dims.pop();
        }
        prefix.pop();
    }
}

impl ProtoPlan {
    /// The node of message `m` for the wanted tree `w`; `anchor`: the innermost
    /// repeated element the node lies in.
    fn lower(&mut self, m: &MessageDescriptor, w: &Want, anchor: Option<usize>) -> Node {
        let mut actions = Vec::new();
        let first_counter = self.n_counters;
        let n_rep = w
            .fields
            .iter()
            .filter(|(_, wf)| !wf.elems.is_empty())
            .count();
        self.n_counters += n_rep;
        let mut next_counter = first_counter;
        for (&number, wf) in &w.fields {
            let Some(f) = m.get_field(number) else {
                continue;
            };
            let kind = f.kind();
            let scalar = Scalar::of(&kind);
            if let Some(v) = &wf.whole {
                match (v, &kind, scalar) {
                    (WantVal::Leaf(outs), _, Some(s)) => {
                        let d = default_f64(&f);
                        for o in outs {
                            if let Out::Field(i) = o {
                                self.defaults.push((*i, d, anchor));
                            }
                        }
                        actions.push((number, Action::Scalar(s, outs.clone())));
                    }
                    (WantVal::Msg(sub), Kind::Message(sm), _) => {
                        let node = self.lower(sm, sub, anchor);
                        actions.push((number, Action::Msg(node)));
                    }
                    _ => {}
                }
            }
            if !wf.elems.is_empty() {
                let counter = next_counter;
                next_counter += 1;
                match (&kind, scalar) {
                    (Kind::Message(sm), _) => {
                        let mut picks = Vec::new();
                        for (&i, v) in &wf.elems {
                            if let WantVal::Msg(sub) = v {
                                let a = self.n_anchors;
                                self.n_anchors += 1;
                                picks.push((i, self.lower(sm, sub, Some(a)), a));
                            }
                        }
                        actions.push((number, Action::RepMsg { picks, counter }));
                    }
                    (_, Some(s)) => {
                        let picks = wf
                            .elems
                            .iter()
                            .filter_map(|(&i, v)| match v {
                                WantVal::Leaf(outs) => Some((i, outs.clone())),
                                WantVal::Msg(_) => None,
                            })
                            .collect();
                        actions.push((number, Action::RepScalar { s, picks, counter }));
                    }
                    _ => {}
                }
            }
        }
        Node {
            actions,
            counters: first_counter..first_counter + n_rep,
        }
    }
}
