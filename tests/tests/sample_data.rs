//! The bundled synthetic sessions: `gaitlab sample-data` regenerates them byte for byte, and
//! every bundled session (synthetic and real) passes the loader.

use gaitlab_e2e::{gaitlab, sample_data};
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

fn files(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(
                    p.strip_prefix(root).unwrap().to_path_buf(),
                    fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

#[test]
fn sample_data_command_regenerates_the_committed_sessions_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("regen");
    let o = gaitlab(&["sample-data", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let generated = files(&out);
    assert!(!generated.is_empty());
    let committed = files(&sample_data().join("sessions"));
    // Every generated file is committed, byte-identical; the only committed files not generated
    // are the real OpenSim session's.
    for (p, bytes) in &generated {
        let c = committed
            .get(p)
            .unwrap_or_else(|| panic!("{} is generated but not committed", p.display()));
        assert!(
            c == bytes,
            "{} differs from the committed file",
            p.display()
        );
    }
    for p in committed.keys() {
        assert!(
            generated.contains_key(p) || p.starts_with("opensim_subject01"),
            "{} is committed but not generated",
            p.display()
        );
    }
}

#[test]
fn every_bundled_session_loads() {
    let dirs = gaitlab_ingest::session::discover_sessions(&[sample_data()]).unwrap();
    assert!(dirs.len() >= 4, "{dirs:?}");
    for d in dirs {
        gaitlab_ingest::session::load_session(&d).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn committed_sample_data_stays_under_25_mb() {
    let total: usize = files(&sample_data().join("sessions"))
        .values()
        .map(Vec::len)
        .sum();
    assert!(total < 25 * 1024 * 1024, "{total} bytes");
}
