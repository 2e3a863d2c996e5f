//! Every reader of user files fed with mutated files, the mistakes a real user makes: truncated
//! files, deleted, duplicated and swapped lines and columns, random and non-UTF-8 bytes, huge
//! numbers and NaN/inf spellings, empty fields, a byte-order mark, CRLF or CR line ends, wrong
//! separators, very long lines, misspelt headers and keys, wrong TOML types.
//!
//! The oracle, for every case: no panic; an accepted file satisfies the reader's contract (a
//! recording has ≥ 50 finite samples at strictly increasing times, …); a refused one gets one
//! short line that starts with the file, a line inside the file and then a column — for CSV
//! the column's name (or the field's number), for TOML and JSON the character column, or the
//! field a TOML value error is about — and prints no number of more than 17 digits outside its
//! quotes (`` ` `` or `"`). Where the mistake's position is known (one field or value replaced by junk), the
//! message names exactly that line and column.
//!
//! The cases are drawn from fixed seeds. `cargo test --release --test fuzz_readers` runs
//! 160 000 of them in a few seconds; a longer run, with the case count per reader and the seed
//! from the environment, is `TELEMARK_FUZZ_CASES=1000000 TELEMARK_FUZZ_SEED=7 cargo test
//! --release --test fuzz_readers -- --ignored`. A failing case is written to the temporary
//! folder and named in the failure.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use rand::rngs::StdRng;
use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use telemark::formats::output::parse_params;

#[path = "fuzz_readers/mutations.rs"]
mod mutations;
use mutations::{JUNK_NUMBERS, mutate_once};
use telemark::formats::{camp, hill, phases, recording, truth};

/// What kind of text a reader takes: which mutations are meaningful for it.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Syntax {
    Csv,
    Toml,
    Json,
}

/// One reader under test: its input's syntax, a valid example, and a check of what it returns.
struct Reader {
    name: &'static str,
    syntax: Syntax,
    /// The display path messages must name.
    path: PathBuf,
    valid: Vec<u8>,
    read: Box<ReadFn>,
}

/// A reader on an input at a display path.
type ReadFn = dyn Fn(&Path, &[u8]) -> Verdict;

/// What a reader made of an input.
#[derive(Debug, PartialEq)]
enum Verdict {
    /// Accepted, and the result keeps the reader's contract.
    Accepted,
    /// Refused with this message.
    Refused(String),
    /// Accepted, but the result breaks the contract as said.
    Broken(String),
}

// ---------------------------------------------------------------- valid examples

fn recording_csv(n: usize) -> String {
    let mut s = recording::COLUMNS.join(",") + "\n";
    for i in 0..n {
        let t = i as f64 * 0.01;
        let w = 0.3 * (t * 3.0).sin();
        s += &format!(
            "{t:.2},{w:.5},{:.5},{:.5},0.12,-0.2,-9.81,{:.3},{:.3},43.1\n",
            0.2 * w + 0.01,
            -0.3 * w,
            20.5 + w,
            1.0 - w
        );
    }
    s
}

const HILL: &str = "# Test hill\nname = \"Test hill\"\nlatitude_deg = 47.9\nlongitude_deg = 8.11\n\
    altitude_m = 900\nazimuth_deg = 30.0   # hill axis\ninrun_angle_deg = 35.0\n\
    takeoff_angle_deg = 10.5\n";

const PHASES: &str = "inrun_start = 2.0\ntransition_start = 4.5\ntable_start = 5.5\n\
    takeoff = 6.0\nstatic = [\n  [0.0, 1.5],\n  [8.0, 9.5],\n]\n";

const CAMP: &str = "hill = \"hill.toml\"\ndate = 2025-08-15\n\n[defaults]\ngyro_unit = \"deg/s\"\n\
    mag_unit = \"uT\"\ncost = \"pem\"\nsensitivities = \"analytic\"\n\n[[recording]]\n\
    id = \"a1-j1-left\"\nfile = \"a1/j1_left.csv\"\nphases = \"a1/j1.phases.toml\"\n\
    athlete = \"A1\"\njump = 1\nski = \"left\"\n\n[[recording]]\nid = \"a1-j1-right\"\n\
    file = \"a1/j1_right.csv\"\n";

fn truth_csv(n: usize) -> String {
    let mut s = truth::TRUTH_COLUMNS.join(",") + "\n";
    for i in 0..n {
        s += &format!(
            "{},{:.4},-35.0,{:.3}\n",
            i as f64 * 0.01,
            0.1 * i as f64,
            0.5
        );
    }
    s
}

