//! The camp report in a real browser (issue #13): Debian's `chromium`, headless (`.ci/run`
//! installs it). A camp of 600 recordings (30 athletes × 10 jumps × both skis) is made quickly
//! from the real estimates of one small simulated camp: its outputs are copied under 600 ids
//! (one of them failed, with its reason), the jump analysis runs over them, and `telemark
//! report` writes the page. The page must load without errors, show every athlete and jump and
//! the failure's reason, and its overview must look like the committed reference
//! (`tests/fixtures/report-overview.png`; `TELEMARK_UPDATE_REFERENCE=1` rewrites it). About
//! 15 s in release.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

const ATHLETES: usize = 30;
const JUMPS: usize = 10;
const FAILED_ID: &str = "a07-j03-right";
const FAILED_REASON: &str = "a07-j03-right.csv:812: column `mag_x`: `12,5` is not a number";
const REFERENCE: &str = "tests/fixtures/report-overview.png";

fn run(program: &str, args: &[&str]) -> std::process::Output {
    let out = Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{program}: {e} (is it installed? .ci/run installs it)"));
    assert!(
        out.status.success(),
        "{program} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn telemark(args: &[&str]) -> std::process::Output {
    run(env!("CARGO_BIN_EXE_telemark"), args)
}

/// The source camp: 2 athletes × 1 jump, estimated for real.
fn source_camp(dir: &Path) -> (PathBuf, PathBuf) {
    let camp = dir.join("source");
    let out = dir.join("source-out");
    telemark(&[
        "simulate",
        "--out",
        camp.to_str().unwrap(),
        "--athletes",
        "2",
        "--jumps",
        "1",
        "--seed",
        "5",
        "--clock-offset-s",
        "3",
        "--clock-drift-ppm",
        "50",
    ]);
    telemark(&[
        "batch",
        camp.join("camp.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
    ]);
    (camp, out)
}

/// Writes the 600-recording camp's manifest and batch outputs into `out` from the source's.
fn big_camp(source: &Path, source_out: &Path, camp_dir: &Path, out: &Path) {
    let mut reader = csv::Reader::from_path(source_out.join("summary.csv")).unwrap();
    let header = reader.headers().unwrap().clone();
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    let error_column = header.iter().position(|h| h == "error").unwrap();
    let status_column = header.iter().position(|h| h == "status").unwrap();
    let consistent_column = header.iter().position(|h| h == "consistent").unwrap();
    let mut summary = csv::Writer::from_path(out.join("summary.csv")).unwrap();
    summary.write_record(&header).unwrap();
    let mut manifest = format!(
        "hill = \"{}\"\ndate = \"2026-01-15\"\n",
        source.join("hill.toml").display()
    );
    for a in 1..=ATHLETES {
        for j in 1..=JUMPS {
            for ski in ["left", "right"] {
                let id = format!("a{a:02}-j{j:02}-{ski}");
                let from = format!("a{:02}-j01-{ski}", 1 + (a + j) % 2);
                let _ = write!(
                    manifest,
                    "\n[[recording]]\nid = \"{id}\"\nfile = \"{}\"\nphases = \"{}\"\nathlete = \"athlete {a}\"\njump = {j}\nski = \"{ski}\"\n",
                    source.join(format!("{from}.csv")).display(),
                    source.join(format!("{from}.phases.toml")).display()
                );
                let row = rows.iter().find(|r| &r[0] == from.as_str()).unwrap();
                let mut fields: Vec<String> = row.iter().map(str::to_owned).collect();
                fields[0] = id.clone();
                if id == FAILED_ID {
                    fields[status_column] = "failed".into();
                    fields[error_column] = FAILED_REASON.into();
                    fields[consistent_column] = String::new();
                } else {
                    let dir = out.join(&id);
                    std::fs::create_dir_all(&dir).unwrap();
                    for file in ["attitude.csv", "params.json"] {
                        std::fs::copy(source_out.join(&from).join(file), dir.join(file)).unwrap();
                    }
                }
                summary.write_record(&fields).unwrap();
            }
        }
    }
    summary.flush().unwrap();
    std::fs::write(camp_dir.join("camp.toml"), manifest).unwrap();
}

/// Mean over pixels of the largest channel difference, and the share of pixels differing by
/// more than 64 in some channel.
fn difference(a: &Path, b: &Path) -> (f64, f64) {
    let decode = |p: &Path| {
        let mut decoder =
            png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
        decoder.set_transformations(png::Transformations::normalize_to_color8());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (info.width, info.height, info.color_type.samples(), buf)
    };
    let (wa, ha, ca, pa) = decode(a);
    let (wb, hb, cb, pb) = decode(b);
    assert_eq!(
        (wa, ha, ca),
        (wb, hb, cb),
        "screenshot and reference differ in size"
    );
    let (mut sum, mut far) = (0.0, 0usize);
    for (x, y) in pa.chunks(ca).zip(pb.chunks(cb)) {
        let d = x
            .iter()
            .zip(y)
            .map(|(p, q)| p.abs_diff(*q))
            .max()
            .unwrap_or(0);
        sum += f64::from(d);
        far += usize::from(d > 64);
    }
    let n = (pa.len() / ca) as f64;
    (sum / n, far as f64 / n)
}

fn chromium(args: &[&str], page: &Path) -> std::process::Output {
    let url = format!("file://{}", page.display());
    let mut all = vec![
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        "--force-device-scale-factor=1",
        "--window-size=1280,900",
        "--enable-logging=stderr",
        "--v=0",
    ];
    all.extend_from_slice(args);
    all.push(&url);
    run("chromium", &all)
}

#[test]
fn a_600_recording_camp_report_loads_and_shows_everything() {
    let dir = tempfile::tempdir().unwrap();
    let (source, source_out) = source_camp(dir.path());
    let camp_dir = dir.path().join("camp");
    let out = dir.path().join("camp-600");
    std::fs::create_dir_all(&camp_dir).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    big_camp(&source, &source_out, &camp_dir, &out);
    let camp = telemark::formats::camp::load_camp(&camp_dir.join("camp.toml")).unwrap();
    let jumps = telemark::jumps::analyse(&camp, &out).unwrap();
    assert_eq!(jumps.jumps.len(), ATHLETES * JUMPS);
    telemark(&["report", out.to_str().unwrap()]);
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    println!("report.html: {:.2} MB", html.len() as f64 / 1e6);
    for external in ["src=\"http", "href=\"http", "url(http", "<link "] {
        assert!(!html.contains(external), "the page refers to `{external}`");
    }

    let dump = chromium(&["--dump-dom", "--virtual-time-budget=5000"], &page);
    let dom = String::from_utf8_lossy(&dump.stdout);
    let log = String::from_utf8_lossy(&dump.stderr);
    assert!(
        dom.contains("data-ready=\"1\""),
        "the page did not finish drawing:\n{log}"
    );
    assert!(
        dom.contains("data-errors=\"0\""),
        "errors while drawing:\n{log}"
    );
    // Reported, not asserted (no test depends on timing): the script's own drawing time.
    if let Some(ms) = dom.split("data-render-ms=\"").nth(1) {
        println!("drawn in {} ms", ms.split('"').next().unwrap_or("?"));
    }
    assert!(
        !log.lines()
            .any(|l| l.contains("CONSOLE") && l.contains("ERROR") || l.contains("Uncaught")),
        "console errors:\n{log}"
    );
    for a in 1..=ATHLETES {
        assert!(
            dom.contains(&format!(">athlete {a}</a>")),
            "athlete {a} missing"
        );
        for j in 1..=JUMPS {
            let cell = format!("data-jump=\"athlete-{a}-j{j:02}\"");
            assert!(dom.contains(&cell), "athlete {a}, jump {j} missing");
        }
    }
    assert!(
        dom.contains(&format!("<b>{FAILED_ID}</b>: {FAILED_REASON}")),
        "the failure's reason is not shown"
    );

    let shot = dir.path().join("overview.png");
    let flag = format!("--screenshot={}", shot.display());
    chromium(&[&flag], &page);
    let reference = Path::new(env!("CARGO_MANIFEST_DIR")).join(REFERENCE);
    if std::env::var_os("TELEMARK_UPDATE_REFERENCE").is_some() {
        std::fs::copy(&shot, &reference).unwrap();
    }
    let (mean, far) = difference(&shot, &reference);
    println!(
        "overview vs reference: mean difference {mean:.2}/255, {:.3} % of pixels far",
        100.0 * far
    );
    assert!(
        mean < 4.0 && far < 0.02,
        "the overview differs from {REFERENCE}: mean {mean:.2}, far {far:.4}"
    );
}
