//! ROS 2 `ros2msg` schema text → a table of message types for the CDR decoder.
//!
//! The text is the main type's `.msg` definition followed by its dependencies, each in a
//! block after a separator line of `=` and a `MSG: pkg/Type` line (rosbag2's format).
//! Field lines are `type name [default]`; constants (`TYPE NAME=value`), comments and
//! default values are skipped (they are not on the wire). Types: the builtins, bounded
//! strings (`string<=N`), fixed (`[N]`), bounded (`[<=N]`) and unbounded (`[]`) arrays,
//! and message types named `pkg/Type`, `pkg/msg/Type` or relative to the package of the
//! type that uses them. `builtin_interfaces/Time` and `Duration` (and ROS 1's `time` and
//! `duration`) are known when the text leaves them out, as the official readers do.
//! A message without fields is one `uint8` on the wire, as rosidl pads it.

use std::collections::HashMap;

/// A ROS 2 primitive type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prim {
    Bool,
    Byte,
    Char,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Prim {
    fn parse(s: &str) -> Option<Prim> {
        Some(match s {
            "bool" => Prim::Bool,
            "byte" => Prim::Byte,
            "char" => Prim::Char,
            "int8" => Prim::I8,
            "uint8" => Prim::U8,
            "int16" => Prim::I16,
            "uint16" => Prim::U16,
            "int32" => Prim::I32,
            "uint32" => Prim::U32,
            "int64" => Prim::I64,
            "uint64" => Prim::U64,
            "float32" => Prim::F32,
            "float64" => Prim::F64,
            _ => return None,
        })
    }

    /// Size on the wire, which is also its CDR alignment.
    pub fn size(self) -> usize {
        match self {
            Prim::Bool | Prim::Byte | Prim::Char | Prim::I8 | Prim::U8 => 1,
            Prim::I16 | Prim::U16 => 2,
            Prim::I32 | Prim::U32 | Prim::F32 => 4,
            Prim::I64 | Prim::U64 | Prim::F64 => 8,
        }
    }

    /// The name the schema uses.
    pub fn name(self) -> &'static str {
        match self {
            Prim::Bool => "bool",
            Prim::Byte => "byte",
            Prim::Char => "char",
            Prim::I8 => "int8",
            Prim::U8 => "uint8",
            Prim::I16 => "int16",
            Prim::U16 => "uint16",
            Prim::I32 => "int32",
            Prim::U32 => "uint32",
            Prim::I64 => "int64",
            Prim::U64 => "uint64",
            Prim::F32 => "float32",
            Prim::F64 => "float64",
        }
    }

    /// Whether this is an integer type (bool excluded).
    pub fn is_integer(self) -> bool {
        !matches!(self, Prim::Bool | Prim::F32 | Prim::F64)
    }
}

/// The element type of a field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Base {
    Prim(Prim),
    /// `string`, with its bound.
    Str(Option<usize>),
    /// `wstring` (UTF-16 on the wire; not decoded).
    WStr,
    /// A message type: index into [`Registry::defs`].
    Msg(usize),
}

/// The array form of a field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dim {
    Fixed(usize),
    Bounded(usize),
    Unbounded,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDef {
    pub name: String,
    pub base: Base,
    pub dim: Option<Dim>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MsgDef {
    /// `pkg/Type` (a `/msg/` middle segment dropped).
    pub name: String,
    pub fields: Vec<FieldDef>,
}

/// Every message type reachable from the schema's main type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Registry {
    pub defs: Vec<MsgDef>,
    /// The main type.
    pub root: usize,
}

/// Nesting of message types deeper than this is refused (the decoder recurses).
pub const MAX_DEPTH: usize = 32;

