//! A mutation fuzzer on stable Rust over the glTF / GLB, native JSON and EXR paths: the
//! checked-in samples mutated with structure (tests/fuzzing/mutate.rs), each case run in
//! process on a worker thread with a panic hook, a time limit and an allocation watch (this
//! binary's global allocator). A finding is a panic (also one `load_bytes` caught), a case
//! over its time limit, a single allocation over 2 GiB or 3 GiB live at once, or an error that
//! does not start with the file's name; its input is written to `target/fuzz-findings/`.
//!
//! The suite runs a bounded number of cases (`a_bounded_fuzz_run_finds_nothing`); `scripts/fuzz
//! [SECONDS]` runs `fuzz_for_a_while` for longer, with a fresh seed. Every input a run ever
//! found is in `tests/data/fuzz/`, each with the clean error it must give (`NAME.expect`).

mod common;
#[path = "fuzzing/mutate.rs"]
mod mutate;

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use lacquer_importer::{load_bytes, ImportError, ImportOptions};
use mutate::Rng;

// ---------------------------------------------------------------------------------------
// Allocation watch.

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static LARGEST: AtomicUsize = AtomicUsize::new(0);
/// Requests over this are refused (the process aborts) rather than risk the machine.
const HARD_CAP: usize = 16 << 30;
const HUGE_SINGLE: usize = 2 << 30;
const HUGE_LIVE: usize = 3 << 30;

struct Watch;

fn grew(size: usize) {
    let live = LIVE.fetch_add(size, Ordering::Relaxed) + size;
    PEAK.fetch_max(live, Ordering::Relaxed);
    LARGEST.fetch_max(size, Ordering::Relaxed);
}

// SAFETY: every call goes to System; the counters only watch.
unsafe impl GlobalAlloc for Watch {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if l.size() > HARD_CAP {
            return std::ptr::null_mut();
        }
        grew(l.size());
        System.alloc(l)
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        if l.size() > HARD_CAP {
            return std::ptr::null_mut();
        }
        grew(l.size());
        System.alloc_zeroed(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if new > HARD_CAP {
            return std::ptr::null_mut();
        }
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        grew(new);
        System.realloc(p, l, new)
    }
}

#[global_allocator]
static GLOBAL: Watch = Watch;

// ---------------------------------------------------------------------------------------
// Targets and cases.

#[derive(Clone, Copy, Debug, PartialEq)]
enum Target {
    /// `load_bytes` of glTF JSON, GLB or a native document, with geometry.
    Gltf,
    /// The same, materials only.
    GltfMaterials,
    /// The importer's texture decoding (USD textures, EXR).
    Texture,
}

impl Target {
    fn of(path: &Path) -> Target {
        match path.extension().and_then(|e| e.to_str()) {
            Some("exr" | "png" | "hdr" | "tga") => Target::Texture,
            _ if path.to_string_lossy().contains(".materials.") => Target::GltfMaterials,
            _ => Target::Gltf,
        }
    }
}

const SOURCE: &str = "fuzz-case";
const WORKER: &str = "fuzz-worker";

/// What one case gave: None is fine (an import or a clean error), Some says what is wrong.
fn run_case(target: Target, bytes: &[u8], base: &Path) -> Result<String, String> {
    match target {
        Target::Gltf | Target::GltfMaterials => {
            let opts = ImportOptions { geometry: target == Target::Gltf, ..Default::default() };
            match load_bytes(bytes, base, SOURCE, &opts) {
                Ok(_) => Ok("imported".into()),
                Err(ImportError::Panic { message, .. }) => Err(format!("panic: {message}")),
                Err(e) if !e.to_string().starts_with(SOURCE) => Err(format!("an error that does not name the file: {e}")),
                Err(e) => Ok(e.to_string()),
            }
        }
        Target::Texture => match lacquer_importer::usd::decode_texture(bytes, "fuzz-case.exr") {
            Ok((w, h, px)) if px.len() != w as usize * h as usize => Err(format!("{w}x{h} with {} pixels", px.len())),
            Ok((w, h, _)) => Ok(format!("decoded {w}x{h}")),
            Err(e) => Ok(e),
        },
    }
}

