//! Real third-party files through the text and MCAP readers (tests/data/text, tests/data/mcap;
//! see the PROVENANCE.md there). Golden values are copied from the files' own text, or from
//! the provenance notes, never from our own output.

use gaitlab_ingest::frame::AxisMap;
use gaitlab_ingest::mcap_io;
use gaitlab_ingest::text::{TextError, forcecsv, mot, trc};
use gaitlab_ingest::trial::{Side, TimeBase, Trial};
use std::io::Cursor;
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(rel)
}

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn opensim_trc_60hz_mm_to_m() {
    let m = trc::read(
        &data("text/opensim-core/subject01_walk1.trc"),
        &AxisMap::IDENTITY,
    )
    .unwrap();
    // Header: DataRate 60.00, NumFrames 151, NumMarkers 41, Units mm; Time column 0 … 2.5.
    assert_eq!(
        m.time,
        TimeBase {
            rate_hz: 60.0,
            first_time_s: 0.0
        }
    );
    assert_eq!((m.frames(), m.labels.len()), (151, 41));
    assert!((m.time.time_s(150) - 2.5).abs() < 1e-12);
    assert_eq!(
        (
            m.labels[0].as_str(),
            m.labels[15].as_str(),
            m.labels[40].as_str()
        ),
        ("R.ASIS", "R.Heel", "Top.Head")
    );
    // Line 7 (frame 1): R.ASIS 617.247620 1055.275020 170.781980 mm.
    assert!(close(
        m.positions_m[0][0],
        [0.61724762, 1.05527502, 0.17078198],
        1e-12
    ));
    // Line 82 (frame 76, t = 1.25): R.Heel 125.308950 110.851360 93.729260.
    assert!(close(
        m.positions_m[15][75],
        [0.12530895, 0.11085136, 0.09372926],
        1e-12
    ));
    // Line 157 (frame 151): Top.Head 614.139710 1776.270510 23.298670.
    assert!(close(
        m.positions_m[40][150],
        [0.61413971, 1.77627051, 0.02329867],
        1e-12
    ));
    assert!(
        m.positions_m
            .iter()
            .flatten()
            .flatten()
            .all(|x| x.is_finite()),
        "the file has no gaps"
    );

    // The same file read as if it were a Z-up file: lab = (X, Z, −Y).
    let zup = AxisMap {
        x: "+X".parse().unwrap(),
        y: "+Z".parse().unwrap(),
        z: "-Y".parse().unwrap(),
    };
    let z = trc::read(&data("text/opensim-core/subject01_walk1.trc"), &zup).unwrap();
    assert!(close(
        z.positions_m[0][0],
        [0.61724762, 0.17078198, -1.05527502],
        1e-12
    ));
}

#[test]
fn motion_analysis_trc_with_gaps_and_unnamed_trajectories() {
    // CRLF, NumMarkers 66 but 33 labels, blank fields for gaps (PROVENANCE: 45 % of the named
    // coordinates; 7306 of 487 × 33 marker samples counted from the file text).
    let m = trc::read(&data("text/BTKCore/Gait.trc"), &AxisMap::IDENTITY).unwrap();
    assert_eq!(
        m.time,
        TimeBase {
            rate_hz: 100.0,
            first_time_s: 0.0
        }
    );
    assert_eq!((m.frames(), m.labels.len()), (487, 33));
    let gaps = m
        .positions_m
        .iter()
        .flatten()
        .filter(|p| p.iter().all(|x| x.is_nan()))
        .count();
    assert_eq!(gaps, 7306);
    assert!(
        m.positions_m
            .iter()
            .flatten()
            .all(|p| p.iter().all(|x| x.is_nan()) || p.iter().all(|x| x.is_finite()))
    );
    // Line 207 (frame 201, t = 2.000): V.Sacral 1381.74072 −10.47078 917.37933 mm.
    assert_eq!(m.labels[9], "V.Sacral");
    assert!(close(
        m.positions_m[9][200],
        [1.38174072, -0.01047078, 0.91737933],
        1e-12
    ));
}

