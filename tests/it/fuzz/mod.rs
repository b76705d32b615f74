//! Fuzzing of lapmcap's input parsers (issue 14), on the stable toolchain: a small
//! coverage-guided mutation engine and one target per input format ([`targets`]):
//! the MCAP reader with the channel maps, the JSON, CDR and protobuf decoders (with their
//! schemas), the TOML inputs (channel map, vehicle, track), the CSV readers (curvature, GL
//! table, racing line) and the logger files (AiM / MoTeC / RaceCapture CSV, MoTeC .ld).
//!
//! Coverage: when the library is built with SanitizerCoverage's inline 8-bit counters
//! (`scripts/fuzz` does, through `RUSTC_WORKSPACE_WRAPPER`, so only lapmcap's library is
//! instrumented and no dependency is rebuilt), its counters are registered in
//! `lapmcap::fuzzing`, and an input that reaches a new (edge, hit-count bucket) pair
//! joins the corpus. In an ordinary build
//! there are no counters and the engine is a plain mutation fuzzer over the seeds.
//!
//! Two modes: [`quick`] runs a fixed number of executions per target as an ordinary
//! test (`fuzz::targets::*_quick`); `fuzz_long` (ignored) runs one target
//! (`LAPMCAP_FUZZ_TARGET`) for `LAPMCAP_FUZZ_SECS` seconds, keeps its corpus in
//! `LAPMCAP_FUZZ_DIR`, writes the input being run to `current` there (so a crash that
//! kills the process — an abort, an out-of-memory kill — is kept by the driver) and
//! saves every panicking or slow input under `findings/`. The findings are kept as
//! tests in [`regressions`].

pub mod regressions;
pub mod targets;

use std::collections::HashSet;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use lapmcap::numeric::rng::Rng;

/// Number of instrumented edges (0 in an ordinary build).
pub fn edges() -> usize {
    lapmcap::fuzzing::counter_regions()
        .iter()
        .map(|x| x.1)
        .sum()
}

/// AFL's hit-count buckets: 1, 2, 3, 4–7, 8–15, 16–31, 32–127, 128+.
fn bucket(c: u8) -> u8 {
    match c {
        0 => 0,
        1 => 1,
        2 => 2,
        3 => 4,
        4..=7 => 8,
        8..=15 => 16,
        16..=31 => 32,
        32..=127 => 64,
        _ => 128,
    }
}

/// The coverage seen so far: a bucket bitmap per edge.
struct Coverage {
    seen: Vec<u8>,
}

impl Coverage {
    fn new() -> Coverage {
        Coverage {
            seen: vec![0; edges()],
        }
    }

    /// Folds the counters of the last run in, clears them, and says whether something
    /// new was reached.
    fn take(&mut self) -> usize {
        let regions = lapmcap::fuzzing::counter_regions();
        let mut new = 0;
        let mut base = 0;
        for (start, len) in regions {
            // SAFETY: the instrumentation registered [start, start + len) as live counters;
            // this test thread is the only one running fuzzed code.
            let counters = unsafe { std::slice::from_raw_parts_mut(start as *mut u8, len) };
            for (i, c) in counters.iter_mut().enumerate() {
                if *c != 0 {
                    let b = bucket(*c);
                    let s = &mut self.seen[base + i];
                    if *s & b == 0 {
                        *s |= b;
                        new += 1;
                    }
                    *c = 0;
                }
            }
            base += len;
        }
        new
    }

    fn edges_hit(&self) -> usize {
        self.seen.iter().filter(|&&s| s != 0).count()
    }
}

/// A fuzz target: seeds, the function that must never panic, and tokens for mutations.
pub struct Target {
    pub name: &'static str,
    pub seeds: fn() -> Vec<Vec<u8>>,
    pub run: fn(&[u8]),
    pub dict: &'static [&'static [u8]],
    /// Inputs are cut to this length.
    pub max_len: usize,
}

/// What a fuzzing run did.
#[derive(Debug, Default)]
pub struct Report {
    pub execs: u64,
    pub corpus: usize,
    pub edges: usize,
    pub edges_hit: usize,
    /// Panicking or slow inputs, with what happened.
    pub findings: Vec<(Vec<u8>, String)>,
    pub secs: f64,
}

/// How long a run goes on.
pub struct Budget {
    pub execs: u64,
    pub secs: f64,
}

/// An input whose execution takes longer than this is a finding [s].
const SLOW_S: f64 = 2.0;

const INTERESTING: [u64; 12] = [
    0,
    1,
    0x7f,
    0x80,
    0xff,
    0x7fff,
    0xffff,
    0x7fff_ffff,
    0xffff_ffff,
    0x1_0000_0000,
    0x7fff_ffff_ffff_ffff,
    u64::MAX,
];