fn truth_json() -> String {
    let parameters: Vec<String> = telemark::formats::output::PARAMETERS
        .iter()
        .enumerate()
        .map(|(i, (n, u))| {
            format!(
                "    {{\n      \"name\": \"{n}\",\n      \"unit\": \"{u}\",\n      \"value\": {}\n    }}",
                0.1 * i as f64
            )
        })
        .collect();
    format!(
        "{{\n  \"parameters\": [\n{}\n  ]\n}}\n",
        parameters.join(",\n")
    )
}

// ---------------------------------------------------------------- the readers and their contracts

fn outcome<T>(
    r: Result<T, telemark::formats::FormatError>,
    valid: impl FnOnce(&T) -> Result<(), String>,
) -> Verdict {
    match r {
        Ok(v) => valid(&v).map_or_else(Verdict::Broken, |()| Verdict::Accepted),
        Err(e) => Verdict::Refused(e.to_string()),
    }
}

/// The readers, their display paths inside `dir` (where the camp's hill file is).
fn readers(dir: &Path) -> Vec<Reader> {
    std::fs::write(dir.join("hill.toml"), HILL).expect("hill file");
    let rec = |path: &Path, bytes: &[u8], units| {
        outcome(
            recording::parse_recording(path, bytes, units),
            |r: &recording::Recording| {
                let n = r.time.len();
                if n < recording::MIN_SAMPLES {
                    return Err(format!("{n} samples"));
                }
                if r.gyro.len() != n || r.acc.len() != n || r.mag.len() != n {
                    return Err("channels of different lengths".into());
                }
                if !r.time.windows(2).all(|w| w[1] > w[0]) {
                    return Err("time not strictly increasing".into());
                }
                let all = r
                    .time
                    .iter()
                    .chain(r.gyro.iter().chain(&r.acc).chain(&r.mag).flatten());
                if !all.clone().all(|v| v.is_finite()) {
                    return Err("a value is not finite".into());
                }
                Ok(())
            },
        )
    };
    let units_deg = recording::Units {
        gyro: recording::GyroUnit::DegPerS,
        acc: recording::AccUnit::G,
        mag: recording::MagUnit::Gauss,
        axes: "-y,x,z".parse().expect("axes"),
    };
    vec![
        Reader {
            name: "recording",
            syntax: Syntax::Csv,
            path: dir.join("rec.csv"),
            valid: recording_csv(80).into_bytes(),
            read: Box::new(move |p, b| rec(p, b, recording::Units::default())),
        },
        Reader {
            name: "recording-units",
            syntax: Syntax::Csv,
            path: dir.join("rec-deg.csv"),
            valid: recording_csv(60).into_bytes(),
            read: Box::new(move |p, b| rec(p, b, units_deg)),
        },
        Reader {
            name: "hill",
            syntax: Syntax::Toml,
            path: dir.join("hill-fuzz.toml"),
            valid: HILL.into(),
            read: Box::new(|p, b| {
                outcome(hill::parse_hill(p, b), |h: &hill::Hill| {
                    let v = [h.latitude_deg, h.longitude_deg, h.altitude_m, h.azimuth_deg];
                    if !v.iter().all(|x| x.is_finite()) || h.takeoff_angle_deg >= h.inrun_angle_deg
                    {
                        return Err(format!("{h:?}"));
                    }
                    Ok(())
                })
            }),
        },
        Reader {
            name: "phases",
            syntax: Syntax::Toml,
            path: dir.join("a.phases.toml"),
            valid: PHASES.into(),
            read: Box::new(|p, b| {
                outcome(phases::parse_phases(p, b), |ph: &phases::Phases| {
                    ph.check_order().map_err(|e| e.to_string())
                })
            }),
        },
        Reader {
            name: "camp",
            syntax: Syntax::Toml,
            path: dir.join("camp.toml"),
            valid: CAMP.into(),
            read: Box::new(|p, b| {
                outcome(camp::parse_camp(p, b), |c: &camp::Camp| {
                    let mut ids: Vec<&str> = c.recordings.iter().map(|r| r.id.as_str()).collect();
                    ids.sort_unstable();
                    ids.dedup();
                    if ids.is_empty() || ids.len() != c.recordings.len() {
                        return Err("no or duplicate ids".into());
                    }
                    Ok(())
                })
            }),
        },
        Reader {
            name: "truth-csv",
            syntax: Syntax::Csv,
            path: dir.join("a.truth.csv"),
            valid: truth_csv(40).into_bytes(),
            read: Box::new(|p, b| {
                outcome(
                    truth::parse_truth_attitude(p, b),
                    |rows: &Vec<(f64, [f64; 3])>| {
                        if rows
                            .iter()
                            .all(|(t, a)| t.is_finite() && a.iter().all(|x| x.is_finite()))
                        {
                            Ok(())
                        } else {
                            Err("a value is not finite".into())
                        }
                    },
                )
            }),
        },
        Reader {
            name: "truth-json",
            syntax: Syntax::Json,
            path: dir.join("a.truth.json"),
            valid: truth_json().into_bytes(),
            read: Box::new(|p, b| outcome(truth::parse_true_parameters(p, b), |_| Ok(()))),
        },
        Reader {
            name: "params-json",
            syntax: Syntax::Json,
            path: dir.join("params.json"),
            valid: params_json(dir),
            read: Box::new(|p, b| outcome(parse_params(p, b), |_| Ok(()))),
        },
    ]
}