/// `pkg/msg/Type` → `pkg/Type`.
fn normalize(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

fn package(name: &str) -> &str {
    name.split('/').next().unwrap_or("")
}

/// One field line before its type is resolved: (type token, field name).
type RawField = (String, String);

fn is_separator(line: &str) -> bool {
    let t = line.trim();
    t.len() >= 3 && t.bytes().all(|b| b == b'=')
}

/// Splits the text into (type name, raw fields) blocks; the first is the main type.
fn blocks(schema_name: &str, text: &str) -> Result<Vec<(String, Vec<RawField>)>, String> {
    let mut out: Vec<(String, Vec<RawField>)> = vec![(normalize(schema_name), Vec::new())];
    let mut expect_name = false;
    for (lineno, raw) in text.lines().enumerate() {
        if is_separator(raw) {
            expect_name = true;
            continue;
        }
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        if expect_name {
            let name = line
                .strip_prefix("MSG:")
                .map(str::trim)
                .filter(|n| !n.is_empty())
                .ok_or_else(|| {
                    format!(
                        "line {}: a block after a separator must start with 'MSG: pkg/Type', found '{line}'",
                        lineno + 1
                    )
                })?;
            out.push((normalize(name), Vec::new()));
            expect_name = false;
            continue;
        }
        let mut it = line.splitn(2, char::is_whitespace);
        let ty = it.next().unwrap_or("");
        let rest = it.next().unwrap_or("").trim_start();
        let name_end = rest
            .find(|c: char| c.is_whitespace() || c == '=')
            .unwrap_or(rest.len());
        let name = &rest[..name_end];
        if name.is_empty() {
            return Err(format!(
                "line {}: '{line}' is not 'type name' or a constant",
                lineno + 1
            ));
        }
        if rest[name_end..].trim_start().starts_with('=') {
            continue; // a constant: not on the wire
        }
        if let Some(block) = out.last_mut() {
            block.1.push((ty.to_string(), name.to_string()));
        }
    }
    Ok(out)
}

fn parse_bound(s: &str, what: &str) -> Result<usize, String> {
    s.trim()
        .parse::<usize>()
        .map_err(|_| format!("bad {what} '{s}'"))
}

/// Parses a ros2msg schema text whose main type is `schema_name`.
pub fn parse(schema_name: &str, text: &str) -> Result<Registry, String> {
    let blocks = blocks(schema_name, text)?;
    // Later blocks for the same name (a repeated dependency) keep the first.
    let mut by_name: HashMap<String, usize> = HashMap::new();
    for (i, (name, _)) in blocks.iter().enumerate() {
        by_name.entry(name.clone()).or_insert(i);
    }
    let mut reg = Resolver {
        blocks: &blocks,
        by_name,
        defs: Vec::new(),
        made: HashMap::new(),
    };
    let root = reg.def_of_block(0)?;
    let Resolver { defs, .. } = reg;
    let r = Registry { defs, root };
    let mut state = vec![0u8; r.defs.len()];
    check_acyclic(&r, r.root, &mut state, 0)?;
    Ok(r)
}

struct Resolver<'a> {
    blocks: &'a [(String, Vec<RawField>)],
    by_name: HashMap<String, usize>,
    defs: Vec<MsgDef>,
    /// type name → index in `defs`.
    made: HashMap<String, usize>,
}

impl Resolver<'_> {
    /// The definition for block `b`, resolving its field types (worklist, not recursion,
    /// so deep schemas cannot overflow the stack here).
    fn def_of_block(&mut self, b: usize) -> Result<usize, String> {
        let root = self.reserve(&self.blocks[b].0.clone(), Some(b));
        let mut work = vec![(root, b)];
        while let Some((idx, b)) = work.pop() {
            let scope = self.blocks[b].0.clone();
            let mut fields = Vec::new();
            for (ty, name) in &self.blocks[b].1 {
                let (base_s, dim) = match ty.split_once('[') {
                    Some((base, d)) => {
                        let d = d
                            .strip_suffix(']')
                            .ok_or_else(|| format!("{scope}.{name}: bad array type '{ty}'"))?;
                        let dim = if d.is_empty() {
                            Dim::Unbounded
                        } else if let Some(n) = d.strip_prefix("<=") {
                            Dim::Bounded(parse_bound(n, "array bound")?)
                        } else {
                            Dim::Fixed(parse_bound(d, "array length")?)
                        };
                        (base, Some(dim))
                    }
                    None => (ty.as_str(), None),
                };
                let base = if let Some(p) = Prim::parse(base_s) {
                    Base::Prim(p)
                } else if base_s == "string" {
                    Base::Str(None)
                } else if let Some(n) = base_s.strip_prefix("string<=") {
                    Base::Str(Some(parse_bound(n, "string bound")?))
                } else if base_s == "wstring" || base_s.starts_with("wstring<=") {
                    Base::WStr
                } else {
                    let target = self.type_name(&scope, base_s).ok_or_else(|| {
                        format!(
                            "type '{base_s}' of field '{name}' in {scope} is not defined in the schema"
                        )
                    })?;
                    let existed = self.made.contains_key(&target);
                    let block = self.by_name.get(&target).copied();
                    let i = self.reserve(&target, block);
                    if !existed {
                        if let Some(block) = block {
                            work.push((i, block));
                        }
                    }
                    Base::Msg(i)
                };
                fields.push(FieldDef {
                    name: name.clone(),
                    base,
                    dim,
                });
            }
            if fields.is_empty() {
                fields.push(FieldDef {
                    name: "structure_needs_at_least_one_member".into(),
                    base: Base::Prim(Prim::U8),
                    dim: None,
                });
            }
            self.defs[idx].fields = fields;
        }
        Ok(root)
    }

    /// The def index for a type name, creating it (empty, to be filled from its block,
    /// or a builtin time type) on first use.
    fn reserve(&mut self, name: &str, block: Option<usize>) -> usize {
        if let Some(&i) = self.made.get(name) {
            return i;
        }
        let fields = if block.is_none() {
            vec![
                FieldDef {
                    name: "sec".into(),
                    base: Base::Prim(Prim::I32),
                    dim: None,
                },
                FieldDef {
                    name: "nanosec".into(),
                    base: Base::Prim(Prim::U32),
                    dim: None,
                },
            ]
        } else {
            Vec::new()
        };
        self.defs.push(MsgDef {
            name: name.to_string(),
            fields,
        });
        self.made.insert(name.to_string(), self.defs.len() - 1);
        self.defs.len() - 1
    }

    /// Resolves a type reference used inside `scope` to a defined (or builtin) name.
    fn type_name(&self, scope: &str, t: &str) -> Option<String> {
        let builtin = |n: &str| {
            matches!(n, "builtin_interfaces/Time" | "builtin_interfaces/Duration")
                .then(|| n.to_string())
        };
        let t = match t {
            "time" => "builtin_interfaces/Time",
            "duration" => "builtin_interfaces/Duration",
            _ => t,
        };
        if t.contains('/') {
            let n = normalize(t);
            return if self.by_name.contains_key(&n) {
                Some(n)
            } else {
                builtin(&n)
            };
        }
        let local = format!("{}/{t}", package(scope));
        if self.by_name.contains_key(&local) {
            return Some(local);
        }
        if t == "Header" && self.by_name.contains_key("std_msgs/Header") {
            return Some("std_msgs/Header".into());
        }
        // A relative name defined once under another package (hand-written texts).
        let mut found = self
            .by_name
            .keys()
            .filter(|k| k.rsplit('/').next() == Some(t));
        match (found.next(), found.next()) {
            (Some(k), None) => Some(k.clone()),
            _ => None,
        }
    }
}