/// One havoc mutation of `x` (with `other` for splicing).
fn mutate(rng: &mut Rng, x: &mut Vec<u8>, other: &[u8], dict: &[&[u8]], max_len: usize) {
    let n = x.len();
    match rng.below(11) {
        0 if n > 0 => {
            let i = rng.below(n);
            x[i] ^= 1 << rng.below(8);
        }
        1 if n > 0 => {
            let i = rng.below(n);
            x[i] = rng.next_u64() as u8;
        }
        2 if n > 0 => {
            // An interesting value of 1, 2, 4 or 8 bytes (lengths and counts).
            let w = 1 << rng.below(4);
            let v = INTERESTING[rng.below(INTERESTING.len())].to_le_bytes();
            let i = rng.below(n);
            for (k, b) in v.iter().take(w).enumerate() {
                if let Some(t) = x.get_mut(i + k) {
                    *t = *b;
                }
            }
        }
        3 if n > 1 => {
            let a = rng.below(n);
            let len = 1 + rng.below((n - a).min(64));
            x.drain(a..a + len);
        }
        4 if n > 0 => {
            let a = rng.below(n);
            let len = 1 + rng.below((n - a).min(64));
            let piece: Vec<u8> = x[a..a + len].to_vec();
            let at = rng.below(n + 1);
            x.splice(at..at, piece);
        }
        5 => {
            let at = rng.below(n + 1);
            let k = 1 + rng.below(8);
            let bytes: Vec<u8> = (0..k).map(|_| rng.next_u64() as u8).collect();
            x.splice(at..at, bytes);
        }
        6 if !dict.is_empty() => {
            let tok = dict[rng.below(dict.len())];
            let at = rng.below(n + 1);
            if rng.below(2) == 0 || n == 0 {
                x.splice(at..at, tok.iter().copied());
            } else {
                let end = (at + tok.len()).min(n);
                x.splice(at..end, tok.iter().copied());
            }
        }
        7 if n > 0 => x.truncate(rng.below(n)),
        8 if !other.is_empty() && n > 0 => {
            // Splice: our head, the other's tail.
            let a = rng.below(n);
            let b = rng.below(other.len());
            x.truncate(a);
            x.extend_from_slice(&other[b..]);
        }
        9 if n > 0 => {
            // Arithmetic on a byte.
            let i = rng.below(n);
            let d = 1 + rng.below(16) as u8;
            x[i] = if rng.below(2) == 0 {
                x[i].wrapping_add(d)
            } else {
                x[i].wrapping_sub(d)
            };
        }
        _ if n > 0 => {
            // Overwrite a range with a copy of another range (shifts structure).
            let a = rng.below(n);
            let b = rng.below(n);
            let len = 1 + rng.below((n - a.max(b)).min(32));
            let piece: Vec<u8> = x[b..b + len].to_vec();
            x[a..a + len].copy_from_slice(&piece);
        }
        _ => x.push(rng.next_u64() as u8),
    }
    x.truncate(max_len);
}

/// Runs `t` once on `x`, catching a panic; `Some(message)` when it panicked or was slow.
fn exec(t: &Target, x: &[u8]) -> Option<String> {
    let t0 = Instant::now();
    let r = {
        let _quiet = Quiet::new();
        std::panic::catch_unwind(AssertUnwindSafe(|| (t.run)(x)))
    };
    let dt = t0.elapsed().as_secs_f64();
    match r {
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into());
            let at = LAST_PANIC.with(|p| p.borrow().clone());
            Some(format!("panic at {at}: {msg}"))
        }
        Ok(()) if dt > SLOW_S => Some(format!("slow: {dt:.1} s")),
        Ok(()) => None,
    }
}

/// The panic hook of the fuzzing threads. One hook is installed for the whole test
/// process, once, and never replaced: a thread inside [`Quiet`] only records where it
/// panicked (the panic is caught by [`exec`] and reported as a finding), every other
/// panic goes to the hook that was there before. Nothing calls `set_hook` while a thread
/// panics (which would abort the process and lose every test after it).
type PanicHook = Box<dyn Fn(&std::panic::PanicHookInfo<'_>) + Sync + Send>;

std::thread_local! {
    static LAST_PANIC: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

static HOOK: std::sync::Once = std::sync::Once::new();

fn install_hook() {
    HOOK.call_once(|| {
        let previous: PanicHook = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if QUIET.with(|q| q.get()) {
                let at = info
                    .location()
                    .map(|l| format!("{}:{}", l.file(), l.line()))
                    .unwrap_or_default();
                LAST_PANIC.with(|p| *p.borrow_mut() = at);
            } else {
                previous(info);
            }
        }));
    });
}

