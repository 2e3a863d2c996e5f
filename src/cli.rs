//! The command line of the `telemark` binary: its subcommands and their options as clap
//! declares them, whose doc comments are the `--help` text. A module of main.rs, not of the
//! library; apart from the code that runs the commands, which only matches on them.

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(version, about)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
#[allow(
    clippy::large_enum_variant,
    reason = "parsed once per process; boxing would only obscure the argument definitions"
)]
pub(crate) enum Command {
    /// List the compiled models: their states, inputs, parameters (units, bounds, initial
    /// guesses), constants, outputs, and the operation counts of every generated function.
    Models {
        /// Show only this model.
        name: Option<String>,
    },
    /// Write a synthetic camp with known truth: hill, manifest, recordings (both skis of every
    /// jump), phases and truth files.
    Simulate {
        /// Output folder.
        #[arg(long)]
        out: std::path::PathBuf,
        #[arg(long, default_value_t = 2)]
        athletes: u32,
        /// Jumps per athlete.
        #[arg(long, default_value_t = 2)]
        jumps: u32,
        /// Instead of one recording per jump, one session recording per athlete and ski holding
        /// N jumps (the sensor left running, with walking between the jumps), without phases
        /// files: `estimate` and `batch` detect the jumps and split the recordings.
        #[arg(long, value_name = "N", conflicts_with = "jumps", value_parser = clap::value_parser!(u32).range(1..))]
        session_jumps: Option<u32>,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Date of the camp (YYYY-MM-DD), for the World Magnetic Model.
        #[arg(long, default_value = "2026-01-15")]
        date: String,
        /// A hill TOML or catalogue key instead of the synthetic hill.
        #[arg(long)]
        hill: Option<String>,
        /// Shape of the in-run transition curve: minimum-jerk (a quintic pitch blend in time),
        /// circular-arc, clothoid or cubic (track curves run at the skier's speed).
        #[arg(
            long,
            default_value = "minimum-jerk",
            value_parser = clap::builder::PossibleValuesParser::new(
                telemark_estimator::sim::TransitionShape::ALL.map(|s| s.name())
            )
        )]
        transition_shape: String,
        /// Gyro white noise σ, rad/s: one value or per noise class (still, track, flight,
        /// ground), e.g. `still=0.002,track=0.06,flight=0.006,ground=0.09`. Default 0.05.
        #[arg(long, value_name = "SIGMA")]
        gyro_noise: Option<String>,
        /// Magnetometer white noise σ, µT. Default 1.
        #[arg(long, value_name = "SIGMA")]
        mag_noise: Option<f64>,
        /// Give the two skis of a jump separate clocks: the right ski's recording starts up to
        /// this many seconds before or after the left's (drawn per jump; clocks.truth.csv).
        #[arg(long, value_name = "S", conflicts_with = "session_jumps")]
        clock_offset_s: Option<f64>,
        /// With --clock-offset-s: the right ski's clock runs up to this many ppm fast or slow.
        #[arg(long, value_name = "PPM", requires = "clock_offset_s")]
        clock_drift_ppm: Option<f64>,
        /// The model the camp is for (`telemark models`): the sensors also get the further
        /// errors it estimates (accelerometer biases, gyro scale factors), the truth files list
        /// them, and camp.toml names the model in its [defaults].
        #[arg(long)]
        model: Option<String>,
    },
    /// Estimate the attitude and the sensor errors of one recording (one ski of one jump):
    /// writes OUT/attitude.csv, OUT/params.json and OUT/report.svg. Without --phases, a
    /// recording of several jumps is split and each jump written to OUT/jump-01/, OUT/jump-02/, …
    /// Without --hill, the recording is of any 9-axis IMU: its orientation relative to
    /// north-east-down (magnetic north) is estimated with the model imu_9d.
    Estimate {
        /// Recording CSV (time_s, gyro_*, acc_*, mag_* columns).
        recording: std::path::PathBuf,
        /// A catalogue key (`telemark hills`) or a hill TOML; without it, no jump.
        #[arg(long)]
        hill: Option<String>,
        /// The model (`telemark models`): default ski_euler with --hill, imu_9d without.
        #[arg(long)]
        model: Option<String>,
        /// Phases TOML (in-run boundaries and static windows); without it the phases are
        /// detected from the recording (`telemark phases` shows what would be detected).
        #[arg(long)]
        phases: Option<std::path::PathBuf>,
        /// Date of the jump (YYYY-MM-DD), for the World Magnetic Model (with --hill).
        #[arg(long)]
        date: Option<String>,
        /// Output folder.
        #[arg(long)]
        out: std::path::PathBuf,
        /// Reference field N,E,D in µT instead of the World Magnetic Model.
        #[arg(long, value_name = "N,E,D", allow_hyphen_values = true)]
        mag_ref_ut: Option<String>,
        /// Cost: pem (exact likelihood, default), fem (filter error method), paper (Eqs. 10-11).
        #[arg(long, default_value = "pem", value_parser = ["paper", "fem", "pem"])]
        cost: String,
        /// Output sensitivities: analytic (exact, default), fd-forward or fd-central.
        #[arg(long, default_value = "analytic", value_parser = ["analytic", "fd-forward", "fd-central"])]
        sensitivities: String,
        /// Bound override NAME=LO:HI in params.json names and units (deg for roll0, pitch0,
        /// yaw0); repeat or separate by commas; LO = HI fixes the parameter.
        #[arg(
            long,
            value_name = "NAME=LO:HI",
            value_delimiter = ',',
            allow_hyphen_values = true
        )]
        bounds: Vec<String>,
        #[command(flatten)]
        columns: ColumnArgs,
        /// Levenberg-Marquardt iteration limit (default 50); a run that hits it is reported
        /// as not converged, with its best iterate.
        #[arg(long)]
        max_iterations: Option<usize>,
        #[command(flatten)]
        noise: NoiseArgs,
        /// The longest gap (lost samples) that is bridged, in seconds of missing time, at most
        /// 2; a longer one is an error.
        #[arg(long, value_name = "SECONDS", default_value_t = telemark::formats::recording::DEFAULT_MAX_GAP_S)]
        max_gap: f64,
        /// Correct the σ for correlated measurement errors (a real recording's vibration and
        /// disturbances are not white): from the autocorrelation of each sensor's innovations;
        /// params.json lists it under error_correlation. Always done without --hill
        #[arg(long)]
        correlated_errors: bool,
    },
    /// Estimate every recording of a camp manifest in parallel into OUT/<id>/, and write
    /// OUT/summary.csv (OUT/summary-K-of-N.csv with --shard). Exit status 1 if any failed.
    Batch {
        /// Camp manifest TOML.
        manifest: std::path::PathBuf,
        /// Output folder.
        #[arg(long)]
        out: std::path::PathBuf,
        /// Parallel estimates (default: the available cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Only the recordings at 1-based manifest positions K, K+N, K+2N, … (for array jobs:
        /// `--shard $SLURM_ARRAY_TASK_ID/N` with `--array=1-N`).
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Levenberg-Marquardt iteration limit of every estimate (default 50).
        #[arg(long)]
        max_iterations: Option<usize>,
        /// The model of every estimate (`telemark models`), instead of the manifest's
        /// `[defaults] model` (default ski_euler).
        #[arg(long)]
        model: Option<String>,
        /// Continue an interrupted batch: skip the recordings whose outputs in OUT are complete
        /// and were made from the same inputs and settings (recorded in their params.json), and
        /// estimate the others; the summary lists all of them.
        #[arg(long)]
        resume: bool,
        /// Also write the camp report OUT/report.html (as `telemark report OUT`).
        #[arg(long)]
        report: bool,
        /// Correct every estimate's σ for correlated measurement errors (as `estimate
        /// --correlated-errors`, or `correlated_errors = true` in the manifest's [defaults])
        #[arg(long)]
        correlated_errors: bool,
    },
    /// Write the camp report OUT/report.html from a batch's outputs in OUT: one self-contained
    /// page (no network, no external files) with the camp at a glance, the V-angle curves per
    /// athlete, every jump's figures and the failures with their reasons.
    Report {
        /// The batch's output folder.
        out: std::path::PathBuf,
    },
    /// Simulate a small camp (2 athletes × 2 jumps × both skis), batch it, and print the
    /// estimated vs true parameters and attitude errors.
    Demo {
        /// Folder for the camp and the results (default: a new folder in the temp dir).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Parallel estimates (default: the available cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Detect the phases of a recording (in-run, transition, table, take-off, static windows)
    /// and print them as a phases TOML, for review and editing. A recording of several jumps
    /// gives one phases TOML per jump.
    Phases {
        /// Recording CSV.
        recording: std::path::PathBuf,
        /// A catalogue key or a hill TOML (for γ and α).
        #[arg(long)]
        hill: String,
        /// Write the phases TOML here instead of printing it; for a recording of several jumps,
        /// one file per jump, numbered before the extensions (p.phases.toml → p-01.phases.toml, …).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        #[command(flatten)]
        columns: ColumnArgs,
    },
    /// Score an orientation estimate (OUT of `estimate` without --hill) against the truth
    /// columns of its recording (truth_qw..truth_qz, movement) with the BROAD benchmark's
    /// metric; prints it and writes OUT/score.json.
    Score {
        /// The recording CSV (or .csv.gz) with the truth columns.
        recording: std::path::PathBuf,
        /// The estimate's output folder.
        out: std::path::PathBuf,
        /// Frame of the truth quaternions: enu (BROAD's) or ned.
        #[arg(long, default_value = "enu", value_parser = ["enu", "ned"])]
        truth_frame: String,
    },
    /// List the built-in hills with each value's source; with a key, print that hill as a
    /// hill TOML to complete from its certificate.
    Hills {
        /// A catalogue key.
        key: Option<String>,
    },
}

