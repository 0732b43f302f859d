//! The batch's `index.html`: every session of the run with its status, subject, trials, the
//! speed–push-off correlation, a link to its report, and the errors of the sessions that
//! failed.
//!
//! It reads each session's values from its summary JSON (the one written this run, or the
//! one on disk for a session skipped as unchanged), so it lists the same numbers as
//! `DIR/summary.json`.

use super::{VERSION, num, render};
use serde::Serialize;
use serde_json::Value;
use std::path::Path;

/// What the index shows of one session.
pub struct IndexEntry<'a> {
    pub id: Option<&'a str>,
    pub folder: &'a Path,
    pub status: &'a str,
    pub errors: &'a [String],
    /// The report's path relative to the index (`<id>/report.html`), when it exists.
    pub report: Option<String>,
    pub summary: Option<&'a Value>,
    pub seconds: f64,
    /// The session's inputs were unchanged and its outputs were kept from an earlier run.
    pub skipped: bool,
    /// The session's subject_fit.json, when its fit is current.
    pub fit: Option<&'a Value>,
    /// Links to the fit's and the export's main files (relative to the index), when current.
    pub fit_link: Option<String>,
    pub controller_link: Option<String>,
}

#[derive(Serialize)]
struct Row {
    id: String,
    folder: String,
    status: String,
    ok: bool,
    errors: Vec<String>,
    report: Option<String>,
    subject: String,
    trials: Vec<String>,
    speeds: String,
    correlation: String,
    fit: String,
    fit_link: Option<String>,
    controller_link: Option<String>,
    time: String,
}

#[derive(Serialize)]
struct View {
    version: &'static str,
    stages: String,
    sessions: Vec<Row>,
    ok: usize,
    failed: usize,
}

/// The link from the index to a session's report: the id percent-encoded as one URL path
/// segment, so an id with `#`, `?` or `%` still names its folder.
pub fn report_link(id: &str) -> String {
    session_link(id, "report.html")
}

/// The link from the index to a file of a session's output folder (`file` is a relative
/// path of plain segments).
pub fn session_link(id: &str, file: &str) -> String {
    let segment: String = id
        .bytes()
        .map(|b| {
            if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
                (b as char).to_string()
            } else {
                format!("%{b:02X}")
            }
        })
        .collect();
    format!("{segment}/{file}")
}

/// Renders `index.html`; `stages` are the stages this run was asked for.
pub fn render_index(entries: &[IndexEntry<'_>], stages: &[&str]) -> Result<String, String> {
    let sessions: Vec<Row> = entries.iter().map(row).collect();
    let ok = sessions.iter().filter(|r| r.ok).count();
    render(
        "index.html",
        &View {
            version: VERSION,
            stages: stages.join(", "),
            failed: sessions.len() - ok,
            ok,
            sessions,
        },
    )
}

fn row(e: &IndexEntry<'_>) -> Row {
    let s = e.summary;
    let f = |v: &Value| v.as_f64();
    let subject = s
        .map(|s| {
            let sub = &s["subject"];
            format!(
                "{} kg, {} m, push-off {}",
                num(f(&sub["mass_kg"]), 1),
                num(f(&sub["height_m"]), 2),
                sub["pushoff_side"].as_str().unwrap_or("–")
            )
        })
        .unwrap_or_else(|| "–".into());
    let trials: Vec<String> = s
        .and_then(|s| s["trials"].as_array())
        .map(|t| {
            t.iter()
                .filter_map(|t| t["name"].as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let speeds: Vec<f64> = s
        .and_then(|s| s["trials"].as_array())
        .map(|t| t.iter().filter_map(|t| t["speed_m_s"].as_f64()).collect())
        .unwrap_or_default();
    let speeds = match (
        speeds.iter().copied().reduce(f64::min),
        speeds.iter().copied().reduce(f64::max),
    ) {
        (Some(lo), Some(hi)) if (hi - lo).abs() < 5e-4 => format!("{lo:.3}"),
        (Some(lo), Some(hi)) => format!("{lo:.3}–{hi:.3}"),
        _ => "–".into(),
    };
    let correlation = s
        .map(|s| {
            let c = &s["correlation"];
            match (f(&c["r"]), f(&c["p"])) {
                (Some(r), Some(p)) => format!(
                    "r = {r:.3}, p = {}, n = {}",
                    crate::figures::p_value(p),
                    c["n"]
                ),
                _ => format!("undefined: {}", c["undefined"].as_str().unwrap_or("–")),
            }
        })
        .unwrap_or_else(|| "–".into());
    let fit = e
        .fit
        .map(|fit| {
            let r = &fit["residuals"]["metrics_pct"];
            let pct = |k: &str| match r[k].as_f64() {
                Some(x) if x.is_finite() => format!("{x:+.1} %"),
                _ => "–".into(),
            };
            format!(
                "speed {}, cadence {}, step {}; ρ {}",
                pct("speed_m_s"),
                pct("cadence_steps_min"),
                pct("step_length_m"),
                num(f(&fit["gait"]["spectral_radius"]), 3)
            )
        })
        .unwrap_or_else(|| "–".into());
    Row {
        id: e.id.map(String::from).unwrap_or_else(|| "–".into()),
        folder: e.folder.display().to_string(),
        status: if e.skipped {
            format!("{} (unchanged, kept)", e.status)
        } else {
            e.status.to_string()
        },
        ok: e.status == "ok",
        errors: e.errors.to_vec(),
        report: e.report.clone(),
        subject,
        trials,
        speeds,
        correlation,
        fit,
        fit_link: e.fit_link.clone(),
        controller_link: e.controller_link.clone(),
        time: if e.skipped {
            "–".into()
        } else {
            format!("{:.2}", e.seconds)
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_links_percent_encode_the_id() {
        assert_eq!(report_link("S01_a-b"), "S01_a-b/report.html");
        assert_eq!(report_link("a#b?c %"), "a%23b%3Fc%20%25/report.html");
        assert_eq!(report_link("ü"), "%C3%BC/report.html");
    }

    #[test]
    fn session_values_are_escaped_and_failures_listed() {
        let errors = vec!["trial <Baseline>: bad & broken".to_string()];
        let summary = serde_json::json!({
            "subject": {"mass_kg": 70.0, "height_m": 1.8, "pushoff_side": "right"},
            "trials": [{"name": "<b>x</b>", "speed_m_s": 1.2}],
            "correlation": {"n": 1, "undefined": "n = 1"}
        });
        let entries = [IndexEntry {
            id: Some("S<1>"),
            folder: Path::new("/data/S1"),
            status: "failed",
            errors: &errors,
            report: Some("S1/report.html".into()),
            summary: Some(&summary),
            seconds: 0.5,
            skipped: false,
            fit: None,
            fit_link: None,
            controller_link: None,
        }];
        let html = render_index(&entries, &["process", "report"]).unwrap();
        assert!(
            !html.contains("<b>x</b>") && html.contains("&lt;b&gt;x&lt;"),
            "{html}"
        );
        assert!(html.contains("S&lt;1&gt;"));
        assert!(html.contains("trial &lt;Baseline&gt;: bad &amp; broken"));
        assert!(
            html.contains("href=\"S1&#x2f;report.html\"")
                || html.contains("href=\"S1/report.html\""),
            "{html}"
        );
    }
}
