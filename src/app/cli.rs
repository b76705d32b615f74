//! Command-line flags, parsed in one place (clap derive). The CLI contract of DESIGN.md:
//! these names are what scripts and CI pipelines call; extend, never rename. Options that
//! several subcommands share are defined once (`VehicleArg`, `MapArg`, `GridArg`,
//! `LapArgs`, `EnvelopeArgs`) with their defaults taken from the library's `Default`s.

use std::path::PathBuf;
use std::str::FromStr;

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand};

use lapmcap::envelope::fit::DEFAULT_INSIDE_WEIGHT;
use lapmcap::envelope::FitBounds;
use lapmcap::lap::{
    AccelLongSource, CurvatureOptions, CurvatureSource, GripOptions, GripRule, TableOptions,
};
use lapmcap::logger::GeoPoint;
use lapmcap::ocp::ProblemKind;
use lapmcap::outputs::OutputEncoding;
use lapmcap::sim::write::Layout;
use lapmcap::sim::SimOptions;
use lapmcap::study::AxisRange;
use lapmcap::study::KappaPerLap;

/// A flag whose values are `names`, parsed into the library type `T`.
fn choice<T>(names: &'static [&'static str]) -> impl TypedValueParser<Value = T>
where
    T: FromStr<Err = String> + Clone + Send + Sync + 'static,
{
    PossibleValuesParser::new(names).try_map(|s| s.parse::<T>())
}

#[derive(Debug, Parser)]
#[command(
    name = "lapmcap",
    version,
    about = "Minimum-lap-time energy management from logged race-car laps (MCAP)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Read a logged lap, rebuild it on the distance grid and report it.
    Ingest(IngestArgs),
    /// List an MCAP file's channels, the signals the channel map resolves, and its laps.
    Inspect(InspectArgs),
    /// Fit the g-g envelope (Problem 2) to a grip-limited point table.
    Fit(FitArgs),
    /// Solve Problem 1 (g-g envelope) or Problem 3 (v_max profile) on a curvature profile.
    Solve(SolveArgs),
    /// Simulate a session on a track and write it as telemetry MCAP.
    Simulate(SimulateArgs),
    /// Convert a logger file (MoTeC .ld, AiM / MoTeC / RaceCapture CSV) into MCAP: every
    /// channel at its own rate, names, units and header metadata kept, the logger's lap
    /// timing as /logger/laps.
    Convert(ConvertArgs),
    /// Check measured laps against their optima (and a baseline) for CI: exit 0 when every
    /// check holds, 1 when one fails; JUnit and Markdown on request.
    Compare(Box<CompareArgs>),
    /// Draw a study for people: OUT/index.html with PNG and SVG figures (speed and ΔT,
    /// g-g per velocity class, half-axes against speed, relaxations, energy management,
    /// track map) and the per-segment table.
    Report(ReportArgs),
    /// Identify the car from its own log (power at the wheels, drag and rolling
    /// resistance per mass, from full-throttle and coasting samples) and write it as a
    /// vehicle TOML.
    Identify(IdentifyArgs),
    /// Solve Problem 1 at every point of a grid of fuel targets, battery delta targets,
    /// grip scales and masses on one lap: lap times, marginal values of energy (s/MJ),
    /// tightness; JSON, CSV or Parquet, and the front and marginal-value plots.
    Sweep(Box<SweepArgs>),
    /// Plan a race's energy across laps: fuel and battery per lap that minimise the race
    /// time under the fuel total, the battery's bounds lap by lap and its finish floor,
    /// with the fuel's mass on board and grip falling over the race; the gain over an
    /// equal split, marginal values per lap, optionally the whole race as one SOCP.
    Plan(Box<PlanArgs>),
    /// Study every complete lap of every session of a manifest into one hive-partitioned
    /// Parquet dataset (OUT/laps, OUT/segments), on both cores; shardable for array jobs
    /// (Slurm, Kubernetes Indexed Jobs); a rerun skips what is up to date. Exit 1 when a
    /// session failed (its error row is in the dataset).
    Batch(Box<BatchArgs>),
}