/// How a recording's sensor columns are read (`phases` and `estimate`): their units and the
/// body's axes.
#[derive(clap::Args)]
pub(crate) struct ColumnArgs {
    /// Unit of the gyro columns: rad/s or deg/s.
    #[arg(long, default_value = "rad/s")]
    pub(crate) gyro_unit: String,
    /// Unit of the accelerometer columns: m/s^2, g or mg.
    #[arg(long, default_value = "m/s^2")]
    pub(crate) acc_unit: String,
    /// Unit of the magnetometer columns: uT, nT, mG or gauss.
    #[arg(long, default_value = "uT")]
    pub(crate) mag_unit: String,
    /// The body's x, y, z as the file's axes, for all three sensors: `-y,x,z` for a sensor
    /// turned by 90° about z (a ski's body: x to the tip, y right, z down through the sole).
    #[arg(long, default_value = "x,y,z", allow_hyphen_values = true)]
    pub(crate) axes: String,
}

/// The noise options of `estimate`.
#[derive(clap::Args)]
pub(crate) struct NoiseArgs {
    /// Noise of the smoother: estimate (from the recording, by maximum likelihood, with the
    /// other parameters; the default), fixed (the values below) or paper (0.05 rad/s, 1 µT, 1°).
    #[arg(long, value_parser = ["estimate", "fixed", "paper"])]
    noise: Option<String>,
    /// With --noise fixed: gyro white noise σ, rad/s; one value or per class
    /// (still, track, flight, ground), e.g. `track=0.05,flight=0.01`. Default 0.05.
    #[arg(long, value_name = "SIGMA")]
    gyro_noise: Option<String>,
    /// With --noise fixed: magnetometer noise σ, µT, as --gyro-noise. Default 1.
    #[arg(long, value_name = "SIGMA")]
    mag_noise: Option<String>,
    /// With --noise fixed: σ of the pseudo attitude, degrees, as --gyro-noise. Default 1.
    #[arg(long, value_name = "DEG")]
    pseudo_noise_deg: Option<String>,
}

impl NoiseArgs {
    pub(crate) fn options(self) -> telemark::formats::noise::NoiseOptions {
        telemark::formats::noise::NoiseOptions {
            mode: self.noise,
            gyro: self.gyro_noise,
            mag: self.mag_noise,
            pseudo_deg: self.pseudo_noise_deg,
        }
    }
}