#[test]
fn opensim_mot_600hz_right_and_left() {
    let w = mot::read(
        &data("text/opensim-core/subject01_walk1_grf.mot"),
        &AxisMap::IDENTITY,
    )
    .unwrap();
    assert_eq!(w.len(), 2);
    let (r, l) = (&w[0], &w[1]);
    assert_eq!(
        (r.label.as_str(), r.side, l.label.as_str(), l.side),
        ("right", Some(Side::Right), "left", Some(Side::Left))
    );
    // 9009 rows from 0 to 15.0133 s printed to 0.1 ms: a 600 Hz clock (9008 / 600 = 15.01333 s).
    assert_eq!(
        r.time,
        TimeBase {
            rate_hz: 600.0,
            first_time_s: 0.0
        }
    );
    assert_eq!(l.time, r.time);
    assert_eq!(
        (r.grf_n.len(), l.cop_m.len(), l.free_moment_nm.len()),
        (9009, 9009, 9009)
    );
    assert!((r.time.time_s(9008) - 15.0133).abs() < 5e-5);
    // Line 7 (t = 0).
    assert!(close(
        r.grf_n[0],
        [101.5119767, 745.4661142, -47.44870554],
        1e-9
    ));
    assert!(close(r.cop_m[0], [0.37898285, -0.0075, 0.12774652], 1e-12));
    assert_eq!(
        (r.free_moment_nm[0], l.free_moment_nm[0]),
        (13.53783445, -0.75741936)
    );
    assert!(close(
        l.grf_n[0],
        [17.26938127, 20.49185173, -7.46930128],
        1e-9
    ));
    // Line 4507 (t = 7.5 = 4500 / 600).
    assert!(close(
        r.grf_n[4500],
        [28.74371043, 90.91845754, -0.99640396],
        1e-9
    ));
    assert!(close(
        r.cop_m[4500],
        [0.29149208, -0.0075, 0.13529704],
        1e-12
    ));
    assert!(close(
        l.grf_n[4500],
        [-97.95165998, 676.899989, 51.67755886],
        1e-9
    ));
    assert_eq!(
        (r.free_moment_nm[4500], l.free_moment_nm[4500]),
        (0.43151322, 7.55905883)
    );
    // Last line: the right foot is unloaded (force 0 0 0, CoP printed as 2.725 m): CoP undefined.
    assert!(r.cop_m[9008].iter().all(|x| x.is_nan()));
    assert!(close(
        l.cop_m[9008],
        [0.63018108, -0.0075, -0.09411578],
        1e-12
    ));
    assert_eq!(l.free_moment_nm[9008], -12.78746529);
    // 2938 rows have a zero right-foot force (counted with awk from the file text).
    assert_eq!(r.cop_m.iter().filter(|p| p[0].is_nan()).count(), 2938);
}

#[test]
fn amti_ascii_no_header_crlf_and_its_variants() {
    let geometry = [forcecsv::PlateGeometry {
        corners_m: [
            [0.2, 0.3, 0.0],
            [-0.2, 0.3, 0.0],
            [-0.2, -0.3, 0.0],
            [0.2, -0.3, 0.0],
        ],
        origin_m: [0.0, 0.0, 0.04],
    }];
    let path = data("text/BTKCore/Trial1-FxFyFzMxMyMz.asc");
    let p = forcecsv::read(&path, &geometry, None, &AxisMap::IDENTITY).unwrap();
    assert_eq!(p.len(), 1);
    let c = &p[0].channels;
    // 200 rows, 0 to 0.995 s: 200 Hz.
    assert_eq!(
        (p[0].time, c.len()),
        (
            TimeBase {
                rate_hz: 200.0,
                first_time_s: 0.0
            },
            200
        )
    );
    // Line 53: 0.260,79.524,-33.077,930.407,49.772,18.500,-4.907 (the first Fz peak, PROVENANCE).
    assert_eq!(
        (
            c.fx_n[52],
            c.fy_n[52],
            c.fz_n[52],
            c.mx_nm[52],
            c.my_nm[52],
            c.mz_nm[52]
        ),
        (79.524, -33.077, 930.407, 49.772, 18.5, -4.907)
    );
    assert_eq!(p[0].label, "1");

    // The same numbers re-exported with a semicolon, a header, moments in N·mm and gzip.
    let text = std::fs::read_to_string(&path).unwrap();
    let mut variant =
        String::from("Time (s);Fx (N);Fy (N);Fz (N);Mx (N.mm);My (N.mm);Mz (N.mm)\r\n");
    for line in text.lines() {
        let v: Vec<f64> = line.trim().split(',').map(|f| f.parse().unwrap()).collect();
        let row: Vec<String> = v
            .iter()
            .enumerate()
            .map(|(k, x)| {
                if k >= 4 {
                    format!("{}", x * 1000.0)
                } else {
                    format!("{x}")
                }
            })
            .collect();
        variant.push_str(&row.join(";"));
        variant.push_str("\r\n");
    }
    let dir = tempfile::tempdir().unwrap();
    let gz = dir.path().join("trial1.csv.gz");
    let mut enc = forcecsv::gzip_writer(std::fs::File::create(&gz).unwrap());
    std::io::Write::write_all(&mut enc, variant.as_bytes()).unwrap();
    enc.finish().unwrap();
    let q = forcecsv::read(&gz, &geometry, None, &AxisMap::IDENTITY).unwrap();
    assert_eq!(q[0].time, p[0].time);
    for (a, b) in q[0]
        .channels
        .mz_nm
        .iter()
        .zip(&c.mz_nm)
        .chain(q[0].channels.fz_n.iter().zip(&c.fz_n))
    {
        assert!((a - b).abs() < 1e-12, "{a} {b}");
    }

    // Two plates' geometry for a one-plate file without header: a typed error, not a guess.
    let e =
        forcecsv::read(&path, &[geometry[0], geometry[0]], None, &AxisMap::IDENTITY).unwrap_err();
    assert!(matches!(e, TextError::Syntax { line: 1, .. }), "{e}");
    assert!(e.to_string().contains("Trial1-FxFyFzMxMyMz.asc"), "{e}");
}