#[derive(Debug, Args)]
pub struct BatchArgs {
    /// The sessions: one local path per line, optionally a TAB and that file's channel
    /// map; `#` starts a comment; relative paths from the manifest's directory.
    #[arg(long, value_name = "FILES.txt")]
    pub manifest: PathBuf,
    /// Directory of the dataset (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub study: StudyArgs,
    /// Identify the car of each session from its log and use it instead of a vehicle
    /// file.
    #[arg(long, conflicts_with = "vehicle")]
    pub identify_vehicle: bool,
    /// The car's mass with --identify-vehicle [kg].
    #[arg(long, value_name = "KG", requires = "identify_vehicle")]
    pub mass: Option<f64>,
    /// This task's share of the manifest: every N-th entry from entry K (0-based);
    /// default: from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX
    /// with --shards, else the whole manifest.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// The number of shards of a Kubernetes Indexed Job (its completions), with the
    /// task's index from JOB_COMPLETION_INDEX.
    #[arg(long, value_name = "N")]
    pub shards: Option<u64>,
    /// Study every session again, even those whose outputs are up to date.
    #[arg(long)]
    pub force: bool,
    /// Per-session outputs of `ingest` besides the dataset, under OUT/outputs/: none,
    /// the summary JSON of each studied lap, or all (summary, MCAP, Rerun recording).
    #[arg(long, default_value_t = lapmcap::batch::SessionOutputs::None,
          value_parser = choice::<lapmcap::batch::SessionOutputs>(&lapmcap::batch::SessionOutputs::NAMES))]
    pub outputs: lapmcap::batch::SessionOutputs,
    /// Encoding of lapmcap's channels in <stem>.lapmcap.mcap (--outputs all).
    #[arg(long, default_value_t = OutputEncoding::Protobuf,
          value_parser = choice::<OutputEncoding>(&OutputEncoding::NAMES))]
    pub output_encoding: OutputEncoding,
    /// Print the batch report as JSON on stdout (no progress display).
    #[arg(long)]
    pub json: bool,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The options of a study, shared by `ingest`, `compare` and `report`.
