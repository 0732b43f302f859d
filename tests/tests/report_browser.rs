//! report.html and index.html in a real browser: headless Chromium loads each page without a
//! console error (the pages' Content-Security-Policy turns any external or file reference
//! into one), builds the same elements our parser found, and paints the figures.
//!
//! Chromium is a system package: `.ci/run` installs it. When it is missing this test fails
//! and says so; it never skips silently.

mod report_common;

use gaitlab_e2e::{gaitlab, sample_data};
use report_common::{check_html, copy_dir, edit};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";

/// Runs headless Chromium on a local file with the network and background services off and
/// a fresh profile; returns (stdout, stderr).
fn chromium(page: &Path, extra: &[&str]) -> (String, String) {
    assert!(
        Path::new(CHROMIUM).is_file(),
        "{CHROMIUM} is missing: the browser test needs Chromium. .ci/run installs it \
         (apt-get install chromium); install it the same way to run this test"
    );
    let profile = tempfile::tempdir().unwrap();
    let mut child = Command::new(CHROMIUM)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(extra)
        .arg(format!("file://{}", page.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chromium starts");
    // Read both pipes on threads so a full pipe never blocks the browser.
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut out, &mut s).unwrap();
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut err, &mut s).unwrap();
        s
    });
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(
                status.success(),
                "chromium failed on {}: {status}",
                page.display()
            );
            break;
        }
        if t0.elapsed() > Duration::from_secs(120) {
            child.kill().unwrap();
            panic!("chromium did not finish {} within 120 s", page.display());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    (t_out.join().unwrap(), t_err.join().unwrap())
}

/// The console messages Chromium logged (`INFO:CONSOLE` lines of its stderr log).
fn console_messages(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.contains(":CONSOLE")).collect()
}

/// Loads a page: no console message, and the browser's DOM has as many images and links as
/// our parser found (so both parsed the page the same way). Returns the DOM.
fn load_cleanly(page: &Path) -> String {
    let (dom, stderr) = chromium(page, &["--virtual-time-budget=5000", "--dump-dom"]);
    let console = console_messages(&stderr);
    assert!(
        console.is_empty(),
        "{} logs to the console:\n{}",
        page.display(),
        console.join("\n")
    );
    let parsed = check_html(page);
    assert_eq!(
        dom.matches("<img ").count(),
        parsed.images.len(),
        "{}: images in the browser's DOM",
        page.display()
    );
    assert_eq!(
        dom.matches("<a href=").count(),
        parsed.links.len(),
        "{}: links in the browser's DOM",
        page.display()
    );
    dom
}

/// Pixels of a screenshot within 40 (per channel) of `rgb`.
fn pixels_near(shot: &Path, rgb: [u8; 3]) -> usize {
    let mut decoder = png::Decoder::new(std::fs::File::open(shot).unwrap());
    decoder.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    assert!(channels >= 3, "a colour screenshot");
    buf[..info.buffer_size()]
        .chunks(channels)
        .filter(|p| (0..3).all(|k| p[k].abs_diff(rgb[k]) <= 40))
        .count()
}

#[test]
fn reports_and_index_load_in_chromium_without_console_errors_and_show_their_figures() {
    // The detector must see a console error when there is one, or a silent Chromium would
    // pass every page.
    let probe = tempfile::tempdir().unwrap();
    let bad = probe.path().join("bad.html");
    std::fs::write(&bad, "<!doctype html><html><head><title>x</title></head><body><script>console.error(\"probe\")</script></body></html>").unwrap();
    let (_, stderr) = chromium(&bad, &["--dump-dom"]);
    assert!(
        console_messages(&stderr)
            .iter()
            .any(|l| l.contains("probe")),
        "Chromium's console log is not visible:\n{stderr}"
    );

    let root = tempfile::tempdir().unwrap();
    let broken = root.path().join("in/wrong_field");
    copy_dir(&sample_data().join("sessions/opensim_subject01"), &broken);
    edit(
        &broken.join("session.toml"),
        "body_mass_kg = 72.6",
        "bodymass_kg = 72.6",
    );
    let out = root.path().join("out");
    let sessions = sample_data().join("sessions");
    let o = gaitlab(&[
        "run",
        "--stages",
        "process,report",
        sessions.join("S01").to_str().unwrap(),
        sessions.join("opensim_subject01").to_str().unwrap(),
        broken.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    let index = load_cleanly(&out.join("index.html"));
    assert!(
        index.contains("S01/report.html") && index.contains("opensim_subject01/report.html"),
        "{index}"
    );
    assert!(
        index.contains("subject.bodymass_kg"),
        "the failed session's cause is on the index page"
    );

    for id in ["S01", "opensim_subject01"] {
        let page = out.join(id).join("report.html");
        let dom = load_cleanly(&page);
        assert!(dom.contains("Methods and conventions"));
        // Tall enough to reach the figures across trials, below the tables.
        let shot = root.path().join(format!("{id}.png"));
        chromium(
            &page,
            &[
                "--window-size=1280,6500",
                "--virtual-time-budget=5000",
                &format!("--screenshot={}", shot.display()),
            ],
        );
        // The figures' left (blue) and right (orange) series are painted; the page's own
        // styles use neither colour.
        let (blue, orange) = (
            pixels_near(&shot, [0, 114, 178]),
            pixels_near(&shot, [230, 159, 0]),
        );
        assert!(
            blue > 3000 && orange > 3000,
            "{id}: the figures are not painted (blue {blue}, orange {orange} pixels)"
        );
    }
}