/// Runs cases on one worker thread, each within `limit`; a case past it stops the run (the
/// thread cannot be stopped: the process ends with the test).
struct Runner {
    jobs: mpsc::Sender<(Target, Vec<u8>)>,
    results: mpsc::Receiver<(Result<String, String>, usize, usize)>,
    limit: Duration,
    _base: tempfile::TempDir,
}

impl Runner {
    fn new(limit: Duration) -> Runner {
        // The worker's panics are silent: they are findings, reported with their input.
        static HOOK: std::sync::Once = std::sync::Once::new();
        HOOK.call_once(|| {
            let default = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if std::thread::current().name() == Some(WORKER) {
                    PANIC.with(|p| *p.borrow_mut() = Some(info.to_string()));
                } else {
                    default(info);
                }
            }));
        });
        let base = tempfile::tempdir().unwrap();
        let dir = base.path().to_path_buf();
        let (jobs, rx) = mpsc::channel::<(Target, Vec<u8>)>();
        let (tx, results) = mpsc::channel();
        let worker = std::thread::Builder::new().name(WORKER.into());
        worker
            .spawn(move || {
                for (target, bytes) in rx {
                    let before = LIVE.load(Ordering::Relaxed);
                    PEAK.store(before, Ordering::Relaxed);
                    LARGEST.store(0, Ordering::Relaxed);
                    let r = std::panic::catch_unwind(|| run_case(target, &bytes, &dir)).unwrap_or_else(|_| {
                        Err(format!("panic: {}", PANIC.with(|p| p.borrow_mut().take()).unwrap_or_default()))
                    });
                    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(before);
                    if tx.send((r, peak, LARGEST.load(Ordering::Relaxed))).is_err() {
                        break;
                    }
                }
            })
            .unwrap();
        Runner { jobs, results, limit, _base: base }
    }

    /// What is wrong with this case, if anything (None: fine), and its outcome.
    fn check(&self, target: Target, bytes: &[u8]) -> Result<String, String> {
        let t = Instant::now();
        self.jobs.send((target, bytes.to_vec())).unwrap();
        match self.results.recv_timeout(self.limit) {
            Ok((Err(e), _, _)) => Err(e),
            Ok((Ok(_), _, largest)) if largest > HUGE_SINGLE => Err(format!("a single allocation of {largest} bytes")),
            Ok((Ok(_), peak, _)) if peak > HUGE_LIVE => Err(format!("{peak} bytes live at once")),
            Ok((Ok(outcome), _, _)) => Ok(outcome),
            Err(_) => Err(format!("a hang: no answer within {:?}", t.elapsed())),
        }
    }
}

thread_local! {
    static PANIC: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The seeds: every checked-in sample of the three kinds.
fn seeds() -> Vec<(Target, Vec<u8>)> {
    let mut out = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join("samples"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "glb"))
        .collect();
    files.extend(
        std::fs::read_dir(root().join("importer/tests/data")).unwrap().map(|e| e.unwrap().path()).filter(|p| p.is_file()),
    );
    for d in std::fs::read_dir(root().join("samples/goldens")).unwrap() {
        files.extend(std::fs::read_dir(d.unwrap().path()).unwrap().map(|e| e.unwrap().path()));
    }
    files.sort();
    for f in files {
        let target = Target::of(&f);
        out.push((target, std::fs::read(&f).unwrap()));
        if target == Target::Gltf {
            out.push((Target::GltfMaterials, std::fs::read(&f).unwrap()));
        }
    }
    out
}

struct Report {
    cases: usize,
    findings: Vec<String>,
    outcomes: std::collections::BTreeMap<String, usize>,
}

