//! Reading a 60 s treadmill C3D: two 6-component plates at 2000 Hz and 20 markers at 100 Hz
//! (7.7 MB as a float C3D), the size a gait lab's trial has.
//! `cargo bench -p gaitlab-ingest --bench c3d_read`; the file is written by our writer into a
//! temp dir first (also kept as $TMPDIR/gaitlab-bench-60s.c3d so ezc3d can read the same bytes;
//! docs/PERFORMANCE.md, docs/perf/c3d_vs_ezc3d.sh).

use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::trial::{ForcePlate, MarkerSet, PlateChannels, PlateType, TimeBase, Trial};
use std::path::PathBuf;
use std::sync::OnceLock;

fn main() {
    divan::main();
}

fn trial() -> Trial {
    let (analog_hz, point_hz, secs) = (2000.0, 100.0, 60.0);
    let n = (analog_hz * secs) as usize;
    let f = |k: usize, i: usize| ((i as f64) * 0.001 * (k + 1) as f64).sin() * 300.0 + k as f64;
    let plate = |p: usize| ForcePlate {
        label: format!("FP{}", p + 1),
        time: TimeBase {
            rate_hz: analog_hz,
            first_time_s: 0.0,
        },
        plate_type: PlateType::SixComponent,
        corners_m: [
            [1.8, 0.0, 0.5 * p as f64 + 0.5],
            [0.0, 0.0, 0.5 * p as f64 + 0.5],
            [0.0, 0.0, 0.5 * p as f64],
            [1.8, 0.0, 0.5 * p as f64],
        ],
        origin_m: [0.0, 0.0, 0.04],
        cop_polynomial: None,
        channels: PlateChannels {
            fx_n: (0..n).map(|i| f(0, i)).collect(),
            fy_n: (0..n).map(|i| f(1, i)).collect(),
            fz_n: (0..n).map(|i| f(2, i) + 400.0).collect(),
            mx_nm: (0..n).map(|i| f(3, i) * 0.1).collect(),
            my_nm: (0..n).map(|i| f(4, i) * 0.1).collect(),
            mz_nm: (0..n).map(|i| f(5, i) * 0.01).collect(),
        },
    };
    let frames = (point_hz * secs) as usize;
    Trial {
        plates: vec![plate(0), plate(1)],
        markers: Some(MarkerSet {
            time: TimeBase {
                rate_hz: point_hz,
                first_time_s: 0.0,
            },
            labels: (0..20).map(|m| format!("M{m:02}")).collect(),
            positions_m: (0..20)
                .map(|m| {
                    (0..frames)
                        .map(|i| {
                            [
                                0.01 * i as f64,
                                0.5 + 0.01 * m as f64,
                                (i as f64 * 0.01).cos(),
                            ]
                        })
                        .collect()
                })
                .collect(),
        }),
        ..Trial::default()
    }
}

fn file() -> &'static (PathBuf, usize) {
    static F: OnceLock<(PathBuf, usize)> = OnceLock::new();
    F.get_or_init(|| {
        let mut bytes = Vec::new();
        gaitlab_ingest::c3d::write(&trial(), &AxisMap::IDENTITY, &mut bytes).unwrap();
        let path = std::env::temp_dir().join("gaitlab-bench-60s.c3d");
        std::fs::write(&path, &bytes).unwrap();
        (path, bytes.len())
    })
}

#[divan::bench(sample_count = 20)]
fn read_60s_two_plates_20_markers(b: divan::Bencher) {
    let (path, len) = file();
    b.counter(divan::counter::BytesCount::new(*len))
        .bench(|| gaitlab_ingest::c3d::read(path, &AxisMap::IDENTITY).unwrap());
}