/// While alive, panics of this thread are recorded quietly (see [`install_hook`]).
/// Dropping it, even while unwinding, only clears a thread-local flag.
pub struct Quiet(());

impl Quiet {
    pub fn new() -> Quiet {
        install_hook();
        QUIET.with(|q| q.set(true));
        Quiet(())
    }
}

impl Drop for Quiet {
    fn drop(&mut self) {
        QUIET.with(|q| q.set(false));
    }
}

/// Fuzzes `t` within `budget`. `dir`: where the corpus, `current` and `findings/` live
/// (long mode), else everything stays in memory.
pub fn fuzz(t: &Target, budget: &Budget, seed: u64, dir: Option<&Path>) -> Report {
    // The seeds are built before the quiet span: a panic there (a missing sample file)
    // is this test failing with its own message.
    let mut initial = (t.seeds)();
    let mut rng = Rng::new(seed);
    let mut cov = Coverage::new();
    let mut corpus: Vec<Vec<u8>> = Vec::new();
    let mut known: HashSet<Vec<u8>> = HashSet::new();
    let mut report = Report {
        edges: edges(),
        ..Report::default()
    };
    let current = dir.map(|d| {
        std::env::var_os("LAPMCAP_FUZZ_CURRENT")
            .map(PathBuf::from)
            .unwrap_or_else(|| d.join("current"))
    });
    let corpus_dir = dir.map(|d| d.join("corpus"));
    let findings_dir = dir.map(|d| d.join("findings"));
    for d in [&corpus_dir, &findings_dir].into_iter().flatten() {
        let _ = std::fs::create_dir_all(d);
    }
    if let Some(cd) = &corpus_dir {
        if let Ok(rd) = std::fs::read_dir(cd) {
            let mut saved: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
            saved.sort();
            initial.extend(saved.iter().filter_map(|p| std::fs::read(p).ok()));
        }
    }
    let t0 = Instant::now();
    let record = |x: &[u8], why: String, report: &mut Report| {
        if let Some(fd) = &findings_dir {
            let name = format!("{}-{:016x}", t.name, hash(x));
            let _ = std::fs::write(fd.join(&name), x);
            let _ = std::fs::write(fd.join(format!("{name}.txt")), &why);
        }
        report.findings.push((x.to_vec(), why));
    };
    let write_current = |x: &[u8]| {
        if let Some(c) = &current {
            let _ = std::fs::write(c, x);
        }
    };
    for mut x in initial {
        x.truncate(t.max_len);
        if !known.insert(x.clone()) {
            continue;
        }
        write_current(&x);
        if let Some(why) = exec(t, &x) {
            record(&x, why, &mut report);
        }
        report.execs += 1;
        cov.take();
        corpus.push(x);
    }
    if corpus.is_empty() {
        corpus.push(Vec::new());
    }
    let deadline = Duration::from_secs_f64(budget.secs);
    while report.execs < budget.execs && t0.elapsed() < deadline {
        let parent = &corpus[rng.below(corpus.len())];
        let other = &corpus[rng.below(corpus.len())];
        let mut x = parent.clone();
        for _ in 0..1 + rng.below(6) {
            mutate(&mut rng, &mut x, other, t.dict, t.max_len);
        }
        write_current(&x);
        let finding = exec(t, &x);
        report.execs += 1;
        let new = cov.take();
        if let Some(why) = finding {
            if known.insert(x.clone()) {
                record(&x, why, &mut report);
            }
            continue;
        }
        if new > 0 && known.insert(x.clone()) {
            if let Some(cd) = &corpus_dir {
                let _ = std::fs::write(cd.join(format!("{:016x}", hash(&x))), &x);
            }
            corpus.push(x);
        }
    }
    report.corpus = corpus.len();
    report.edges_hit = cov.edges_hit();
    report.secs = t0.elapsed().as_secs_f64();
    report
}