/// A `params.json` as `estimate` writes it.
fn params_json(dir: &Path) -> Vec<u8> {
    use telemark::formats::output::{PARAMETERS, Parameter, Params, write_params};
    use telemark::formats::provenance::{InputFile, JumpOf, OutputFile, Provenance, sha256_hex};
    let params = Params {
        parameters: PARAMETERS
            .iter()
            .enumerate()
            .map(|(i, (n, u))| Parameter {
                name: n.to_string(),
                unit: u.to_string(),
                value: 0.25 * i as f64 - 1.0,
                std: Some(0.01),
                rel_std: (i > 2).then_some(0.02),
            })
            .collect(),
        converged: true,
        iterations: 6,
        cost: -1234.5,
        cost_mode: "pem".into(),
        sensitivities: "analytic".into(),
        noise_mode: "estimate".into(),
        bridged: Vec::new(),
        magnetic_disturbances: Vec::new(),
        starts: Vec::new(),
        consistency: Default::default(),
        noise_used: vec![Parameter {
            name: "mag_x_noise".into(),
            unit: "uT".into(),
            value: 0.9,
            std: Some(0.01),
            rel_std: Some(0.011),
        }],
        log: vec!["iteration 1: accepted".into()],
        provenance: Some(Provenance {
            jump: JumpOf {
                number: 2,
                count: 3,
                takeoff_s: 81.61500000000001,
            },
            outputs: vec![OutputFile {
                name: "attitude.csv".into(),
                sha256: sha256_hex(b"attitude"),
            }],
            ..Provenance::new(
                vec![InputFile::new("recording", &dir.join("a.csv"), b"1,2\n")],
                serde_json::json!({ "cost": "pem", "bounds": ["roll0=-5:5"], "hill": { "name": "h" } }),
            )
        }),
        error_correlation: None,
    };
    let path = dir.join("params-valid.json");
    write_params(&path, &params).expect("params.json");
    std::fs::read(&path).expect("read back")
}

// ---------------------------------------------------------------- the oracle

/// What is wrong with an error message for input `input` at display path `path`, if anything.
fn check_message(
    msg: &str,
    path: &Path,
    input: &[u8],
    syntax: Syntax,
    dir: &Path,
) -> Result<(), String> {
    if msg.contains(['\n', '\r']) {
        return Err("more than one line".into());
    }
    if msg.chars().count() > 1_000 {
        return Err(format!("{} characters", msg.chars().count()));
    }
    // Outside the quoted user text, no number is printed with more than 17 digits.
    let unquoted: String = msg.split('`').step_by(2).collect();
    let unquoted: String = unquoted.split('"').step_by(2).collect();
    let longest_digits = unquoted
        .split(|c: char| !c.is_ascii_digit())
        .map(str::len)
        .max()
        .unwrap_or(0);
    if longest_digits > 17 {
        return Err(format!("a number of {longest_digits} digits"));
    }
    let display = path.display().to_string();
    let Some(rest) = msg.strip_prefix(&display).and_then(|r| r.strip_prefix(':')) else {
        // The camp's hill file is read from disk; a mistake there names that file.
        if msg.starts_with(&dir.join("hill.toml").display().to_string()) {
            return Ok(());
        }
        return Err("does not start with the file".into());
    };
    let (line, rest) = leading_number(rest).ok_or("no line")?;
    let text = String::from_utf8_lossy(input);
    // Lines end at LF, CRLF or (for CSV, as in old Mac files) a lone CR.
    let lone_cr = text.replace("\r\n", "\n").matches('\r').count();
    let lines = text.split('\n').count() + lone_cr;
    if line == 0 || line > lines + 1 {
        return Err(format!("line {line} of a file of {lines} lines"));
    }
    match syntax {
        Syntax::Csv => {
            let rest = rest.strip_prefix(": ").ok_or("no `: ` after the line")?;
            let located = rest.starts_with("column `")
                || rest.starts_with("field ")
                || rest.starts_with("no header row")
                || rest.starts_with("the columns are separated by")
                || rest.starts_with("missing column `")
                || rest.starts_with("the recording ends after");
            if !located {
                return Err("no column".into());
            }
        }
        Syntax::Toml | Syntax::Json => {
            if let Some(field) = rest.strip_prefix(": field `") {
                if !field.contains('`') {
                    return Err("unterminated field name".into());
                }
            } else {
                let rest = rest.strip_prefix(':').ok_or("no column")?;
                let (column, _) = leading_number(rest).ok_or("no column")?;
                let width = text
                    .split('\n')
                    .nth(line - 1)
                    .map_or(0, |l| l.chars().count());
                if column == 0 || column > width + 2 {
                    return Err(format!("column {column} of a line of {width} characters"));
                }
            }
        }
    }
    Ok(())
}