#[test]
fn foreign_mcap_lists_its_channels() {
    let path = data("mcap/compressed.mcap");
    let list = mcap_io::list_channels(&path).unwrap();
    let tf = list.iter().find(|c| c.topic == "/tf").unwrap();
    let diag = list.iter().find(|c| c.topic == "/diagnostics").unwrap();
    // PROVENANCE: /tf (tf2_msgs/TFMessage, 774 messages), /diagnostics (diagnostic_msgs/DiagnosticArray, 52).
    assert_eq!(
        (tf.message_count, tf.schema_name.as_deref()),
        (774, Some("tf2_msgs/TFMessage"))
    );
    assert_eq!(
        (diag.message_count, diag.schema_name.as_deref()),
        (52, Some("diagnostic_msgs/DiagnosticArray"))
    );
    assert_eq!(list.iter().map(|c| c.message_count).sum::<u64>(), 826);
    assert_eq!(tf.message_encoding, "ros1");
    let e = mcap_io::read(&path).unwrap_err();
    assert!(matches!(e, mcap_io::McapError::NotGaitlab { .. }), "{e}");
    assert!(e.to_string().contains("ros1"), "{e}");
}

#[test]
fn real_trial_through_mcap_is_bit_exact() {
    let markers = trc::read(
        &data("text/opensim-core/subject01_walk1.trc"),
        &AxisMap::IDENTITY,
    )
    .unwrap();
    let wrenches = mot::read(
        &data("text/opensim-core/subject01_walk1_grf.mot"),
        &AxisMap::IDENTITY,
    )
    .unwrap();
    let trial = Trial {
        markers: Some(markers),
        wrenches,
        ..Trial::default()
    };
    let mut out = Cursor::new(Vec::new());
    mcap_io::write(&trial, &mut out).unwrap();
    let bytes = out.into_inner();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("subject01.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let back = mcap_io::read(&path).unwrap();
    // Debug output distinguishes every f64 bit pattern (NaN aside, which stays NaN).
    assert_eq!(format!("{back:?}"), format!("{trial:?}"));
    // Batching keeps the file small: 9009 × 2 wrench samples and 151 marker frames.
    assert!(bytes.len() < 1_000_000, "{} bytes", bytes.len());
    eprintln!("subject01 trial as MCAP: {} bytes", bytes.len());
}

#[test]
fn cut_and_missing_real_files_are_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let full = std::fs::read(data("text/opensim-core/subject01_walk1_grf.mot")).unwrap();
    let cut = dir.path().join("cut.mot");
    std::fs::write(&cut, &full[..full.len() / 2]).unwrap();
    let e = mot::read(&cut, &AxisMap::IDENTITY).unwrap_err();
    // Cut inside a row: the last row is short (or, cut at a line end, fewer than datarows 9009).
    assert!(matches!(e, TextError::Truncated { .. }), "{e}");
    assert!(
        e.to_string()
            .starts_with(&format!("{}: truncated at line", cut.display())),
        "{e}"
    );

    let full = std::fs::read(data("text/opensim-core/subject01_walk1.trc")).unwrap();
    let cut = dir.path().join("cut.trc");
    std::fs::write(&cut, &full[..full.len() / 3]).unwrap();
    let e = trc::read(&cut, &AxisMap::IDENTITY).unwrap_err();
    assert!(matches!(e, TextError::Truncated { .. }), "{e}");

    let full = std::fs::read(data("mcap/compressed.mcap")).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &full[..full.len() - 100]).unwrap();
    let e = mcap_io::list_channels(&cut).unwrap_err();
    assert!(matches!(e, mcap_io::McapError::Truncated { .. }), "{e}");

    let e = trc::read(&dir.path().join("absent.trc"), &AxisMap::IDENTITY).unwrap_err();
    assert!(
        matches!(e, TextError::Io { .. }) && e.to_string().contains("absent.trc"),
        "{e}"
    );
    // A MOT handed to the TRC reader is the wrong format, not a panic.
    let e = trc::read(
        &data("text/opensim-core/subject01_walk1_grf.mot"),
        &AxisMap::IDENTITY,
    )
    .unwrap_err();
    assert!(matches!(e, TextError::WrongFormat { .. }), "{e}");
}