#[derive(Debug, Args)]
pub struct StudyArgs {
    #[command(flatten)]
    pub map: MapArg,
    #[command(flatten)]
    pub vehicle: VehicleArg,
    #[command(flatten)]
    pub grid: GridArg,
    /// The circuit's length [m], when known: every lap is checked against it (default:
    /// the map's `track_length_m`, else the laps' consensus).
    #[arg(long, value_name = "M", value_parser = parse_length)]
    pub track_length: Option<f64>,
    #[command(flatten)]
    pub limit: LimitArg,
    #[command(flatten)]
    pub lap_args: LapArgs,
    #[command(flatten)]
    pub envelope: EnvelopeArgs,
    /// Go on when the data break a units or sign check (the findings become warnings).
    #[arg(long)]
    pub accept_warnings: bool,
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The logged session (MCAP or a logger file); optional with --sweep or --plan.
    #[arg(value_name = "LAP.mcap", required_unless_present_any = ["sweep", "plan"])]
    pub input: Option<PathBuf>,
    /// A sweep's document (what `lapmcap sweep --json` writes): its front and marginal
    /// values and the table of its points go into the report (after the lap's, with a LAP).
    #[arg(long, value_name = "SWEEP.json")]
    pub sweep: Option<PathBuf>,
    /// A plan's document (what `lapmcap plan --json` writes): its figure, the table of
    /// its laps, the race times, the monolithic check, the fuel-mass sensitivity and the
    /// convergence go into the report (after the lap's and the sweep's).
    #[arg(long, value_name = "PLAN.json")]
    pub plan: Option<PathBuf>,
    #[command(flatten)]
    pub study: StudyArgs,
    /// Directory of index.html and the figures (created if missing).
    #[arg(long, short = 'o', value_name = "DIR")]
    pub out: PathBuf,
    /// Lap number to draw; default: the fastest complete lap.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub lap: Option<i64>,
    /// Print what was written as JSON (no progress display).
    #[arg(long)]
    pub json: bool,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The logged sessions (MCAP or logger files).
    #[arg(value_name = "LAP.mcap", required = true)]
    pub inputs: Vec<PathBuf>,
    #[command(flatten)]
    pub study: StudyArgs,
    /// Lap number to check; default: the fastest complete lap.
    #[arg(
        long,
        value_name = "N",
        allow_negative_numbers = true,
        conflicts_with = "laps"
    )]
    pub lap: Option<i64>,
    /// `all`: check every complete lap of each session.
    #[arg(long, value_name = "all", value_parser = ["all"])]
    pub laps: Option<String>,
    /// Checks file (TOML, `version = 1`, [p1] / [p3] limits, [baseline] tolerances).
    #[arg(long, value_name = "C.toml")]
    pub checks: Option<PathBuf>,
    /// Largest |T_opt − T_measured| of P1 and P3 [s].
    #[arg(long, value_name = "S")]
    pub max_lap_time_delta: Option<f64>,
    /// Largest |T_opt − T_measured| / T_measured of P1 and P3 [%].
    #[arg(long, value_name = "P")]
    pub max_lap_time_delta_pct: Option<f64>,
    /// Largest RMS of Δv of P1 and P3 [m/s].
    #[arg(long, value_name = "MPS")]
    pub max_dv_rms: Option<f64>,
    /// Largest |Δv| of P1 and P3 [m/s].
    #[arg(long, value_name = "MPS")]
    pub max_dv_abs: Option<f64>,
    /// An earlier run's summary, or a directory of them (`--save-baseline`).
    #[arg(long, value_name = "B.summary.json|DIR")]
    pub baseline: Option<PathBuf>,
    /// Baseline tolerance of each optimal lap time [s].
    #[arg(long, value_name = "S")]
    pub baseline_lap_time_tol: Option<f64>,
    /// Baseline tolerance of each envelope parameter [%].
    #[arg(long, value_name = "PCT")]
    pub baseline_envelope_tol: Option<f64>,
    /// Baseline tolerance of each segment's P1 time [s].
    #[arg(long, value_name = "S")]
    pub baseline_segment_tol: Option<f64>,
    /// Sectors file (TOML, `version = 1`, [[sector]] name, start_m) instead of the
    /// corners and straights found from the curvature.
    #[arg(long, value_name = "S.toml")]
    pub sectors: Option<PathBuf>,
    /// Write each lap's summary into DIR (`<stem>.lap<N>.summary.json`), a later --baseline.
    #[arg(long, value_name = "DIR")]
    pub save_baseline: Option<PathBuf>,
    /// Write JUnit XML here (one test case per lap and check).
    #[arg(long, value_name = "F.xml")]
    pub junit: Option<PathBuf>,
    /// Write a Markdown summary here (a table per lap, the largest losses).
    #[arg(long, value_name = "F.md")]
    pub markdown: Option<PathBuf>,
    /// Print the verdicts as JSON (no progress display).
    #[arg(long)]
    pub json: bool,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// The logged session (MCAP, or a logger file).
    #[arg(value_name = "LAP")]
    pub input: PathBuf,
    #[command(flatten)]
    pub map: MapArg,
    /// The car's mass [kg]; lap times depend only on the per-mass values, so without it
    /// a stated default is written.
    #[arg(long, value_name = "KG")]
    pub mass: Option<f64>,
    /// Write the vehicle TOML here (default: print it).
    #[arg(long, short, value_name = "V.toml")]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub lap_args: LapArgs,
    /// Go on when the data break a units or sign check (the findings become warnings).
    #[arg(long)]
    pub accept_warnings: bool,
    /// Print the identification report as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// The logger file.
    #[arg(value_name = "IN.ld|IN.csv")]
    pub input: PathBuf,
    /// Output MCAP file.
    #[arg(long, short, value_name = "OUT.mcap")]
    pub output: PathBuf,
    /// Message encoding of the converted channels.
    #[arg(long, default_value_t = OutputEncoding::Json,
          value_parser = choice::<OutputEncoding>(&OutputEncoding::NAMES))]
    pub encoding: OutputEncoding,
    /// Start/finish line for GPS lap timing when the file has no timing of its own
    /// ("LAT,LON" in degrees).
    #[arg(long, value_name = "LAT,LON", value_parser = parse_geo)]
    pub finish_line: Option<GeoPoint>,
    /// Print the conversion report as JSON.
    #[arg(long)]
    pub json: bool,
}

