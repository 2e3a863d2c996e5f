//! The camp report (issue #13): `OUT/report.html`, one self-contained page drawn in the
//! browser from the data it embeds (no network, no external files).
//!
//! The page shows the camp at a glance (athletes × jumps, each ski's status and calibration
//! health), the failures with their reasons, per athlete the V-angle curves of all jumps
//! overlaid with their σ bands, and per jump its metrics and the paper's attitude figure for
//! both skis. To stay fast with 600 recordings it embeds decimated data (`data`) and draws
//! lazily: an athlete's figure when it scrolls into view (or before printing), a jump's
//! details when opened. Figures are SVG, so they print sharply.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

pub mod data;

const STYLE: &str = include_str!("report.css");
const SCRIPT: &str = include_str!("report.js");

/// Writes `out/report.html` from the batch outputs and the jump analysis in `out`, atomically.
///
/// # Errors
/// A missing or unreadable `summary.csv`, `jumps.csv` or jump file (each named).
pub fn write_report(out: &Path) -> Result<PathBuf> {
    let data = data::gather(out).with_context(|| {
        format!(
            "{}: cannot make the camp report (is it the output folder of `telemark batch`?)",
            out.display()
        )
    })?;
    let page = render(&data)?;
    let path = out.join("report.html");
    crate::formats::output::write_atomic(&path, |w| w.write_all(page.as_bytes()))?;
    Ok(path)
}

/// The page for `data`.
pub fn render(data: &data::CampData) -> Result<String> {
    // `</` inside the JSON would close the script element; `<\/` is the same JSON string.
    let json = serde_json::to_string(data)?.replace("</", "<\\/");
    let title = escape(&data.title);
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>Camp report: {title}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n\
         <main id=\"report\"><noscript>This report draws its tables and figures with \
         JavaScript; please enable it.</noscript></main>\n\
         <script type=\"application/json\" id=\"camp-data\">{json}</script>\n\
         <script>\n{SCRIPT}</script>\n</body>\n</html>\n"
    ))
}

/// Text made safe for HTML.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