/// FNV-1a, for file names of inputs.
fn hash(x: &[u8]) -> u64 {
    x.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The quick mode: `execs` executions of `t` from a fixed seed; panics listing the
/// findings, if any.
pub fn quick(t: &Target, execs: u64) {
    let r = fuzz(t, &Budget { execs, secs: 600.0 }, 0x14, None);
    println!(
        "fuzz {}: {} execs in {:.1} s, corpus {}, {} findings",
        t.name,
        r.execs,
        r.secs,
        r.corpus,
        r.findings.len()
    );
    let shown: Vec<String> = r
        .findings
        .iter()
        .take(5)
        .map(|(x, why)| format!("{why} on {} bytes {:?}", x.len(), &x[..x.len().min(48)]))
        .collect();
    assert!(r.findings.is_empty(), "{}: {shown:#?}", t.name);
}

/// The long mode, one target: see the module docs.
#[test]
#[ignore = "long-running fuzzing; run through scripts/fuzz"]
fn fuzz_long() {
    let name = std::env::var("LAPMCAP_FUZZ_TARGET").expect("LAPMCAP_FUZZ_TARGET");
    let secs: f64 = std::env::var("LAPMCAP_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60.0);
    let seed: u64 = std::env::var("LAPMCAP_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let dir = PathBuf::from(std::env::var("LAPMCAP_FUZZ_DIR").expect("LAPMCAP_FUZZ_DIR"));
    let t = targets::all()
        .into_iter()
        .find(|t| t.name == name)
        .unwrap_or_else(|| panic!("no fuzz target {name}"));
    let r = fuzz(
        &t,
        &Budget {
            execs: u64::MAX,
            secs,
        },
        seed,
        Some(&dir),
    );
    let line = format!(
        "target {} seed {seed}: {} execs in {:.0} s ({:.0}/s), corpus {}, edges {}/{}, findings {}",
        t.name,
        r.execs,
        r.secs,
        r.execs as f64 / r.secs.max(1e-9),
        r.corpus,
        r.edges_hit,
        r.edges,
        r.findings.len()
    );
    println!("{line}");
    let _ = std::fs::write(dir.join(format!("report-{seed}.txt")), format!("{line}\n"));
}

/// The harness itself (issue 19): a panic while the seeds are built is that test failing
/// with its message, a panic of the fuzzed code is a finding, and neither leaves the
/// quiet hook on for the rest of the process.
mod harness {
    use super::*;

    fn panicking_seeds() -> Vec<Vec<u8>> {
        panic!("sample file not found: Sample1.ld")
    }

    fn panics_on_x(x: &[u8]) {
        if x.first() == Some(&b'x') {
            panic!("boom on x");
        }
    }

    fn seeds_x() -> Vec<Vec<u8>> {
        vec![b"x".to_vec(), b"y".to_vec()]
    }

    #[test]
    fn a_panic_in_the_seeds_fails_the_test_with_its_message() {
        let t = Target {
            name: "panicking_seeds",
            seeds: panicking_seeds,
            run: panics_on_x,
            dict: &[],
            max_len: 16,
        };
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
            fuzz(
                &t,
                &Budget {
                    execs: 10,
                    secs: 5.0,
                },
                1,
                None,
            )
        }));
        let msg = match r {
            Ok(_) => panic!("the seeds' panic was swallowed"),
            Err(p) => p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default(),
        };
        assert_eq!(msg, "sample file not found: Sample1.ld");
        assert!(!QUIET.with(|q| q.get()), "the quiet flag stayed on");
    }

    #[test]
    fn a_panic_of_the_fuzzed_code_is_a_finding_with_its_place() {
        let t = Target {
            name: "panics_on_x",
            seeds: seeds_x,
            run: panics_on_x,
            dict: &[],
            max_len: 16,
        };
        let r = fuzz(
            &t,
            &Budget {
                execs: 2,
                secs: 5.0,
            },
            1,
            None,
        );
        assert_eq!(r.execs, 2);
        assert_eq!(r.findings.len(), 1, "{:?}", r.findings);
        assert_eq!(r.findings[0].0, b"x".to_vec());
        assert!(
            r.findings[0].1.contains("fuzz/mod.rs") && r.findings[0].1.ends_with("boom on x"),
            "{}",
            r.findings[0].1
        );
        assert!(!QUIET.with(|q| q.get()));
    }

    #[test]
    fn a_panic_after_fuzzing_reaches_the_previous_hook() {
        // After a fuzzing run the process-wide hook delegates again: a later panic is
        // reported (here caught), not recorded as a fuzz location.
        let t = Target {
            name: "panics_on_x",
            seeds: seeds_x,
            run: panics_on_x,
            dict: &[],
            max_len: 16,
        };
        let _ = fuzz(
            &t,
            &Budget {
                execs: 1,
                secs: 5.0,
            },
            1,
            None,
        );
        LAST_PANIC.with(|p| p.borrow_mut().clear());
        let r = std::panic::catch_unwind(|| panic!("ordinary"));
        assert!(r.is_err());
        assert_eq!(LAST_PANIC.with(|p| p.borrow().clone()), "");
    }
}
