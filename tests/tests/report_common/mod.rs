//! Helpers shared by the report tests (`report_outputs.rs`, `report_browser.rs`): deliberately
//! broken copies of the bundled sessions, and checks that an HTML output parses and that every
//! image and link in it resolves.

#![allow(dead_code)] // each test binary uses a different subset

use base64::Engine;
use std::collections::BTreeSet;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Copies a folder tree.
pub fn copy_dir(src: &Path, dst: &Path) {
    fs::create_dir_all(dst).unwrap();
    for e in fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        let to = dst.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to);
        } else {
            fs::copy(e.path(), &to).unwrap();
        }
    }
}

/// Replaces `from` by `to` in a text file, asserting `from` is there (so a changed sample
/// file cannot silently make a broken session valid).
pub fn edit(path: &Path, from: &str, to: &str) {
    let text = fs::read_to_string(path).unwrap();
    assert!(text.contains(from), "{} has no {from:?}", path.display());
    fs::write(path, text.replacen(from, to, 1)).unwrap();
}

/// A broken session made for a test: its folder, its id when session.toml still loads, and
/// words that must appear in its reported cause.
pub struct Broken {
    pub folder: PathBuf,
    pub id: Option<&'static str>,
    pub cause: &'static [&'static str],
}

/// Makes three broken sessions under `root`, each a copy of a bundled one with one fault:
/// a corrupt C3D (garbage bytes named Baseline.c3d), a force CSV missing a column, and a
/// session.toml with a misspelt field. The copies get their own ids, so they fail for their
/// fault and not as duplicates of the originals.
pub fn make_broken_sessions(root: &Path) -> Vec<Broken> {
    let sessions = gaitlab_e2e::sample_data().join("sessions");

    let c3d = root.join("corrupt_c3d");
    copy_dir(&sessions.join("S01"), &c3d);
    // Deterministic garbage: not a C3D header.
    let garbage: Vec<u8> = (0..4096u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    fs::write(c3d.join("Baseline.c3d"), garbage).unwrap();
    edit(
        &c3d.join("session.toml"),
        "id = \"S01\"",
        "id = \"S01_corrupt_c3d\"",
    );

    let csv = root.join("missing_column");
    copy_dir(&sessions.join("S02"), &csv);
    let mut text = String::new();
    flate2::read::GzDecoder::new(fs::File::open(csv.join("Baseline_forces.csv.gz")).unwrap())
        .read_to_string(&mut text)
        .unwrap();
    // Drop the last column (plate 2's Mz) from every row.
    let cut: String = text
        .lines()
        .map(|l| format!("{}\n", &l[..l.rfind(',').unwrap()]))
        .collect();
    assert!(
        text.lines().next().unwrap().ends_with("Mz2 (N.m)"),
        "the sample force CSV's last column changed"
    );
    fs::remove_file(csv.join("Baseline_forces.csv.gz")).unwrap();
    fs::write(csv.join("Baseline_forces.csv"), cut).unwrap();
    edit(
        &csv.join("session.toml"),
        "\"Baseline_forces.csv.gz\"",
        "\"Baseline_forces.csv\"",
    );
    edit(
        &csv.join("session.toml"),
        "id = \"S02\"",
        "id = \"S02_missing_column\"",
    );

    let toml = root.join("wrong_field");
    copy_dir(&sessions.join("opensim_subject01"), &toml);
    edit(
        &toml.join("session.toml"),
        "body_mass_kg = 72.6",
        "bodymass_kg = 72.6",
    );

    vec![
        Broken {
            folder: c3d,
            id: Some("S01_corrupt_c3d"),
            cause: &["trial Baseline", "Baseline.c3d", "not a C3D file"],
        },
        Broken {
            folder: csv,
            id: Some("S02_missing_column"),
            cause: &["trial Baseline", "missing column", "Mz2"],
        },
        Broken {
            folder: toml,
            id: None,
            cause: &["subject.bodymass_kg", "unknown field"],
        },
    ]
}

/// Decodes a PNG completely (so a truncated or corrupt file fails) and returns its size.
pub fn png_size(bytes: &[u8]) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().expect("a PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .expect("the PNG's image data decodes");
    (info.width, info.height)
}

/// Decodes the entities minijinja's HTML escaping produces (and numeric ones) in an attribute.
pub fn unescape(s: &str) -> String {
    let mut out = String::new();
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        let tail = &rest[i..];
        let Some(j) = tail.find(';') else {
            out.push_str(tail);
            return out;
        };
        let ent = &tail[1..j];
        let c = match ent {
            "amp" => Some('&'),
            "lt" => Some('<'),
            "gt" => Some('>'),
            "quot" => Some('"'),
            "apos" => Some('\''),
            _ if ent.starts_with("#x") => u32::from_str_radix(&ent[2..], 16)
                .ok()
                .and_then(char::from_u32),
            _ if ent.starts_with('#') => ent[1..].parse().ok().and_then(char::from_u32),
            _ => None,
        };
        match c {
            Some(c) => out.push(c),
            None => out.push_str(&tail[..=j]),
        }
        rest = &tail[j + 1..];
    }
    out.push_str(rest);
    out
}

