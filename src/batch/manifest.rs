//! The manifest of `lapmcap batch` and its sharding: one local path per line, optionally
//! a TAB and the channel map of that file; `#` starts a comment; relative paths are
//! relative to the manifest's directory. A shard `K/N` takes every N-th entry (comment
//! and blank lines do not count) from entry K, so N array tasks split the manifest
//! between them without any coordination; the shard comes from `--shard K/N`, else from
//! Slurm's `SLURM_ARRAY_TASK_ID`/`SLURM_ARRAY_TASK_COUNT` (minus `SLURM_ARRAY_TASK_MIN`,
//! so `--array=1-4` works), else from a Kubernetes Indexed Job's `JOB_COMPLETION_INDEX`
//! with `--shards N`.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};

/// One session of the manifest.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Entry {
    /// 1-based line of the manifest.
    pub line: usize,
    /// 0-based index among the manifest's entries (what a shard selects on).
    pub index: usize,
    /// The session file, resolved against the manifest's directory.
    pub path: PathBuf,
    /// The channel map of this file, resolved the same way; `None`: the batch's `--map`.
    pub map: Option<PathBuf>,
}

/// Parses the manifest text; `base` is the directory relative paths start from and
/// `name` names the manifest in errors.
pub fn parse_manifest(text: &str, base: &Path, name: &Path) -> Result<Vec<Entry>> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = match raw.find('#') {
            Some(k) => &raw[..k],
            None => raw,
        };
        let line = line.trim_end_matches('\r');
        if line.trim().is_empty() {
            continue;
        }
        let mut parts = line.split('\t');
        let file = parts.next().unwrap_or_default().trim();
        let map = parts.next().map(str::trim).filter(|m| !m.is_empty());
        if parts.next().is_some_and(|x| !x.trim().is_empty()) {
            return Err(Error::input(
                name,
                format!("line {}", i + 1),
                "expected PATH or PATH<TAB>MAP.toml, found a third field",
            ));
        }
        if file.is_empty() {
            return Err(Error::input(
                name,
                format!("line {}", i + 1),
                "a channel map without a session path",
            ));
        }
        let resolve = |p: &str| {
            let p = Path::new(p);
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            }
        };
        out.push(Entry {
            line: i + 1,
            index: out.len(),
            path: resolve(file),
            map: map.map(resolve),
        });
    }
    Ok(out)
}

/// Reads the manifest file.
pub fn read_manifest(path: &Path) -> Result<Vec<Entry>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    parse_manifest(&text, &base, path)
}

/// Task `k` of `n`: the entries whose index is `k` modulo `n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Shard {
    pub k: u64,
    pub n: u64,
}

impl Default for Shard {
    fn default() -> Self {
        Shard { k: 0, n: 1 }
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

fn count(what: &str, s: &str) -> Result<u64> {
    s.trim()
        .parse::<u64>()
        .map_err(|_| Error::Usage(format!("{what}: '{s}' is not a whole number ≥ 0")))
}

fn shard(what: &str, k: u64, n: u64) -> Result<Shard> {
    if n == 0 {
        return Err(Error::Usage(format!(
            "{what}: the number of shards must be at least 1"
        )));
    }
    if k >= n {
        return Err(Error::Usage(format!(
            "{what}: shard {k} does not exist among {n} (0 to {})",
            n - 1
        )));
    }
    Ok(Shard { k, n })
}

impl Shard {
    /// `K/N` as given to `--shard`.
    pub fn parse(s: &str) -> Result<Shard> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| Error::Usage(format!("--shard: expected K/N, got '{s}'")))?;
        shard("--shard", count("--shard", k)?, count("--shard", n)?)
    }

    /// The shard of this task: `flag` (`--shard K/N`), else the Slurm array variables,
    /// else `JOB_COMPLETION_INDEX` with `shards` (`--shards N`), else the whole manifest.
    /// `env` reads an environment variable (a function, so tests pass their own).
    pub fn resolve(
        flag: Option<&str>,
        shards: Option<u64>,
        env: &dyn Fn(&str) -> Option<String>,
    ) -> Result<Shard> {
        if let Some(f) = flag {
            if shards.is_some() {
                return Err(Error::Usage(
                    "--shards goes with JOB_COMPLETION_INDEX, not with --shard K/N".into(),
                ));
            }
            return Shard::parse(f);
        }
        let var = |name: &str| env(name).filter(|v| !v.trim().is_empty());
        if let Some(id) = var("SLURM_ARRAY_TASK_ID") {
            let n = var("SLURM_ARRAY_TASK_COUNT").ok_or_else(|| {
                Error::Usage(
                    "SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not".to_string(),
                )
            })?;
            let id = count("SLURM_ARRAY_TASK_ID", &id)?;
            let n = count("SLURM_ARRAY_TASK_COUNT", &n)?;
            let min = match var("SLURM_ARRAY_TASK_MIN") {
                Some(m) => count("SLURM_ARRAY_TASK_MIN", &m)?,
                None => 0,
            };
            let k = id.checked_sub(min).ok_or_else(|| {
                Error::Usage(format!(
                    "SLURM_ARRAY_TASK_ID: {id} is below SLURM_ARRAY_TASK_MIN {min}"
                ))
            })?;
            // The array's step (--array=0-6:2) would leave holes: the task count then
            // does not cover the index range.
            return shard("SLURM_ARRAY_TASK_ID", k, n);
        }
        match (var("JOB_COMPLETION_INDEX"), shards) {
            (Some(i), Some(n)) => shard("JOB_COMPLETION_INDEX", count("JOB_COMPLETION_INDEX", &i)?, n),
            (Some(_), None) => Err(Error::Usage(
                "JOB_COMPLETION_INDEX is set: give the Indexed Job's completions as --shards N"
                    .into(),
            )),
            (None, Some(_)) => Err(Error::Usage(
                "--shards N needs JOB_COMPLETION_INDEX (a Kubernetes Indexed Job); use --shard K/N otherwise"
                    .into(),
            )),
            (None, None) => Ok(Shard::default()),
        }
    }

