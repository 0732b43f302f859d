//! The HTML outputs of `gaitlab run`: each session's `report.html` and the batch's
//! `index.html`, rendered with minijinja from `cli/templates/*.html` (compiled into the
//! binary) with HTML auto-escaping on.
//!
//! This module turns the analysis results into view models of display strings — numbers
//! formatted with their units, absent values as "–" — so the templates only lay them out and
//! hold no logic that could differ from the JSON and tables.

pub mod index;
mod session;

pub use session::{ReportInput, render_session};

use minijinja::{Environment, UndefinedBehavior};
use std::sync::OnceLock;

/// The template environment, built once. Auto-escaping follows the template name (`.html` →
/// HTML escaping of every interpolated value). Undefined variables are errors, so a typo in
/// a template fails the report instead of silently printing nothing.
fn env() -> &'static Environment<'static> {
    static ENV: OnceLock<Environment<'static>> = OnceLock::new();
    ENV.get_or_init(|| {
        let mut env = Environment::new();
        env.set_undefined_behavior(UndefinedBehavior::Strict);
        for (name, source) in [
            ("base.html", include_str!("../../templates/base.html")),
            ("report.html", include_str!("../../templates/report.html")),
            ("index.html", include_str!("../../templates/index.html")),
        ] {
            env.add_template(name, source)
                .unwrap_or_else(|e| panic!("built-in template {name} does not compile: {e}"));
        }
        env
    })
}

/// Renders a built-in template with a serialisable context.
fn render<T: serde::Serialize>(template: &str, ctx: &T) -> Result<String, String> {
    env()
        .get_template(template)
        .and_then(|t| t.render(minijinja::value::Serde(ctx)))
        .map_err(|e| format!("{template}: cannot render: {e:#}"))
}

/// `v` with `digits` decimals, or "–" when absent or not finite (docs/conventions.md: a value
/// that cannot be computed is shown as absent, never as NaN).
pub(crate) fn num(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "–".into(),
    }
}

/// The version of gaitlab that wrote an output.
pub(crate) const VERSION: &str = env!("CARGO_PKG_VERSION");

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize)]
    struct Probe {
        s: String,
    }

    #[test]
    fn every_template_compiles() {
        for t in ["base.html", "report.html", "index.html"] {
            env().get_template(t).unwrap();
        }
    }

    #[test]
    fn html_in_values_is_escaped() {
        let mut env = Environment::new();
        env.add_template("probe.html", "<p>{{ s }}</p>").unwrap();
        let out = env
            .get_template("probe.html")
            .unwrap()
            .render(minijinja::value::Serde(&Probe {
                s: "<script>&\"".into(),
            }))
            .unwrap();
        assert!(!out.contains("<script>"), "{out}");
        assert!(out.contains("&lt;script&gt;&amp;"), "{out}");
    }

    #[test]
    fn absent_and_non_finite_values_are_dashes() {
        assert_eq!(num(None, 2), "–");
        assert_eq!(num(Some(f64::NAN), 2), "–");
        assert_eq!(num(Some(1.23456), 2), "1.23");
    }
}
