//! Any bytes as a force-plate CSV (plain and gzipped): an error or plates, never a panic.
#![no_main]
use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::text::forcecsv::{PlateGeometry, read};
use libfuzzer_sys::fuzz_target;
use std::io::Write;

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().unwrap();
    let g = PlateGeometry {
        corners_m: [[0.25, 0.25, 0.0], [-0.25, 0.25, 0.0], [-0.25, -0.25, 0.0], [0.25, -0.25, 0.0]],
        origin_m: [0.0, 0.0, 0.04],
    };
    for (name, bytes) in [("f.csv", data.to_vec()), ("f.csv.gz", data.to_vec())] {
        let p = dir.path().join(name);
        std::fs::File::create(&p).unwrap().write_all(&bytes).unwrap();
        for n in 1..=2 {
            let _ = read(&p, &vec![g; n], None, &AxisMap::IDENTITY);
        }
    }
});