    /// Whether this shard studies `e`.
    pub fn takes(&self, e: &Entry) -> bool {
        e.index as u64 % self.n == self.k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn manifest_lines_comments_maps_and_relative_paths() {
        let text = "# season\n\na.mcap\n/abs/b.mcap\tmaps/ros2.toml  # car 2\n  \nsub/c.ld\t\n";
        let e = parse_manifest(text, Path::new("/base"), Path::new("m.txt")).unwrap();
        assert_eq!(e.len(), 3);
        assert_eq!((e[0].line, e[0].index), (3, 0));
        assert_eq!(e[0].path, PathBuf::from("/base/a.mcap"));
        assert_eq!(e[1].path, PathBuf::from("/abs/b.mcap"));
        assert_eq!(e[1].map, Some(PathBuf::from("/base/maps/ros2.toml")));
        assert_eq!((e[2].line, e[2].index), (6, 2));
        assert_eq!(e[2].map, None);
        let bad = parse_manifest("a\tb\tc\n", Path::new("/"), Path::new("m.txt")).unwrap_err();
        assert!(bad.to_string().contains("m.txt: line 1"), "{bad}");
    }

    #[test]
    fn shards_from_flag_slurm_and_indexed_jobs() {
        let none = env(&[]);
        assert_eq!(Shard::resolve(None, None, &none).unwrap(), Shard::default());
        assert_eq!(
            Shard::resolve(Some("2/4"), None, &none).unwrap(),
            Shard { k: 2, n: 4 }
        );
        let slurm = env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ]);
        assert_eq!(
            Shard::resolve(None, None, &slurm).unwrap(),
            Shard { k: 2, n: 4 }
        );
        // The flag wins over the environment.
        assert_eq!(
            Shard::resolve(Some("0/2"), None, &slurm).unwrap(),
            Shard { k: 0, n: 2 }
        );
        let k8s = env(&[("JOB_COMPLETION_INDEX", "1")]);
        assert_eq!(
            Shard::resolve(None, Some(3), &k8s).unwrap(),
            Shard { k: 1, n: 3 }
        );
        for (flag, shards, vars, names) in [
            (Some("4/4"), None, vec![], "--shard"),
            (Some("1of4"), None, vec![], "--shard"),
            (Some("x/4"), None, vec![], "--shard"),
            (Some("0/0"), None, vec![], "--shard"),
            (
                None,
                None,
                vec![("SLURM_ARRAY_TASK_ID", "1")],
                "SLURM_ARRAY_TASK_COUNT",
            ),
            (
                None,
                None,
                vec![
                    ("SLURM_ARRAY_TASK_ID", "a"),
                    ("SLURM_ARRAY_TASK_COUNT", "2"),
                ],
                "SLURM_ARRAY_TASK_ID",
            ),
            (
                None,
                None,
                vec![
                    ("SLURM_ARRAY_TASK_ID", "2"),
                    ("SLURM_ARRAY_TASK_COUNT", "2"),
                ],
                "SLURM_ARRAY_TASK_ID",
            ),
            (None, None, vec![("JOB_COMPLETION_INDEX", "0")], "--shards"),
            (None, Some(2), vec![], "JOB_COMPLETION_INDEX"),
            (
                None,
                Some(2),
                vec![("JOB_COMPLETION_INDEX", "2")],
                "JOB_COMPLETION_INDEX",
            ),
        ] {
            let e = Shard::resolve(flag, shards, &env(&vars)).unwrap_err();
            assert_eq!(e.exit_code(), 2);
            assert!(e.to_string().contains(names), "{flag:?} {vars:?}: {e}");
        }
    }

    #[test]
    fn shards_partition_the_entries() {
        let text: String = (0..10).map(|i| format!("s{i}.mcap\n# c\n")).collect();
        let e = parse_manifest(&text, Path::new("/"), Path::new("m")).unwrap();
        let mut seen = vec![0; e.len()];
        for k in 0..4 {
            for x in e.iter().filter(|x| Shard { k, n: 4 }.takes(x)) {
                seen[x.index] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
    }
}