/// Refuses recursive types (infinite on the wire) and nesting beyond [`MAX_DEPTH`].
fn check_acyclic(r: &Registry, d: usize, state: &mut [u8], depth: usize) -> Result<(), String> {
    if depth > MAX_DEPTH {
        return Err(format!("message types nest deeper than {MAX_DEPTH} levels"));
    }
    match state[d] {
        1 => return Err(format!("type {} contains itself", r.defs[d].name)),
        2 => return Ok(()),
        _ => {}
    }
    state[d] = 1;
    for f in &r.defs[d].fields {
        if let Base::Msg(m) = f.base {
            check_acyclic(r, m, state, depth + 1)?;
        }
    }
    state[d] = 2;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const IMU_LIKE: &str = "\
# comment line
std_msgs/Header header
float64[9] cov # trailing comment
Vector3 v
uint8 MODE_A = 1
string NAME=\"a b\"
int32[<=4] bounded
string<=8 s \"dflt\"
===
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================
MSG: geometry_msgs/msg/Vector3
float64 x 0
float64 y
float64 z
";

    #[test]
    fn parses_blocks_constants_and_defaults() {
        let r = parse("geometry_msgs/msg/Thing", IMU_LIKE).unwrap();
        let root = &r.defs[r.root];
        assert_eq!(root.name, "geometry_msgs/Thing");
        let names: Vec<&str> = root.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["header", "cov", "v", "bounded", "s"]);
        assert_eq!(root.fields[1].dim, Some(Dim::Fixed(9)));
        assert_eq!(root.fields[3].dim, Some(Dim::Bounded(4)));
        assert_eq!(root.fields[4].base, Base::Str(Some(8)));
        // The relative Vector3 resolves in the package of the user; Time is builtin.
        let Base::Msg(v) = root.fields[2].base else {
            panic!()
        };
        assert_eq!(r.defs[v].name, "geometry_msgs/Vector3");
        assert_eq!(r.defs[v].fields.len(), 3);
        let Base::Msg(h) = root.fields[0].base else {
            panic!()
        };
        let Base::Msg(t) = r.defs[h].fields[0].base else {
            panic!()
        };
        assert_eq!(r.defs[t].name, "builtin_interfaces/Time");
        assert_eq!(r.defs[t].fields[1].base, Base::Prim(Prim::U32));
    }

    #[test]
    fn refuses_missing_and_recursive_types() {
        let e = parse("a/B", "Missing m\n").unwrap_err();
        assert!(e.contains("'Missing'") && e.contains("a/B"), "{e}");
        let e = parse("a/B", "a/C c\n===\nMSG: a/C\na/B b\n").unwrap_err();
        assert!(e.contains("contains itself"), "{e}");
        let e = parse("a/B", "int32 x\n===\nint32 y\n").unwrap_err();
        assert!(e.contains("MSG:"), "{e}");
        // An empty message is one padding byte.
        let r = parse("a/B", "a/E e\n===\nMSG: a/E\nuint8 ONLY=1\n").unwrap();
        let Base::Msg(e) = r.defs[r.root].fields[0].base else {
            panic!()
        };
        assert_eq!(r.defs[e].fields[0].base, Base::Prim(Prim::U8));
    }
}
