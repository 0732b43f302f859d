//! Every input that ever crashed a reader under cargo-fuzz (ingest/fuzz/README.md) stays here
//! as a regression test: each must now give a value or an error, never a panic.

use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::text::forcecsv::PlateGeometry;
use std::path::{Path, PathBuf};

fn inputs(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/fuzz")
        .join(target);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| {
            d.map(|e| e.unwrap().path())
                .filter(|p| p.is_file())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn c3d_crashes_are_errors_now() {
    let files = inputs("c3d");
    assert!(!files.is_empty(), "the c3d regression inputs are missing");
    for f in files {
        let bytes = std::fs::read(&f).unwrap();
        let _ = gaitlab_ingest::c3d::read_bytes(&bytes, "fuzz.c3d", &AxisMap::IDENTITY);
        let _ = gaitlab_ingest::c3d::info_bytes(&bytes, "fuzz.c3d");
        if f.file_name().unwrap().to_string_lossy().starts_with("oom-") {
            // No points or channels but a huge frame count: read as the empty trial it is,
            // without reserving memory for frames that hold nothing.
            let t =
                gaitlab_ingest::c3d::read_bytes(&bytes, "fuzz.c3d", &AxisMap::IDENTITY).unwrap();
            assert!(t.markers.is_none() && t.analogs.is_empty() && t.plates.is_empty());
        }
    }
}

#[test]
fn text_and_mcap_crashes_are_errors_now() {
    let g = PlateGeometry {
        corners_m: [
            [0.25, 0.25, 0.0],
            [-0.25, 0.25, 0.0],
            [-0.25, -0.25, 0.0],
            [0.25, -0.25, 0.0],
        ],
        origin_m: [0.0, 0.0, 0.04],
    };
    let tmp = tempfile::tempdir().unwrap();
    for f in inputs("force_csv") {
        let _ = gaitlab_ingest::text::forcecsv::read(&f, &[g, g], None, &AxisMap::IDENTITY);
    }
    for f in inputs("trc") {
        let _ = gaitlab_ingest::text::trc::read(&f, &AxisMap::IDENTITY);
        let mot = tmp.path().join("x.mot");
        std::fs::copy(&f, &mot).unwrap();
        let _ = gaitlab_ingest::text::mot::read(&mot, &AxisMap::IDENTITY);
    }
    for f in inputs("mcap") {
        let _ = gaitlab_ingest::mcap_io::read(&f);
        let _ = gaitlab_ingest::mcap_io::list_channels(&f);
    }
    // The out-of-memory input: a string length of ≈ 2.9 GB inside a record of a few bytes is
    // refused before mcap's parser would reserve it.
    let oom: Vec<PathBuf> = inputs("mcap")
        .into_iter()
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("oom-"))
        .collect();
    assert!(!oom.is_empty());
    for f in oom {
        let e = gaitlab_ingest::mcap_io::list_channels(&f)
            .unwrap_err()
            .to_string();
        assert!(e.contains("overrun") || e.contains("needs"), "{e}");
    }
}