fn leading_number(s: &str) -> Option<(usize, &str)> {
    let end = s.find(|c: char| !c.is_ascii_digit()).unwrap_or(s.len());
    Some((s[..end].parse().ok()?, &s[end..]))
}

// ---------------------------------------------------------------- running

/// The case's input, written where the failure report can name it.
fn keep(reader: &Reader, seed: u64, case: u64, input: &[u8]) -> PathBuf {
    let p = std::env::temp_dir().join(format!("telemark-fuzz-{}-{seed}-{case}", reader.name));
    let _ = std::fs::write(&p, input);
    p
}

/// Runs `cases` mutated inputs through `reader`; returns how many were refused.
fn fuzz(reader: &Reader, dir: &Path, seed: u64, cases: u64) -> u64 {
    let mut refused = 0;
    for case in 0..cases {
        let mut rng = StdRng::seed_from_u64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ case);
        let mut input = reader.valid.clone();
        let mut applied = Vec::new();
        for _ in 0..rng.random_range(1..=3) {
            applied.push(mutate_once(&mut rng, &mut input, reader.syntax));
        }
        let result = catch_unwind(AssertUnwindSafe(|| (reader.read)(&reader.path, &input)));
        let failure = match result {
            Err(_) => Some("panicked".to_owned()),
            Ok(Verdict::Broken(why)) => Some(format!("accepted, but {why}")),
            Ok(Verdict::Refused(msg)) => {
                refused += 1;
                check_message(&msg, &reader.path, &input, reader.syntax, dir)
                    .err()
                    .map(|why| format!("{why}: {msg}"))
            }
            Ok(Verdict::Accepted) => None,
        };
        if let Some(why) = failure {
            let kept = keep(reader, seed, case, &input);
            panic!(
                "{} reader, seed {seed}, case {case} ({}): {why}; input in {}",
                reader.name,
                applied.join(", "),
                kept.display()
            );
        }
    }
    refused
}

/// Cases per reader in `cargo test`: 20 000 × 8 readers.
const CASES: u64 = 20_000;

fn run(name: &str, seed: u64, cases: u64) {
    let dir = tempfile::tempdir().expect("temp dir");
    let readers = readers(dir.path());
    let reader = readers.iter().find(|r| r.name == name).expect("a reader");
    // The valid example is accepted: the mutations start from a real file.
    let valid = (reader.read)(&reader.path, &reader.valid);
    assert_eq!(valid, Verdict::Accepted, "{name}: the valid example");
    let refused = fuzz(reader, dir.path(), seed, cases);
    // Most mutations break the file; some (a swapped column, a CRLF file) must not.
    assert!(
        refused > cases / 4 && refused < cases,
        "{name}: {refused} of {cases} refused"
    );
}

#[test]
fn recordings() {
    run("recording", 1, CASES);
}

#[test]
fn recordings_in_other_units() {
    run("recording-units", 2, CASES);
}

#[test]
fn hills() {
    run("hill", 3, CASES);
}

#[test]
fn phases_files() {
    run("phases", 4, CASES);
}

#[test]
fn camps() {
    run("camp", 5, CASES);
}

#[test]
fn truth_attitude() {
    run("truth-csv", 6, CASES);
}

#[test]
fn truth_parameters() {
    run("truth-json", 7, CASES);
}

#[test]
fn params_files() {
    run("params-json", 8, CASES);
}