fn parse_geo(s: &str) -> Result<GeoPoint, String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected LAT,LON, got '{s}'"))?;
    let lat: f64 = a
        .trim()
        .parse()
        .map_err(|_| format!("latitude '{a}' is not a number"))?;
    let lon: f64 = b
        .trim()
        .parse()
        .map_err(|_| format!("longitude '{b}' is not a number"))?;
    if !(lat.abs() <= 90.0 && lon.abs() <= 180.0) {
        return Err(format!("'{s}' is not a latitude,longitude in degrees"));
    }
    Ok(GeoPoint {
        lat_deg: lat,
        lon_deg: lon,
    })
}

/// `--vehicle`.
#[derive(Debug, Args)]
pub struct VehicleArg {
    /// Vehicle parameter file (TOML); default: the built-in f1-hybrid car.
    #[arg(long, value_name = "V.toml")]
    pub vehicle: Option<PathBuf>,
}

/// `--map`.
#[derive(Debug, Args)]
pub struct MapArg {
    /// Channel map (TOML) for a non-canonical layout; default: the built-in map of a
    /// logger file, else the canonical layout.
    #[arg(long, value_name = "MAP.toml")]
    pub map: Option<PathBuf>,
}

/// `--max-record-size`: the limit on one MCAP record and one chunk's decompressed size.
#[derive(Debug, Args)]
pub struct LimitArg {
    /// Largest MCAP record (message, schema, metadata) and decompressed chunk to read, in
    /// bytes or with a K/M/G suffix (binary); larger ones are refused before anything is
    /// allocated.
    #[arg(long, value_name = "BYTES", value_parser = parse_size,
          default_value_t = lapmcap::ingest::records::DEFAULT_MAX_RECORD_SIZE)]
    pub max_record_size: u64,
}

/// A positive length in metres.
fn parse_length(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a positive length in metres")),
    }
}

/// "268435456", "256M", "1G", "64K" (binary multiples).
fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (num, mul) = match t.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => {
            let mul: u64 = match c.to_ascii_uppercase() {
                'K' => 1 << 10,
                'M' => 1 << 20,
                'G' => 1 << 30,
                _ => return Err(format!("'{s}': the suffix is K, M or G")),
            };
            (&t[..i], mul)
        }
        _ => (t, 1),
    };
    let n: u64 = num
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a size in bytes (e.g. 268435456, 256M, 1G)"))?;
    n.checked_mul(mul)
        .filter(|&b| b >= 1024)
        .ok_or_else(|| format!("'{s}': the limit must be at least 1K and fit in 64 bits"))
}

/// `--ds`.
#[derive(Debug, Args)]
pub struct GridArg {
    /// Grid spacing Δs [m].
    #[arg(long, default_value_t = TableOptions::default().ds)]
    pub ds: f64,
}

/// How a measured lap is rebuilt on the grid: curvature and grip-limited settings.
#[derive(Debug, Args)]
pub struct LapArgs {
    /// How to reconstruct the path curvature; auto: the source whose heading closes best
    /// over the lap (a tie goes to the yaw rate; the GPS course only when it is the lap's
    /// one source); course: −dχ/ds of the GPS course over ground; fused: the x/y path's
    /// long wavelengths with the yaw rate's short ones, its scale and offset found against
    /// the path.
    #[arg(long, default_value_t = CurvatureOptions::default().source,
          value_parser = choice::<CurvatureSource>(&CurvatureSource::NAMES))]
    pub curvature_source: CurvatureSource,
    /// σ of the distance-domain (Gaussian) curvature smoothing [m]; default: chosen by
    /// cross-validation (1-8 m) for a measured a-lat, yaw rate or course, 1 for one
    /// derived from the GPS path (smooth already), 8 (xy).
    #[arg(long, value_name = "M")]
    pub curvature_smoothing: Option<f64>,
    /// Samples below this speed do not contribute to the curvature [m/s].
    #[arg(long, default_value_t = CurvatureOptions::default().min_speed_mps)]
    pub curvature_min_speed: f64,
    /// Scale the curvature so that the lap's heading closes on a whole turn exactly.
    #[arg(long)]
    pub close_heading: bool,
    /// Grip-limited when throttle is below this fraction of the full-throttle level.
    #[arg(long, default_value_t = GripOptions::default().throttle_threshold)]
    pub throttle_threshold: f64,
    /// The full-throttle (wide-open) throttle reading as a fraction; default: calibrated
    /// from the lap (the top of its throttle distribution). 1 with --throttle-threshold
    /// 0.99 is the paper's rule as printed.
    #[arg(long, value_name = "FRACTION")]
    pub full_throttle: Option<f64>,
    /// Grip-limited only above this speed [m/s].
    #[arg(long, default_value_t = GripOptions::default().min_speed_mps)]
    pub gl_min_speed: f64,
    /// Which samples are grip-limited: the paper's throttle rule, or combined (throttle
    /// rule, transients dropped, only samples near their speed band's g-g boundary).
    #[arg(long, default_value_t = GripOptions::default().rule,
          value_parser = choice::<GripRule>(&GripRule::NAMES))]
    pub gl_rule: GripRule,
    /// Combined rule: keep samples within this share of their band's g-g boundary.
    #[arg(long, default_value_t = GripOptions::default().boundary_margin)]
    pub gl_boundary_margin: f64,
    /// The longitudinal acceleration of the g-g plane; auto: the accelerometer unless it
    /// disagrees with dv/dt of the speed in a speed band.
    #[arg(long, default_value_t = AccelLongSource::Auto,
          value_parser = choice::<AccelLongSource>(&AccelLongSource::NAMES))]
    pub accel_long_source: AccelLongSource,
}

