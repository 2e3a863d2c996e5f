//! `telemark`: ski attitude and IMU sensor errors from raw recordings of ski jumps.

mod cli;

use std::fmt::Write as _;

use anyhow::{Result, bail};
use clap::Parser;
use telemark_models::{MODELS, Model, Variable};

use cli::{Cli, Command};

fn hills(key: Option<&str>) -> Result<String> {
    use telemark::formats::hill::{CATALOGUE, HILL_FIELDS, find_in_catalogue};
    if let Some(key) = key {
        let Some(hill) = find_in_catalogue(key) else {
            let known: Vec<&str> = CATALOGUE.iter().map(|h| h.key).collect();
            bail!("unknown hill `{key}`; built-in hills: {}", known.join(", "));
        };
        return Ok(hill.toml_template());
    }
    let mut s = String::new();
    for h in CATALOGUE {
        let _ = writeln!(s, "{}: {}", h.key, h.name);
        for (field, v) in HILL_FIELDS.iter().zip(&h.values) {
            let value = v.value.map_or("unknown".to_owned(), |x| x.to_string());
            let flag = if v.value.is_some() && !v.verified {
                " (unverified)"
            } else {
                ""
            };
            let _ = writeln!(s, "  {field:<18} {value:>10}{flag}  {}", v.source);
        }
        let usable = if h.hill().is_ok() {
            "usable as --hill"
        } else {
            "incomplete: pass a hill TOML (`telemark hills KEY > hill.toml`, then fill it in)"
        };
        let _ = writeln!(s, "  {usable}\n");
    }
    Ok(s)
}

fn variables(vs: &[Variable]) -> String {
    vs.iter()
        .map(|v| {
            let when = match v.observed {
                telemark_models::Observed::Always => String::new(),
                telemark_models::Observed::AtRest => " at rest".to_owned(),
                telemark_models::Observed::Disturbed => " disturbed in motion".to_owned(),
                telemark_models::Observed::Pseudo { value, every, std } => {
                    format!(" read as {value} ± {std} every {every} s")
                }
            };
            let sampled = match v.sampled {
                telemark_models::Sampled::Instant => "",
                telemark_models::Sampled::MeanBefore => " mean before its sample",
            };
            format!("{} [{}]{when}{sampled}", v.name, v.unit)
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn describe(m: &dyn Model) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}: {}", m.name(), m.doc());
    let _ = writeln!(s, "  states:     {}", variables(m.states()));
    let _ = writeln!(s, "  inputs:     {}", variables(m.inputs()));
    let _ = writeln!(s, "  outputs:    {}", variables(m.outputs()));
    let _ = writeln!(s, "  parameters:");
    for p in m.parameters() {
        let _ = writeln!(
            s,
            "    {:<14} [{:>5}]  initial {:>6}  bounds [{}, {}]",
            p.name, p.unit, p.initial, p.lower, p.upper
        );
    }
    let _ = writeln!(s, "  constants:");
    for c in m.constants() {
        let _ = writeln!(
            s,
            "    {:<14} [{:>5}]  default {}",
            c.name, c.unit, c.default
        );
    }
    let _ = writeln!(s, "  generated functions:  adds  muls  divs calls total");
    for f in m.functions() {
        let o = f.ops;
        let _ = writeln!(
            s,
            "    {:<18} {:>5} {:>5} {:>5} {:>5} {:>5}",
            f.name,
            o.adds,
            o.muls,
            o.divs,
            o.calls,
            o.total()
        );
    }
    s
}

/// `path` with `-NN` (`number`, 1-based) before its extensions: `p.phases.toml` →
/// `p-02.phases.toml`, so that the numbered files of a session keep the phases-file suffix.
fn numbered(path: &std::path::Path, number: usize) -> std::path::PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // The first dot that does not start the name (a hidden file's).
    let cut = name
        .char_indices()
        .skip(1)
        .find(|&(_, c)| c == '.')
        .map_or(name.len(), |(i, _)| i);
    path.with_file_name(format!("{}-{number:02}{}", &name[..cut], &name[cut..]))
}

