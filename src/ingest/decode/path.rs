//! Dotted field paths of the channel map (`twist.twist.linear.x`, `wheel_speeds.2`):
//! splitting them once, naming the close fields when a segment is not in a schema, and
//! the tree of wanted fields that the CDR and protobuf plans are compiled from.

use std::collections::BTreeMap;

/// Where a decoded leaf goes: a wanted field's output slot, or a part of the time field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Out {
    Field(usize),
    Sec,
    Nsec,
}

/// The wanted paths of one message type as a tree, keyed by field (its index in a ROS 2
/// definition, its number in protobuf): per field, the field itself or some of its
/// array elements.
#[derive(Debug)]
pub(crate) struct Want<K> {
    pub fields: BTreeMap<K, WantField<K>>,
}

impl<K> Default for Want<K> {
    fn default() -> Self {
        Want {
            fields: BTreeMap::new(),
        }
    }
}

/// What is wanted of one field.
#[derive(Debug)]
pub(crate) struct WantField<K> {
    pub whole: Option<WantVal<K>>,
    pub elems: BTreeMap<usize, WantVal<K>>,
}

impl<K> Default for WantField<K> {
    fn default() -> Self {
        WantField {
            whole: None,
            elems: BTreeMap::new(),
        }
    }
}

/// A wanted value: a leaf that fills output slots, or a nested message.
#[derive(Debug)]
pub(crate) enum WantVal<K> {
    Leaf(Vec<Out>),
    Msg(Want<K>),
}

impl<K: Ord> Want<K> {
    /// Sends the whole of field `k`, a leaf, to `out`; an error when the field is also
    /// wanted as a message.
    pub fn leaf(&mut self, k: K, out: Out) -> Result<(), String> {
        let wf = self.fields.entry(k).or_default();
        match wf.whole.get_or_insert_with(|| WantVal::Leaf(Vec::new())) {
            WantVal::Leaf(v) => {
                v.push(out);
                Ok(())
            }
            WantVal::Msg(_) => Err("conflicting uses of one field".into()),
        }
    }
}

/// One segment of a dotted path: a field name, or a number that indexes an array (or, in
/// JSON, names an object key made of digits).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seg {
    Name(String),
    Index(usize),
}

impl Seg {
    /// The segment as written in the path.
    pub fn text(&self) -> String {
        match self {
            Seg::Name(n) => n.clone(),
            Seg::Index(i) => i.to_string(),
        }
    }
}

/// Splits a dotted path; `None` when it is empty or has an empty segment (`a..b`).
pub fn split(path: &str) -> Option<Vec<Seg>> {
    if path.is_empty() {
        return None;
    }
    path.split('.')
        .map(|s| {
            if s.is_empty() {
                None
            } else if s.bytes().all(|b| b.is_ascii_digit()) {
                // Indices beyond usize are names nothing can match.
                Some(
                    s.parse::<usize>()
                        .map_or_else(|_| Seg::Name(s.to_string()), Seg::Index),
                )
            } else {
                Some(Seg::Name(s.to_string()))
            }
        })
        .collect()
}

/// The first `n` segments of `segs`, joined with dots (for messages).
pub fn prefix(segs: &[Seg], n: usize) -> String {
    segs[..n.min(segs.len())]
        .iter()
        .map(Seg::text)
        .collect::<Vec<_>>()
        .join(".")
}

/// Levenshtein distance of two short ASCII-ish strings (by chars).
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = if ca == *cb {
                prev
            } else {
                1 + prev.min(cur).min(row[j])
            };
            prev = cur;
        }
    }
    row[b.len()]
}

/// The names among `candidates` that look like `name` (small edit distance, or one
/// containing the other, case-insensitively), closest first, and `true`; when none
/// does, all of them (at most 12) and `false`, so a message always shows what is there.
pub fn close<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> (Vec<String>, bool) {
    let all: Vec<&str> = candidates.into_iter().collect();
    let lower = name.to_ascii_lowercase();
    let mut scored: Vec<(usize, &str)> = all
        .iter()
        .filter_map(|c| {
            let cl = c.to_ascii_lowercase();
            let d = distance(&lower, &cl);
            let related = cl.contains(&lower) || lower.contains(&cl);
            (d <= 2.max(name.len() / 3) || related).then_some((if related { 0 } else { d }, *c))
        })
        .collect();
    scored.sort();
    if scored.is_empty() {
        (all.iter().take(12).map(|s| s.to_string()).collect(), false)
    } else {
        (
            scored.iter().take(12).map(|(_, s)| s.to_string()).collect(),
            true,
        )
    }
}

/// " (close fields: a, b)" or " (fields: a, b)" for an error message.
pub fn hint(name: &str, candidates: &[String]) -> String {
    if candidates.is_empty() {
        return " (it has no fields)".to_string();
    }
    let (near, matched) = close(name, candidates.iter().map(String::as_str));
    let label = if matched { "close fields" } else { "fields" };
    format!(" ({label}: {})", near.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_names_and_indices() {
        assert_eq!(
            split("wheel_speeds.2.x").unwrap(),
            vec![
                Seg::Name("wheel_speeds".into()),
                Seg::Index(2),
                Seg::Name("x".into())
            ]
        );
        assert!(split("a..b").is_none() && split("").is_none() && split(".a").is_none());
        assert_eq!(prefix(&split("a.b.3").unwrap(), 2), "a.b");
    }

    #[test]
    fn close_names_first() {
        let c = ["linear_acceleration", "angular_velocity", "header"];
        assert_eq!(
            close("linear_accel", c),
            (vec!["linear_acceleration".into()], true)
        );
        assert_eq!(close("angular_velocty", c).0, vec!["angular_velocity"]);
        // Nothing alike: every field is listed.
        assert_eq!(close("zzz", c), (c.map(String::from).to_vec(), false));
        assert_eq!(distance("kitten", "sitting"), 3);
        let h = hint("headr", &c.map(String::from));
        assert_eq!(h, " (close fields: header)");
    }
}