/// A small xorshift generator, so the mutation test needs no extra dependency and is repeatable.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Rng, base: &[u8]) -> Vec<u8> {
    let mut b = base.to_vec();
    for _ in 0..1 + rng.below(3) {
        let at = rng.below(b.len());
        match rng.below(5) {
            0 => b.truncate(at),
            1 => {
                let bit = 1 << rng.below(8);
                if at < b.len() {
                    b[at] ^= bit;
                }
            }
            2 => {
                let c = b"\t\n\r,;-.N e0"[rng.below(11)];
                b.insert(at, c);
            }
            3 => {
                if at < b.len() {
                    b.remove(at);
                }
            }
            _ => {
                let c = b"\t\n\r,;-.N e0"[rng.below(11)];
                if at < b.len() {
                    b[at] = c;
                }
            }
        }
        if b.is_empty() {
            break;
        }
    }
    b
}

#[test]
fn mutated_real_files_give_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let mot_text =
        std::fs::read_to_string(data("text/opensim-core/subject01_walk1_grf.mot")).unwrap();
    let short_mot: String = mot_text
        .lines()
        .take(40)
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        .replace("datarows 9009", "datarows 34");
    let geometry = [forcecsv::PlateGeometry {
        corners_m: [
            [0.2, 0.3, 0.0],
            [-0.2, 0.3, 0.0],
            [-0.2, -0.3, 0.0],
            [0.2, -0.3, 0.0],
        ],
        origin_m: [0.0; 3],
    }];
    let mut written = Cursor::new(Vec::new());
    let markers = trc::read(
        &data("text/opensim-core/subject01_walk1.trc"),
        &AxisMap::IDENTITY,
    )
    .unwrap();
    let small = gaitlab_ingest::trial::MarkerSet {
        time: markers.time,
        labels: markers.labels[..3].to_vec(),
        positions_m: markers.positions_m[..3]
            .iter()
            .map(|t| t[..20].to_vec())
            .collect(),
    };
    mcap_io::write(
        &Trial {
            markers: Some(small),
            ..Trial::default()
        },
        &mut written,
    )
    .unwrap();
    let bases: Vec<(&str, Vec<u8>)> = vec![
        (
            "trc",
            std::fs::read(data("text/opensim-core/subject01_walk1.trc")).unwrap()[..20_000]
                .to_vec(),
        ),
        ("mot", short_mot.into_bytes()),
        (
            "csv",
            std::fs::read(data("text/BTKCore/Trial1-FxFyFzMxMyMz.asc")).unwrap(),
        ),
        ("mcap", written.into_inner()),
        (
            "mcap",
            std::fs::read(data("mcap/compressed.mcap")).unwrap()[..60_000].to_vec(),
        ),
    ];
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let path = dir.path().join("m");
    for (kind, base) in &bases {
        for _ in 0..300 {
            let bytes = mutate(&mut rng, base);
            std::fs::write(&path, &bytes).unwrap();
            // Ok or Err are both fine; the point is that nothing panics.
            match *kind {
                "trc" => drop(trc::read(&path, &AxisMap::IDENTITY)),
                "mot" => drop(mot::read(&path, &AxisMap::IDENTITY)),
                "csv" => drop(forcecsv::read(&path, &geometry, None, &AxisMap::IDENTITY)),
                _ => {
                    drop(mcap_io::list_channels(&path));
                    drop(mcap_io::read(&path));
                }
            }
        }
    }
}
