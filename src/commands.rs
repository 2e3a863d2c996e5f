//! The estimation commands of the command-line tool (issue #5): `estimate` one recording,
//! `batch` a training camp, and the `demo` that simulates a camp, batches it and judges the
//! estimates against the truth.
//!
//! Everything here is a library function so the binary stays a thin clap layer and the
//! integration tests in `tests/estimate.rs` can run the built binary on simulated data.
//!
//! # What `estimate` writes, and from what
//! - `attitude.csv`: one row per input sample, the RTS smoothed Euler angles at θ̂ in degrees
//!   (roll and yaw wrapped to (−180°, 180°]; yaw relative to the hill axis, as the model's
//!   state is), and as 1σ the estimator's **achievable** σ `sqrt(diag(P^s_k + J_k Cov(θ̂) J_kᵀ))`:
//!   the smoother covariance plus the parameters' Cramér-Rao uncertainty carried through the
//!   smoother. The smoother covariance alone (`state_std`) ignores that θ̂ is itself uncertain and
//!   is overconfident wherever the attitude depends on the estimated biases (all of the flight).
//! - `params.json`: θ̂ under the names of [`PARAMETERS`], the initial attitude converted to
//!   degrees (value and σ), the others in the model's units; `rel_std` = σ/|θ̂|. For the
//!   initial attitude `rel_std` is not meaningful: roll and yaw start near 0 in the in-run
//!   track, so σ/|θ̂| is huge for any σ; read their `std` (degrees), as the report shows them.
//! - `report.svg`: the paper's Figure 2 panels (and Figure 1 when a truth file is present).
//!
//! # Session recordings
//! Without a phases file a recording may hold several jumps (the sensor left running through a
//! training session): the detector splits it (`split_jumps`), and each jump is estimated on its
//! own samples, on the recording's time axis, into `jump-01/`, `jump-02/`, … of the output
//! folder. The jumps are independent: one that fails is reported and the others are written. A
//! recording of one jump is written into the output folder itself, as with a phases file.
//!
//! Each file is written atomically, and only after every check passed, so a failing run never
//! leaves a half-written or partial set of outputs from that run.

mod batch;
mod demo;
mod estimate;
mod orientation;
mod plan;
pub mod score;

pub use batch::{BatchOptions, Shard, batch};
pub use demo::{DemoOptions, demo};
pub use estimate::{
    DetectedJump, EstimateOptions, Estimated, JumpOutcome, MODEL, Outcome,
    SINGULAR_PITCH_MARGIN_DEG, Sources, detect_jumps, estimate_recording, estimate_sources,
    parse_bound, parse_cost, parse_sensitivities, sources_with,
};

pub use orientation::{
    DEFAULT_MODEL, OrientationOptions, Oriented, estimate_orientation, estimate_orientation_of,
    model_by_name,
};
pub use plan::{EstimateArgs, Plan};

pub use crate::formats::output::PARAMETERS;