/// How Problem 2 fits an envelope: its loss and its bounds.
#[derive(Debug, Args)]
pub struct FitSettings {
    /// The loss: the paper's distance Σδ; asymmetric (points inside the envelope weigh
    /// --fit-inside-weight, so samples below the limit pull less); trimmed (the
    /// distance over the points not farther inside than 2.5 × the points' noise about
    /// the envelope, read from the points outside it); or screened (the default: the
    /// asymmetric loss over the points not farther inside than 4 × that noise, so that
    /// stretches driven well inside the limit do not pull the boundary in).
    #[arg(long, default_value = "screened",
          value_parser = PossibleValuesParser::new(lapmcap::envelope::fit::Loss::NAMES))]
    pub fit_loss: String,
    /// Weight of the points inside the envelope with --fit-loss asymmetric or screened.
    #[arg(long, default_value_t = DEFAULT_INSIDE_WEIGHT, value_name = "W")]
    pub fit_inside_weight: f64,
    /// Bounds of the fit: physical (a_lat,max non-decreasing with speed; never more than
    /// --fit-margin below a speed band's 95th-percentile cornering and braking, nor the
    /// traction limit below the lap's achieved traction), combined (physical, and a
    /// band's 95th-percentile normalised radius at most 1/(1 − --fit-margin), so that
    /// points that corner and drive at once lie inside too) or none (the paper's
    /// Problem 2 as printed).
    #[arg(long, default_value = "physical", value_parser = ["physical", "combined", "none"])]
    pub fit_bounds: String,
    /// Margin of the percentile floors of the physical bounds (fraction).
    #[arg(long, default_value_t = FitBounds::default().percentile_margin.unwrap_or(0.1))]
    pub fit_margin: f64,
    /// How a_lat,max depends on speed: held-out (the default: constant, unless the
    /// quadratic's loss on stretches of the lap left out of the fit is lower by more than
    /// 1 %), or constant, linear or quadratic as given (quadratic is the paper's).
    #[arg(long, default_value = "held-out",
          value_parser = ["held-out", "constant", "linear", "quadratic"])]
    pub fit_speed_model: String,
    /// The envelope's shape: auto (the default: the paper's half-ellipses, unless the
    /// lap's points reach past them combining cornering with drive or braking — the box of
    /// the pure limits cut by a wider ellipse, its radius ρ fitted, lowers the loss on
    /// stretches of the lap left out of the fit by more than 1 % and moves the boundary by
    /// more than twice the points' noise), half-ellipses (the paper's) or combined (that
    /// shape, ρ fitted).
    #[arg(long, default_value = "auto",
          value_parser = ["auto", "half-ellipses", "combined"])]
    pub fit_shape: String,
}