/// Decodes `%XX` escapes of a relative URL into the file path it names.
pub fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && i + 2 < b.len()
            && let Ok(v) = u8::from_str_radix(&s[i + 1..i + 3], 16)
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8(out).expect("percent-decoded UTF-8")
}

/// What [`check_html`] found in a page.
pub struct Page {
    /// Each `<img>`: its PNG size and its declared `width`/`height` attributes.
    pub images: Vec<((u32, u32), (u32, u32))>,
    /// Each `<a href>` (unescaped).
    pub links: Vec<String>,
    pub text: String,
}

/// Parses an HTML output and asserts that it is a complete document that refers to nothing
/// outside itself and its folder: every `<img src>` is a data URI holding a PNG that decodes
/// or an existing relative file, and every `<a href>` is a fragment naming an element id of
/// the page or an existing relative file.
pub fn check_html(path: &Path) -> Page {
    let html = fs::read_to_string(path).unwrap();
    let dom = tl::parse(&html, tl::ParserOptions::default())
        .unwrap_or_else(|e| panic!("{} does not parse: {e:?}", path.display()));
    let parser = dom.parser();
    let tags: Vec<&tl::HTMLTag> = dom.nodes().iter().filter_map(|n| n.as_tag()).collect();
    let count = |name: &str| {
        tags.iter()
            .filter(|t| t.name().as_utf8_str().eq_ignore_ascii_case(name))
            .count()
    };
    for t in ["html", "head", "title", "body"] {
        assert_eq!(count(t), 1, "{}: expected one <{t}>", path.display());
    }
    assert!(
        html.starts_with("<!doctype html>"),
        "{}: no doctype",
        path.display()
    );
    assert_eq!(
        count("script"),
        0,
        "{}: the outputs must read without JavaScript",
        path.display()
    );
    let ids: BTreeSet<String> = tags
        .iter()
        .filter_map(|t| t.attributes().id().map(|v| unescape(&v.as_utf8_str())))
        .collect();
    let attr = |t: &tl::HTMLTag, k: &str| {
        t.attributes()
            .get(k)
            .flatten()
            .map(|v| unescape(&v.as_utf8_str()))
    };
    let dir = path.parent().unwrap();
    let resolve = |what: &str, target: &str| {
        assert!(
            !target.contains("://") && !target.starts_with("//") && !target.starts_with('/'),
            "{}: {what} {target} is not a relative reference",
            path.display()
        );
        let file = dir.join(percent_decode(target.split('#').next().unwrap()));
        assert!(
            file.is_file(),
            "{}: {what} {target} does not resolve ({} missing)",
            path.display(),
            file.display()
        );
        file
    };
    let mut images = Vec::new();
    let mut links = Vec::new();
    for t in &tags {
        match t.name().as_utf8_str().to_ascii_lowercase().as_str() {
            "img" => {
                let src = attr(t, "src")
                    .unwrap_or_else(|| panic!("{}: <img> without src", path.display()));
                let bytes = match src.strip_prefix("data:image/png;base64,") {
                    Some(b64) => base64::engine::general_purpose::STANDARD
                        .decode(b64)
                        .expect("the data URI is base64"),
                    None => {
                        assert!(
                            !src.starts_with("data:"),
                            "{}: a data URI that is not a PNG",
                            path.display()
                        );
                        fs::read(resolve("img src", &src)).unwrap()
                    }
                };
                let num = |k: &str| {
                    attr(t, k)
                        .and_then(|v| v.parse::<u32>().ok())
                        .unwrap_or_else(|| {
                            panic!("{}: <img> without a numeric {k}", path.display())
                        })
                };
                images.push((png_size(&bytes), (num("width"), num("height"))));
                assert!(
                    attr(t, "alt").is_some_and(|a| !a.is_empty()),
                    "{}: <img> without alt text",
                    path.display()
                );
            }
            "a" => {
                let href = attr(t, "href")
                    .unwrap_or_else(|| panic!("{}: <a> without href", path.display()));
                match href.strip_prefix('#') {
                    Some(id) => assert!(
                        ids.contains(id),
                        "{}: link #{id} names no element",
                        path.display()
                    ),
                    None => {
                        resolve("href", &href);
                    }
                }
                links.push(href);
            }
            _ => {}
        }
    }
    let text: String = dom
        .children()
        .iter()
        .map(|h| {
            h.get(parser)
                .map(|n| n.inner_text(parser).into_owned())
                .unwrap_or_default()
        })
        .collect();
    Page {
        images,
        links,
        text: unescape(&text),
    }
}
