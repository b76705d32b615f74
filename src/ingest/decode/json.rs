//! JSON payloads (`json` message encoding): each message parsed with `serde_json`, the
//! pre-split paths looked up in it (object keys by name, arrays by index; numbers, and
//! booleans as 0/1); an object key that is a number matches an index segment too.

use serde_json::Value;

use super::path::{self, Seg};
use super::{DecodeError, Fault, Leaf, NSEC_NAMES, SEC_NAMES};

/// Listing stops after this many leaves.
const MAX_LEAVES: usize = 10_000;

/// The split paths of a JSON channel.
#[derive(Debug)]
pub struct JsonPlan {
    paths: Vec<Vec<Seg>>,
    time: Option<Vec<Seg>>,
}

fn get<'v>(v: &'v Value, segs: &[Seg]) -> Option<&'v Value> {
    let mut v = v;
    for s in segs {
        v = match (v, s) {
            (Value::Object(m), Seg::Name(n)) => m.get(n)?,
            (Value::Object(m), Seg::Index(i)) => m.get(&i.to_string())?,
            (Value::Array(a), Seg::Index(i)) => a.get(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// The byte offset of serde_json's (line, column) position in `data`.
fn offset(data: &[u8], line: usize, column: usize) -> usize {
    let mut start = 0;
    for _ in 1..line {
        match data[start..].iter().position(|&b| b == b'\n') {
            Some(p) => start += p + 1,
            None => break,
        }
    }
    (start + column.saturating_sub(1)).min(data.len())
}

impl JsonPlan {
    /// Splits the paths (JSON has no schema to check them against).
    pub fn compile(
        topic: &str,
        fields: &[&str],
        time_field: Option<&str>,
    ) -> Result<JsonPlan, DecodeError> {
        let split = |p: &str| {
            path::split(p).ok_or_else(|| DecodeError::Field {
                topic: topic.to_string(),
                path: p.to_string(),
                msg: "empty path segment".into(),
            })
        };
        Ok(JsonPlan {
            paths: fields.iter().map(|p| split(p)).collect::<Result<_, _>>()?,
            time: time_field.map(split).transpose()?,
        })
    }

    pub(super) fn extract(
        &self,
        data: &[u8],
        values: &mut [Option<f64>],
    ) -> Result<Option<i64>, Fault> {
        let v: Value = serde_json::from_slice(data).map_err(|e| {
            (
                offset(data, e.line(), e.column()),
                format!("not valid JSON: {e}"),
            )
        })?;
        for (slot, segs) in values.iter_mut().zip(&self.paths) {
            *slot = get(&v, segs).and_then(number);
        }
        let Some(t) = &self.time else {
            return Ok(None);
        };
        let Some(Value::Object(m)) = get(&v, t) else {
            return Ok(None);
        };
        let int = |names: &[&str]| names.iter().find_map(|n| m.get(*n)?.as_i64());
        match (int(&SEC_NAMES), int(&NSEC_NAMES)) {
            (Some(s), Some(n)) => super::stamp_ns(s, n, 0).map(Some),
            _ => Ok(None),
        }
    }
}

/// The numeric leaves of one JSON message (for `inspect` on a schemaless channel): array
/// levels as `*` segments, each path once.
pub fn leaves_of_message(data: &[u8]) -> Result<Vec<Leaf>, Fault> {
    let v: Value = serde_json::from_slice(data).map_err(|e| {
        (
            offset(data, e.line(), e.column()),
            format!("not valid JSON: {e}"),
        )
    })?;
    let mut out: Vec<Leaf> = Vec::new();
    let mut prefix = Vec::new();
    walk(&v, &mut prefix, &mut Vec::new(), &mut out);
    Ok(out)
}

fn walk(v: &Value, prefix: &mut Vec<String>, dims: &mut Vec<Option<usize>>, out: &mut Vec<Leaf>) {
    if out.len() >= MAX_LEAVES || prefix.len() > 64 {
        return;
    }
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                prefix.push(k.clone());
                walk(x, prefix, dims, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            prefix.push("*".into());
            dims.push(None);
            for x in a {
                walk(x, prefix, dims, out);
            }
            dims.pop();
            prefix.pop();
        }
        Value::Number(_) | Value::Bool(_) => {
            let path = prefix.join(".");
            if !out.iter().any(|l| l.path == path) {
                out.push(Leaf {
                    path,
                    ty: if v.is_boolean() { "bool" } else { "number" },
                    dims: dims.clone(),
                });
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_times_and_offsets() {
        let p = JsonPlan::compile("/t", &["a.b.1", "c", "d.0", "e"], Some("h.stamp")).unwrap();
        let mut v = vec![None; 4];
        let msg = br#"{"a":{"b":[1,2.5]},"c":true,"d":{"0":7},"e":"x","h":{"stamp":{"sec":3,"nanosec":40}}}"#;
        let t = p.extract(msg, &mut v).unwrap();
        assert_eq!(v, vec![Some(2.5), Some(1.0), Some(7.0), None]);
        assert_eq!(t, Some(3_000_000_040));
        let (off, msg) = p.extract(b"{\"a\":\n  [1,}", &mut v).unwrap_err();
        assert_eq!(off, 11, "{msg}");
        let leaves = leaves_of_message(br#"{"a":[{"x":1},{"x":2,"y":false}],"s":"t"}"#).unwrap();
        let paths: Vec<&str> = leaves.iter().map(|l| l.path.as_str()).collect();
        assert_eq!(paths, ["a.*.x", "a.*.y"]);
    }
}