/// Which envelope Problem 1 uses on a measured lap.
#[derive(Debug, Args)]
pub struct EnvelopeArgs {
    #[command(flatten)]
    pub fit: FitSettings,
    /// Use this envelope (envelope JSON) instead of fitting one to the lap.
    #[arg(long, value_name = "E.json")]
    pub envelope: Option<PathBuf>,
    /// Scale the envelope's grip by κ (paper eq. 65: c1, c2, c3 times κ).
    #[arg(long, value_name = "K")]
    pub kappa: Option<f64>,
    /// Find the κ that best matches the lap's grip-limited samples and apply it
    /// (with --envelope: scale a base envelope to this lap).
    #[arg(long)]
    pub identify_kappa: bool,
}

#[derive(Debug, Args)]
pub struct SolveArgs {
    /// Curvature CSV: s_m, gamma_1pm [, slope_rad, v_max_mps], one closed lap.
    #[arg(long, value_name = "C.csv")]
    pub curvature: PathBuf,
    #[command(flatten)]
    pub grid: GridArg,
    #[command(flatten)]
    pub vehicle: VehicleArg,
    /// Envelope JSON {"c1","c2","c3","r_pos","r_neg"}.
    #[arg(long, value_name = "E.json")]
    pub envelope: PathBuf,
    /// Which problem to solve.
    #[arg(long, value_parser = choice::<ProblemKind>(&["p1", "p3"]))]
    pub problem: ProblemKind,
    /// Grip scale κ (multiplies c1, c2, c3).
    #[arg(long, default_value_t = 1.0)]
    pub kappa: f64,
    /// Also write the JSON to this file (stdout then gets a one-line summary).
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,
}

/// An `A:B:N` range (or a single value) of a sweep axis.
fn parse_range(s: &str) -> Result<AxisRange, String> {
    s.parse()
}

/// The lap of `sweep` and `plan`: a logged session studied up to its envelope, or a
/// curvature CSV with an envelope, and the study flags that read the session.
#[derive(Debug, Args)]
pub struct LapSourceArgs {
    /// A logged session (MCAP or a logger file), studied as `ingest` does up to the
    /// envelope (its lap, grid, fitted envelope or --envelope); or give --curvature.
    #[arg(
        value_name = "LAP.mcap",
        required_unless_present = "curvature",
        conflicts_with = "curvature"
    )]
    pub input: Option<PathBuf>,
    /// Curvature CSV (as `lapmcap solve` takes it): s_m, gamma_1pm [, slope_rad, ...].
    #[arg(long, value_name = "C.csv", requires = "envelope")]
    pub curvature: Option<PathBuf>,
    /// Envelope JSON {"c1","c2","c3","r_pos","r_neg"} (with a LAP: instead of fitting).
    #[arg(long, value_name = "E.json")]
    pub envelope: Option<PathBuf>,
    /// Lap number to study with a LAP; default: the fastest complete lap.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub lap: Option<i64>,
    #[command(flatten)]
    pub map: MapArg,
    #[command(flatten)]
    pub lap_args: LapArgs,
    #[command(flatten)]
    pub fit: FitSettings,
    /// Go on when the data break a units or sign check (with a LAP).
    #[arg(long)]
    pub accept_warnings: bool,
}

#[derive(Debug, Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub source: LapSourceArgs,
    #[command(flatten)]
    pub vehicle: VehicleArg,
    #[command(flatten)]
    pub grid: GridArg,
    /// Fuel energy targets E_f,target [MJ]: N values from A to B, or one value.
    #[arg(long, value_name = "A:B:N", value_parser = parse_range)]
    pub fuel_mj: AxisRange,
    /// Battery delta targets ΔE_b,target [MJ] (default: the vehicle's).
    #[arg(long, value_name = "A:B:N", value_parser = parse_range, allow_hyphen_values = true)]
    pub battery_delta_mj: Option<AxisRange>,
    /// Grip scales κ (multiply c1, c2, c3; default 1).
    #[arg(long, value_name = "A:B:N", value_parser = parse_range)]
    pub kappa: Option<AxisRange>,
    /// Vehicle masses [kg] (default: the vehicle's).
    #[arg(long, value_name = "A:B:N", value_parser = parse_range)]
    pub mass_kg: Option<AxisRange>,
    /// Write the sweep JSON to this file; `--json` alone (or `-`) prints it on stdout
    /// (no progress display).
    #[arg(long, value_name = "OUT.json", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
    /// Write the points as CSV.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Write the points as Parquet.
    #[arg(long, value_name = "OUT.parquet")]
    pub parquet: Option<PathBuf>,
    /// Directory of the plots (front and marginal values, PNG and SVG; created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Build the program and a fresh solver at every point instead of updating one
    /// persistent solver per worker (for comparison; same results).
    #[arg(long)]
    pub no_persistent: bool,
    /// Number of workers (default: one per core).
    #[arg(long, value_name = "N")]
    pub workers: Option<usize>,
    #[command(flatten)]
    pub limit: LimitArg,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `K1:KL` of `plan --kappa-per-lap`.