/// Runs `cases` mutated cases (or until `until`), from `seed`.
fn fuzz(seed: u64, cases: usize, until: Option<Instant>, limit: Duration) -> Report {
    let seeds = seeds();
    assert!(seeds.len() >= 20, "{} seeds", seeds.len());
    let runner = Runner::new(limit);
    let mut rng = Rng::new(seed);
    let out_dir = root().join("target/fuzz-findings");
    let mut report = Report { cases: 0, findings: Vec::new(), outcomes: Default::default() };
    while report.cases < cases && until.is_none_or(|u| Instant::now() < u) {
        let (target, base) = rng.pick(&seeds);
        let input = match target {
            Target::Texture => mutate::mutate_exr(&mut rng, base),
            _ => mutate::mutate_gltf(&mut rng, base),
        };
        report.cases += 1;
        match runner.check(*target, &input) {
            Ok(outcome) => {
                // Outcomes by their first words, to see what the mutations reach.
                let key: String = outcome.trim_start_matches(SOURCE).split(':').take(2).collect::<Vec<_>>().join(":");
                *report.outcomes.entry(key.chars().take(60).collect()).or_default() += 1;
            }
            Err(problem) => {
                std::fs::create_dir_all(&out_dir).unwrap();
                let ext = match target {
                    Target::Texture => "exr",
                    Target::GltfMaterials => "materials.glb",
                    Target::Gltf => "glb",
                };
                let name = format!("case-{seed}-{}.{ext}", report.cases);
                std::fs::write(out_dir.join(&name), &input).unwrap();
                std::fs::write(out_dir.join(format!("{name}.txt")), &problem).unwrap();
                report.findings.push(format!("{name}: {problem}"));
                if problem.starts_with("a hang") {
                    break;
                }
            }
        }
    }
    report
}

fn print(report: &Report, wall: Duration) {
    println!(
        "{} cases in {:.1} s ({:.0}/s); {} findings",
        report.cases,
        wall.as_secs_f64(),
        report.cases as f64 / wall.as_secs_f64(),
        report.findings.len()
    );
    let mut top: Vec<_> = report.outcomes.iter().collect();
    top.sort_by(|a, b| b.1.cmp(a.1));
    for (k, n) in top.iter().take(25) {
        println!("  {n:6}  {k}");
    }
    for f in &report.findings {
        println!("FINDING {f}");
    }
}

#[test]
fn a_bounded_fuzz_run_finds_nothing() {
    let t = Instant::now();
    let report = fuzz(20261217, 4000, Some(Instant::now() + Duration::from_secs(40)), Duration::from_secs(10));
    print(&report, t.elapsed());
    assert!(report.cases >= 500, "only {} cases ran", report.cases);
    assert!(report.findings.is_empty(), "{:#?}", report.findings);
}

#[test]
#[ignore = "long: scripts/fuzz [SECONDS] runs it (LACQUER_FUZZ_SECONDS, LACQUER_FUZZ_SEED)"]
fn fuzz_for_a_while() {
    let seconds: u64 = std::env::var("LACQUER_FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(600);
    let seed: u64 = std::env::var("LACQUER_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs());
    println!("seed {seed}, {seconds} s");
    let t = Instant::now();
    let report = fuzz(seed, usize::MAX, Some(Instant::now() + Duration::from_secs(seconds)), Duration::from_secs(5));
    print(&report, t.elapsed());
    assert!(report.findings.is_empty(), "{:#?}", report.findings);
}

/// Every input a run found: a clean error (the `.expect` file's text in its message), in
/// seconds, with no panic and no huge allocation.
#[test]
fn every_fuzz_finding_is_now_a_clean_error() {
    let dir = root().join("importer/tests/data/fuzz");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e != "expect"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no regression inputs in {}", dir.display());
    let runner = Runner::new(Duration::from_secs(10));
    for f in &files {
        let expect_file = PathBuf::from(format!("{}.expect", f.display()));
        let expect = std::fs::read_to_string(&expect_file)
            .unwrap_or_else(|_| panic!("{} has no {}", f.display(), expect_file.display()));
        let outcome = runner.check(Target::of(f), &std::fs::read(f).unwrap());
        match outcome {
            Ok(message) => {
                assert!(message.contains(expect.trim()), "{}: {message:?} does not say {:?}", f.display(), expect.trim())
            }
            Err(problem) => panic!("{}: {problem}", f.display()),
        }
    }
}