/// The longer run: `TELEMARK_FUZZ_CASES` per reader (default 1 000 000) from
/// `TELEMARK_FUZZ_SEED` (default 1000), for the readers named in `TELEMARK_FUZZ_READERS`
/// (comma-separated, default all).
#[test]
#[ignore = "long: run with --ignored, TELEMARK_FUZZ_CASES and TELEMARK_FUZZ_SEED"]
fn long_run() {
    let env = |name: &str, default: u64| {
        std::env::var(name).ok().map_or(default, |v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}={v}: not a number"))
        })
    };
    let cases = env("TELEMARK_FUZZ_CASES", 1_000_000);
    let seed = env("TELEMARK_FUZZ_SEED", 1000);
    let only = std::env::var("TELEMARK_FUZZ_READERS").unwrap_or_default();
    let dir = tempfile::tempdir().expect("temp dir");
    for reader in readers(dir.path()) {
        if !only.is_empty() && !only.split(',').any(|r| r == reader.name) {
            continue;
        }
        let refused = fuzz(&reader, dir.path(), seed, cases);
        println!(
            "{}: {cases} cases, {refused} refused, no panic, every message located",
            reader.name
        );
    }
}

/// Where the mistake is known — one field of one row replaced by junk, one TOML value by a
/// value of the wrong type — the message names exactly that line and column.
#[test]
fn a_single_bad_value_is_located_exactly() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("rec.csv");
    let valid = recording_csv(60);
    let mut rng = StdRng::seed_from_u64(11);
    // What the CSV reader would still read as a finite number is no mistake (`"3"` is 3).
    let nonnumbers: Vec<&str> = JUNK_NUMBERS
        .iter()
        .copied()
        .filter(|j| {
            !j.trim()
                .trim_matches('"')
                .parse::<f64>()
                .is_ok_and(f64::is_finite)
        })
        .filter(|j| !j.contains(','))
        .collect();
    for _ in 0..5_000 {
        let mut lines: Vec<String> = valid.lines().map(String::from).collect();
        let mut line = rng.random_range(2..=lines.len());
        let column = rng.random_range(0..recording::COLUMNS.len());
        let junk = nonnumbers.choose(&mut rng).copied().unwrap_or_default();
        let mut fields: Vec<&str> = lines[line - 1].split(',').collect();
        fields[column] = junk;
        lines[line - 1] = fields.join(",");
        // Blank lines and any line ends: the line is still the editor's.
        for _ in 0..rng.random_range(0..3) {
            let at = rng.random_range(1..=lines.len());
            lines.insert(
                at,
                ["", "  "]
                    .choose(&mut rng)
                    .copied()
                    .unwrap_or_default()
                    .into(),
            );
            if at < line {
                line += 1;
            }
        }
        let end = ["\n", "\r\n", "\r"]
            .choose(&mut rng)
            .copied()
            .unwrap_or("\n");
        let text = lines.join(end) + end;
        let e = recording::parse_recording(&path, text.as_bytes(), recording::Units::default())
            .err()
            .unwrap_or_else(|| panic!("`{junk}` accepted"))
            .to_string();
        let expected = format!(
            "{}:{line}: column `{}`: ",
            path.display(),
            recording::COLUMNS[column]
        );
        assert!(e.starts_with(&expected), "{e}\nexpected: {expected}");
    }

    let path = dir.path().join("hill.toml");
    let keys: Vec<(usize, &str)> = HILL
        .lines()
        .enumerate()
        .filter_map(|(i, l)| l.split_once(" = ").map(|(k, _)| (i + 1, k)))
        .filter(|(_, k)| *k != "name")
        .collect();
    let wrong_types = [
        "\"text\"",
        "[1, 2]",
        "true",
        "{ a = 1 }",
        "1979-05-27",
        "'x'",
    ];
    for _ in 0..1_000 {
        let &(line, key) = keys.choose(&mut rng).expect("keys");
        let junk = wrong_types.choose(&mut rng).expect("junk");
        let text: Vec<String> = HILL
            .lines()
            .enumerate()
            .map(|(i, l)| {
                if i + 1 == line {
                    format!("{key} = {junk}")
                } else {
                    l.to_owned()
                }
            })
            .collect();
        let e = hill::parse_hill(&path, (text.join("\n") + "\n").as_bytes())
            .err()
            .unwrap_or_else(|| panic!("`{junk}` accepted"))
            .to_string();
        let expected = format!("{}:{line}:{}: ", path.display(), key.chars().count() + 4);
        assert!(e.starts_with(&expected), "{e}\nexpected: {expected}");
    }
}