fn parse_kappa_per_lap(s: &str) -> Result<KappaPerLap, String> {
    s.parse()
}

/// A number > 0.
fn parse_positive(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("'{s}' is not a number > 0")),
    }
}

/// A finite number >= 0.
fn parse_nonnegative(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("'{s}' is not a finite number >= 0")),
    }
}

/// `on` or `off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OnOff {
    On,
    Off,
}

#[derive(Debug, Args)]
pub struct PlanArgs {
    #[command(flatten)]
    pub source: LapSourceArgs,
    #[command(flatten)]
    pub vehicle: VehicleArg,
    #[command(flatten)]
    pub grid: GridArg,
    /// Number of race laps L (at least 1).
    #[arg(long, value_name = "L", value_parser = clap::value_parser!(u32).range(1..), allow_hyphen_values = true)]
    pub race_laps: u32,
    /// Fuel energy for the whole race [MJ].
    #[arg(long, value_name = "F", value_parser = parse_positive, allow_hyphen_values = true)]
    pub fuel_total_mj: f64,
    /// Battery state of charge at the start [MJ] (default: the vehicle's initial charge).
    #[arg(long, value_name = "B0", value_parser = parse_nonnegative, allow_hyphen_values = true)]
    pub battery_start_mj: Option<f64>,
    /// Least battery state of charge at the finish [MJ] (default: the start charge).
    #[arg(long, value_name = "B1", value_parser = parse_nonnegative, allow_hyphen_values = true)]
    pub battery_end_min_mj: Option<f64>,
    /// Each lap's mass includes the fuel on board at its start (the vehicle's mass is
    /// then the dry mass; the whole fuel total is on board at the start).
    #[arg(long, value_name = "on|off", value_enum, default_value = "on")]
    pub fuel_mass: OnOff,
    /// Grip scale κ from the first lap to the last, linear in between (tyre wear).
    #[arg(long, value_name = "K1:KL", value_parser = parse_kappa_per_lap, allow_hyphen_values = true)]
    pub kappa_per_lap: Option<KappaPerLap>,
    /// κ falls by G per kg of fuel on board: a tyre-load-sensitivity figure the
    /// envelope (in accelerations) leaves out (default 0).
    #[arg(long, value_name = "G", default_value_t = 0.0, value_parser = parse_nonnegative, allow_hyphen_values = true)]
    pub grip_per_kg: f64,
    /// Also solve the whole race as one SOCP (each lap's mass as in the plan) and report
    /// the difference (for small L: its size grows with L).
    #[arg(long)]
    pub check_monolithic: bool,
    /// Write the plan JSON to this file; `--json` alone (or `-`) prints it on stdout
    /// (no progress display).
    #[arg(long, value_name = "OUT.json", num_args = 0..=1, default_missing_value = "-")]
    pub json: Option<PathBuf>,
    /// Directory of the plot of the plan lap by lap (PNG and SVG) and of its Rerun
    /// recording plan.rrd (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Most outer iterations of the plan (each solves every lap once).
    #[arg(long, value_name = "N", default_value_t = 40, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_iter: u32,
    /// Number of workers (default: one per core).
    #[arg(long, value_name = "N")]
    pub workers: Option<usize>,
    #[command(flatten)]
    pub limit: LimitArg,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct FitArgs {
    /// CSV with columns a_lat_mps2, a_p_mps2, v_mps.
    #[arg(value_name = "GL.csv")]
    pub csv: PathBuf,
    #[command(flatten)]
    pub fit: FitSettings,
    /// Print only the envelope JSON {"c1","c2","c3","r_pos","r_neg"}.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct IngestArgs {
    /// The logged session (MCAP, or a logger file: MoTeC .ld, AiM / MoTeC / RaceCapture CSV).
    #[arg(value_name = "LAP.mcap")]
    pub input: PathBuf,
    #[command(flatten)]
    pub study: StudyArgs,
    /// Identify the car from the log (as `lapmcap identify` does) and use it instead of
    /// a vehicle file.
    #[arg(long, conflicts_with = "vehicle")]
    pub identify_vehicle: bool,
    /// The car's mass with --identify-vehicle [kg] (lap times do not depend on it).
    #[arg(long, value_name = "KG", requires = "identify_vehicle")]
    pub mass: Option<f64>,
    /// Lap number to study; default: the fastest complete lap.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub lap: Option<i64>,
    /// Directory for the outputs; default: beside the input.
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Write the distance-domain table to this .parquet or .csv file.
    #[arg(long, value_name = "OUT.parquet|OUT.csv")]
    pub export_table: Option<PathBuf>,
    /// Encoding of lapmcap's channels in <stem>.lapmcap.mcap.
    #[arg(long, default_value_t = OutputEncoding::Protobuf,
          value_parser = choice::<OutputEncoding>(&OutputEncoding::NAMES))]
    pub output_encoding: OutputEncoding,
    /// Stop after the envelope: do not solve Problems 1 and 3 (the outputs then hold the
    /// measured lap and the envelope only).
    #[arg(long)]
    pub no_solve: bool,
    /// Write the fit evidence tables (g-g per velocity class, limits against v) as CSV here.
    #[arg(long, value_name = "DIR")]
    pub export_evidence: Option<PathBuf>,
    /// Print the report as JSON on stdout (no progress display).
    #[arg(long)]
    pub json: bool,
    /// No progress display.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The MCAP file (or a logger file: MoTeC .ld, AiM / MoTeC / RaceCapture CSV).
    #[arg(value_name = "LAP.mcap")]
    pub input: PathBuf,
    #[command(flatten)]
    pub map: MapArg,
    #[command(flatten)]
    pub limit: LimitArg,
    /// Print JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Track: a .toml segment file or a closed x/y .csv (x_m, y_m).
    #[arg(long, value_name = "TRACK")]
    pub track: PathBuf,
    #[command(flatten)]
    pub vehicle: VehicleArg,
    /// The car's true g-g envelope (envelope JSON); default: a plausible F1 envelope.
    #[arg(long, value_name = "E.json")]
    pub envelope: Option<PathBuf>,
    /// Power at the road [W]; default: the vehicle's peak power times c_s.
    #[arg(long, value_name = "W")]
    pub power: Option<f64>,
    /// Number of flying laps.
    #[arg(long, default_value_t = SimOptions::default().laps)]
    pub laps: usize,
    /// Leave out the out-lap and the in-lap.
    #[arg(long)]
    pub no_out_in: bool,
    /// Sample rate [Hz].
    #[arg(long, default_value_t = SimOptions::default().rate_hz)]
    pub rate: f64,
    /// Noise-free sensors.
    #[arg(long)]
    pub no_noise: bool,
    /// Seed of the noise and lap-to-lap variation.
    #[arg(long, default_value_t = SimOptions::default().seed)]
    pub seed: u64,
    /// Lap-to-lap grip variation (fraction).
    #[arg(long, default_value_t = SimOptions::default().grip_spread)]
    pub grip_spread: f64,
    /// Driver mistake on every flying lap: brake METRES early into the corner at
    /// CORNER_S (distance from the line) [m]; repeatable.
    #[arg(long, value_name = "CORNER_S:METRES")]
    pub brake_early: Vec<lapmcap::sim::BrakeEarly>,
    /// Message layout.
    #[arg(long, default_value_t = Layout::Canonical,
          value_parser = choice::<Layout>(&Layout::NAMES))]
    pub layout: Layout,
    /// Output MCAP file.
    #[arg(long, short, value_name = "OUT.mcap")]
    pub output: PathBuf,
    /// Also write what the simulator knows to be true (lap times, envelope) as JSON.
    #[arg(long, value_name = "TRUTH.json")]
    pub truth: Option<PathBuf>,
    /// Print JSON on stdout.
    #[arg(long)]
    pub json: bool,
}