/// Prints what `estimate` wrote for one jump of `recording` (`jump`: which of a session), its
/// warnings on stderr.
fn report_estimate(
    recording: &std::path::Path,
    jump: Option<&str>,
    e: &telemark::commands::Estimated,
    out: &std::path::Path,
) {
    use telemark::formats::output::Status;
    let of_jump = jump.map_or_else(String::new, |j| format!("{j}: "));
    for w in &e.warnings {
        eprintln!("warning: {of_jump}{w}");
    }
    let what = match jump {
        None => recording.display().to_string(),
        Some(j) => format!("{}: {j}", recording.display()),
    };
    println!(
        "{what}: {} after {} iterations (cost {:.3}); wrote attitude.csv, params.json, report.svg to {}",
        e.status.as_str(),
        e.params.iterations,
        e.params.cost,
        out.display()
    );
    if e.status == Status::NotConverged {
        eprintln!(
            "warning: {of_jump}not converged: params.json has `converged: false` and the best iterate"
        );
    }
}

fn report_orientation(
    recording: &std::path::Path,
    o: &telemark::commands::Oriented,
    out: &std::path::Path,
) {
    for w in &o.warnings {
        eprintln!("warning: {w}");
    }
    let rest: Vec<String> = o
        .rest
        .iter()
        .map(|(a, b)| format!("{a:.1}-{b:.1} s"))
        .collect();
    println!(
        "{}: {} after {} iterations (rest {}); wrote attitude.csv, orientation_std.csv, \
         params.json, report.svg to {}",
        recording.display(),
        o.status.as_str(),
        o.params.iterations,
        if rest.is_empty() {
            "none".to_owned()
        } else {
            rest.join(", ")
        },
        out.display()
    );
}

/// `simulate`'s clock options, checked.
fn clock_skew(
    offset_s: Option<f64>,
    drift_ppm: Option<f64>,
) -> Result<Option<telemark::synthetic::ClockSkew>> {
    let Some(max_offset_s) = offset_s else {
        return Ok(None);
    };
    let max_drift_ppm = drift_ppm.unwrap_or(0.0);
    if !(max_offset_s.is_finite() && max_offset_s >= 0.0) {
        bail!("--clock-offset-s: {max_offset_s} is not a time in seconds (finite, not negative)");
    }
    if !(max_drift_ppm.is_finite() && (0.0..1e5).contains(&max_drift_ppm)) {
        bail!("--clock-drift-ppm: {max_drift_ppm} is not a drift in ppm (0 to 100 000)");
    }
    Ok(Some(telemark::synthetic::ClockSkew {
        max_offset_s,
        max_drift_ppm,
    }))
}

/// Errors are printed as one line with their causes, never as a backtrace.
fn main() -> std::process::ExitCode {
    // Rust ignores SIGPIPE, so a closed stdout makes `println!` panic; the default action ends
    // the process silently, as `head` expects of the tools it reads.
    #[cfg(unix)]
    // SAFETY: restoring a signal's default disposition at start-up, before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Models { name } => {
            let chosen: Vec<&dyn Model> = MODELS
                .iter()
                .copied()
                .filter(|m| name.as_deref().is_none_or(|n| m.name() == n))
                .collect();
            if chosen.is_empty() {
                let known: Vec<&str> = MODELS.iter().map(|m| m.name()).collect();
                bail!(
                    "unknown model `{}`; compiled models: {}",
                    name.unwrap_or_default(),
                    known.join(", ")
                );
            }
            let text: Vec<String> = chosen.into_iter().map(describe).collect();
            print!("{}", text.join("\n"));
        }
        Command::Simulate {
            out,
            athletes,
            jumps,
            session_jumps,
            seed,
            date,
            hill,
            transition_shape,
            gyro_noise,
            mag_noise,
            clock_offset_s,
            clock_drift_ppm,
            model,
        } => {
            use telemark::formats::noise::parse_per_class;
            use telemark::formats::{field::parse_date, hill::resolve_hill};
            use telemark::synthetic::{CampSpec, synthetic_hill, write_camp};
            use telemark_estimator::phases::NoiseClass;
            use telemark_estimator::sim::TransitionShape;
            let Some(transition) = TransitionShape::from_name(&transition_shape) else {
                bail!("unknown transition shape `{transition_shape}`");
            };
            let hill = match hill {
                Some(h) => resolve_hill(&h)?,
                None => synthetic_hill(),
            };
            let spec = CampSpec {
                athletes,
                jumps,
                session_jumps,
                seed,
                date: parse_date(&date)?,
                hill,
                transition,
                gyro_noise: gyro_noise
                    .map(|g| {
                        parse_per_class(&g, 1.0, 0.05)
                            .map(|p| NoiseClass::JUMP.map(|c| p.of(c)))
                            .map_err(|e| anyhow::anyhow!("--gyro-noise: {e}"))
                    })
                    .transpose()?,
                mag_noise: match mag_noise {
                    Some(m) if !(m.is_finite() && m >= 0.0) => {
                        bail!("--mag-noise: {m} is not a σ (finite, not negative)")
                    }
                    m => m,
                },
                clocks: clock_skew(clock_offset_s, clock_drift_ppm)?,
                model: model
                    .map(|m| telemark::commands::model_by_name(&m).map(|_| m))
                    .transpose()?,
            };
            let written = write_camp(&out, &spec)?;
            match session_jumps {
                None => println!(
                    "wrote {} recordings, their phases and truth, and camp.toml to {}",
                    written.len(),
                    out.display()
                ),
                Some(n) => println!(
                    "wrote {} session recordings of {n} jumps each, their truth, and camp.toml to {}",
                    written.len(),
                    out.display()
                ),
            }
        }
        Command::Phases {
            recording,
            hill,
            out,
            columns,
        } => {
            use telemark::commands::detect_jumps;
            use telemark::formats::{hill::resolve_hill, phases::write_phases, recording};
            let units = recording::Units {
                gyro: columns.gyro_unit.parse()?,
                acc: columns.acc_unit.parse()?,
                mag: columns.mag_unit.parse()?,
                axes: columns.axes.parse()?,
            };
            let hill = resolve_hill(&hill)?;
            let rec = recording::load_recording(&recording, units)?;
            let jumps = detect_jumps(&rec, &hill, &units.axes)?;
            let several = jumps.len() > 1;
            for (i, jump) in jumps.iter().enumerate() {
                let which = if several {
                    format!("jump {} of {}: ", i + 1, jumps.len())
                } else {
                    String::new()
                };
                for note in &jump.notes {
                    eprintln!("{}: {which}{note}", recording.display());
                }
                match &out {
                    Some(path) => {
                        let path = if several {
                            numbered(path, i + 1)
                        } else {
                            path.clone()
                        };
                        write_phases(&path, &jump.phases)?;
                        eprintln!("wrote {}", path.display());
                    }
                    None => {
                        if several {
                            println!(
                                "# jump {} of {}: samples {}-{} ({:.2}-{:.2} s)",
                                i + 1,
                                jumps.len(),
                                jump.samples.start,
                                jump.samples.end - 1,
                                rec.time[jump.samples.start],
                                rec.time[jump.samples.end - 1]
                            );
                        }
                        print!("{}", toml::to_string(&jump.phases)?);
                    }
                }
            }
        }
        Command::Hills { key } => print!("{}", hills(key.as_deref())?),
        Command::Score {
            recording,
            out,
            truth_frame,
        } => {
            use telemark::commands::score::{described, score};
            let s = score(&recording, &out, truth_frame.parse()?)?;
            println!(
                "{}: over {} movement samples, RMS error {}",
                recording.display(),
                s.samples,
                described(&s.total, &s.heading, &s.inclination)
            );
            if let (Some(o), Some(t), Some(h)) = (
                s.rest_heading_offset_deg,
                s.total_without_offset_deg,
                s.heading_without_offset_deg,
            ) {
                println!(
                    "  at rest the heading differs from the truth's north by {o:.2}°; with that \
                     constant turned out, total {t:.2}°, heading {h:.2}° (a diagnostic, not the \
                     benchmark's figure)"
                );
            }
            if let Some(a) = &s.best_alignment {
                println!("{}", a.sentence());
            }
            telemark::formats::output::write_atomic(&out.join("score.json"), |w| {
                serde_json::to_writer_pretty(&mut *w, &s).map_err(std::io::Error::other)?;
                writeln!(w)
            })?;
        }
        Command::Estimate {
            recording,
            hill,
            model,
            phases,
            date,
            out,
            mag_ref_ut,
            cost,
            sensitivities,
            bounds,
            columns,
            max_iterations,
            noise,
            max_gap,
            correlated_errors,
        } => {
            use telemark::commands::{EstimateArgs, Outcome, Plan, estimate_recording};
            let args = EstimateArgs {
                hill,
                model,
                phases: phases.is_some(),
                date,
                mag_ref_ut,
                cost,
                sensitivities,
                bounds,
                gyro_unit: columns.gyro_unit,
                acc_unit: columns.acc_unit,
                mag_unit: columns.mag_unit,
                axes: columns.axes,
                max_iterations,
                noise: noise.options(),
                max_gap,
                correlated_errors,
            };
            let opts = match args.plan(telemark::formats::noise::Spelling::CommandLine)? {
                Plan::Jump(opts) => opts,
                Plan::Orientation(opts) => {
                    let o = telemark::commands::estimate_orientation(&recording, &opts, &out)?;
                    report_orientation(&recording, &o, &out);
                    return Ok(());
                }
            };
            match estimate_recording(&recording, phases.as_deref(), &opts, &out)? {
                Outcome::Single(e) => report_estimate(&recording, None, &e, &out),
                Outcome::Session(jumps) => {
                    println!(
                        "{}: {} jumps (take-offs at {})",
                        recording.display(),
                        jumps.len(),
                        jumps
                            .iter()
                            .map(|j| format!("{:.2} s", j.takeoff))
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                    let mut failed = Vec::new();
                    for j in &jumps {
                        let label = j.label();
                        match &j.result {
                            Ok(e) => report_estimate(&recording, Some(&label), e, &j.out_dir),
                            Err(err) => {
                                println!(
                                    "{}: {label}: failed; nothing written to {}",
                                    recording.display(),
                                    j.out_dir.display()
                                );
                                failed.push(format!("{}: {err:#}", j.label()));
                            }
                        }
                    }
                    if !failed.is_empty() {
                        bail!(
                            "{} of {} jumps failed: {}",
                            failed.len(),
                            jumps.len(),
                            failed.join("; ")
                        );
                    }
                }
            }
        }
        Command::Batch {
            manifest,
            out,
            jobs,
            shard,
            max_iterations,
            model,
            resume,
            report,
            correlated_errors,
        } => {
            use telemark::commands::{BatchOptions, batch};
            use telemark::formats::output::Status;
            let opts = BatchOptions {
                jobs,
                shard: shard.as_deref().map(str::parse).transpose()?,
                max_iterations,
                model,
                resume,
                report,
                correlated_errors,
            };
            let o = batch(&manifest, &out, &opts)?;
            if resume {
                println!(
                    "resumed: {} of {} recordings skipped (outputs complete and current), {} estimated",
                    o.skipped,
                    o.recordings,
                    o.recordings - o.skipped
                );
            }
            // Session recordings give one estimate per jump.
            let (what, noun) = if o.rows.len() == o.recordings {
                (format!("{} recordings", o.recordings), "recordings")
            } else {
                (
                    format!(
                        "{} estimates from {} recordings",
                        o.rows.len(),
                        o.recordings
                    ),
                    "estimates",
                )
            };
            println!(
                "{what}: {} ok, {} not converged, {} failed; summary in {}",
                o.count(Status::Ok),
                o.count(Status::NotConverged),
                o.failed(),
                o.summary_path.display()
            );
            if let Some(a) = &o.analysis {
                println!("{}", a.jumps.sentence());
                if let Some(page) = &a.report {
                    println!("camp report in {}", page.display());
                }
            }
            if o.failed() > 0 {
                bail!(
                    "{} of {} {noun} failed (see {})",
                    o.failed(),
                    o.rows.len(),
                    o.summary_path.display()
                );
            }
        }
        Command::Report { out } => {
            let page = telemark::html::write_report(&out)?;
            println!("camp report in {}", page.display());
        }
        Command::Demo { out, jobs } => {
            telemark::commands::demo(&telemark::commands::DemoOptions { out, jobs })?;
        }
    }
    Ok(())
}
