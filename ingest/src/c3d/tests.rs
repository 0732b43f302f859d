//! Unit tests of the C3D reader and writer: exact round trips, processor and number formats,
//! long trials, many channels, units, analog scaling, events, and robustness against
//! truncated or corrupted bytes. Expected values are derived by hand from the format's rules
//! (C3D manual) or computed from the written file's own raw words, never by calling the reader
//! under test.

use super::bytes::Processor;
use super::params::Kind;
use super::writer::{Format, encode};
use super::*;
use crate::forceplate::channels_from_lab;
use crate::trial::{
    AnalogChannel, FileEvent, ForcePlate, MarkerSet, PlateChannels, PlateType, Side, TimeBase,
};

fn z_up() -> AxisMap {
    AxisMap {
        x: "+X".parse().unwrap(),
        y: "+Z".parse().unwrap(),
        z: "-Y".parse().unwrap(),
    }
}

const FRAMES: usize = 20;
const SPF: usize = 20;

fn plate(label: &str, cz: f64) -> ForcePlate {
    // A 1.6 m × 0.5 m belt plate, plate x = lab x, plate y = lab z, so plate z = lab −y (down),
    // with the sensor 40 mm below the surface and slightly off centre.
    let (cx, hx, hz) = (0.8, 0.8, 0.25);
    let mut p = ForcePlate {
        label: label.into(),
        time: TimeBase {
            rate_hz: 2000.0,
            first_time_s: 0.5,
        },
        plate_type: PlateType::SixComponent,
        corners_m: [
            [cx + hx, 0.0, cz + hz],
            [cx - hx, 0.0, cz + hz],
            [cx - hx, 0.0, cz - hz],
            [cx + hx, 0.0, cz - hz],
        ],
        origin_m: [0.001, -0.002, 0.04],
        cop_polynomial: None,
        channels: PlateChannels::default(),
    };
    let n = FRAMES * SPF;
    let grf: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            [
                30.0 * (i as f64 * 0.01).sin(),
                650.0 + i as f64 * 0.37,
                -12.0,
            ]
        })
        .collect();
    let cop: Vec<[f64; 3]> = (0..n)
        .map(|i| [0.4 + 0.001 * i as f64, 0.0, cz + 0.05])
        .collect();
    let tz: Vec<f64> = (0..n).map(|i| -1.5 + 0.003 * i as f64).collect();
    p.channels = channels_from_lab(&p, &grf, &cop, &tz).unwrap();
    p
}

fn sample_trial() -> Trial {
    let time = TimeBase {
        rate_hz: 100.0,
        first_time_s: 0.5,
    };
    let labels = vec!["LHEE".to_string(), "RHEE".to_string(), "SACR".to_string()];
    let positions_m = (0..3)
        .map(|k| {
            (0..FRAMES)
                .map(|f| {
                    if k == 1 && (3..7).contains(&f) {
                        [f64::NAN; 3]
                    } else {
                        [
                            0.123456789 + 0.1 * f as f64 + 0.01 * k as f64,
                            0.9 + 0.001 * k as f64,
                            0.2 - 0.3 * k as f64,
                        ]
                    }
                })
                .collect()
        })
        .collect();
    Trial {
        angles: Vec::new(),
        plates: vec![plate("left belt", -0.25), plate("right belt", 0.27)],
        wrenches: Vec::new(),
        markers: Some(MarkerSet {
            time,
            labels,
            positions_m,
        }),
        analogs: vec![AnalogChannel {
            label: "belt_speed".into(),
            unit: "m/s".into(),
            time: TimeBase {
                rate_hz: 2000.0,
                first_time_s: 0.5,
            },
            values: (0..FRAMES * SPF).map(|i| 1.2 + 0.001 * i as f64).collect(),
        }],
        events: vec![
            FileEvent {
                label: "Foot Strike".into(),
                side: Some(Side::Left),
                time_s: 0.61,
            },
            FileEvent {
                label: "Foot Off".into(),
                side: Some(Side::Right),
                time_s: 0.73,
            },
            FileEvent {
                label: "Trigger".into(),
                side: None,
                time_s: 75.25,
            },
        ],
    }
}

fn written(trial: &Trial) -> Vec<u8> {
    let mut out = Vec::new();
    write(trial, &z_up(), &mut out).unwrap();
    out
}

/// What the writer's f32 storage and the reader's scaling make of a lab position.
fn stored_position(v: [f64; 3]) -> [f64; 3] {
    let axes = z_up();
    let f = axes.to_file(v);
    axes.to_lab(f.map(|x| ((x * 1000.0) as f32) as f64 * 1e-3))
}

#[test]
fn round_trip_is_exact_to_the_f32_storage() {
    let t = sample_trial();
    let bytes = written(&t);
    let r = read_bytes(&bytes, "mem.c3d", &z_up()).unwrap();

    let (m, rm) = (t.markers.as_ref().unwrap(), r.markers.as_ref().unwrap());
    assert_eq!(rm.labels, m.labels);
    assert_eq!(rm.time, m.time);
    for (a, b) in m.positions_m.iter().zip(&rm.positions_m) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            if x[0].is_nan() {
                assert!(y.iter().all(|v| v.is_nan()), "gap must read back as NaN");
            } else {
                assert_eq!(*y, stored_position(*x));
                for k in 0..3 {
                    assert!((x[k] - y[k]).abs() < 1e-6, "within f32 mm precision");
                }
            }
        }
    }
    assert_eq!(r.plates.len(), 2);
    for (p, q) in t.plates.iter().zip(&r.plates) {
        assert_eq!(q.label, p.label);
        assert_eq!(q.time, p.time);
        assert_eq!(q.plate_type, PlateType::SixComponent);
        for c in 0..4 {
            assert_eq!(q.corners_m[c], stored_position(p.corners_m[c]));
        }
        for k in 0..3 {
            assert_eq!(
                q.origin_m[k],
                -((-p.origin_m[k] * 1000.0) as f32 as f64 * 1e-3) + 0.0
            );
        }
        let f = |v: &[f64]| v.iter().map(|&x| x as f32 as f64).collect::<Vec<_>>();
        // Moments are stored in N·mm with C3D's sign: file = f32(−1000 m), read = −file/1000.
        let mo = |v: &[f64]| {
            v.iter()
                .map(|&x| -(((-1000.0 * x) as f32) as f64 * 1e-3))
                .collect::<Vec<_>>()
        };
        assert_eq!(q.channels.fx_n, f(&p.channels.fx_n));
        assert_eq!(q.channels.fz_n, f(&p.channels.fz_n));
        assert_eq!(q.channels.mx_nm, mo(&p.channels.mx_nm));
        assert_eq!(q.channels.mz_nm, mo(&p.channels.mz_nm));
    }
    assert_eq!(r.analogs.len(), 1);
    assert_eq!(
        (r.analogs[0].label.as_str(), r.analogs[0].unit.as_str()),
        ("belt_speed", "m/s")
    );
    assert_eq!(r.analogs[0].time, t.analogs[0].time);
    assert_eq!(
        r.analogs[0].values,
        t.analogs[0]
            .values
            .iter()
            .map(|&x| x as f32 as f64)
            .collect::<Vec<_>>()
    );
    assert_eq!(r.events.len(), 3);
    assert_eq!(
        (r.events[0].label.as_str(), r.events[0].side),
        ("Foot Strike", Some(Side::Left))
    );
    assert_eq!(r.events[1].side, Some(Side::Right));
    assert_eq!(r.events[2].side, None);
    assert_eq!(r.events[0].time_s, 0.61f32 as f64);
    // 75.25 s is stored as 1 minute + 15.25 s (exact in f32).
    assert_eq!(r.events[2].time_s, 75.25);
}

#[test]
fn rewrite_is_byte_identical_and_deterministic() {
    let t = sample_trial();
    let a = written(&t);
    assert_eq!(a, written(&t));
    let r = read_bytes(&a, "mem.c3d", &z_up()).unwrap();
    assert_eq!(written(&r), a, "write(read(write(t))) == write(t)");
    assert_eq!(a.len() % 512, 0);
}

#[test]
fn header_and_parameters_hand_checked() {
    let t = sample_trial();
    let b = written(&t);
    let w = |n: usize| u16::from_le_bytes([b[2 * (n - 1)], b[2 * n - 1]]);
    assert_eq!((b[0], b[1]), (2, 0x50));
    assert_eq!(w(2), 3, "points");
    assert_eq!(
        w(3),
        13 * 20,
        "2 plates × 6 + belt speed, 20 samples per frame"
    );
    assert_eq!(
        (w(4), w(5)),
        (51, 70),
        "0.5 s at 100 Hz is frame 51; 20 frames"
    );
    assert_eq!(f32::from_le_bytes(b[12..16].try_into().unwrap()), -0.1);
    assert_eq!(w(10), 20);
    assert_eq!(f32::from_le_bytes(b[20..24].try_into().unwrap()), 100.0);
    assert_eq!(w(150), 12345);
    // Parameter section at block 2: processor byte 84 = Intel.
    assert_eq!(b[512 + 3], 84);
    let ds = w(9) as usize;
    // First frame, first marker: X = 0.123456789 m → 123.45679 mm as f32, residual 0.
    let d = (ds - 1) * 512;
    assert_eq!(
        f32::from_le_bytes(b[d..d + 4].try_into().unwrap()),
        123.456_79f32
    );
    assert_eq!(
        f32::from_le_bytes(b[d + 12..d + 16].try_into().unwrap()),
        0.0
    );
    // Frame 3, marker 2 is a gap: residual word −1.
    let frame = (3 * 4 + 13 * 20) * 4;
    let g = d + 3 * frame + 16 + 12;
    assert_eq!(f32::from_le_bytes(b[g..g + 4].try_into().unwrap()), -1.0);
    let l = reader::layout(&b, "mem").unwrap();
    assert_eq!(
        l.params.strings("ANALOG", "UNITS").unwrap()[..4],
        ["N", "N", "N", "Nmm"]
    );
    assert_eq!(
        l.params.counts("TRIAL", "ACTUAL_START_FIELD").unwrap(),
        vec![51, 0]
    );
    assert_eq!(
        l.params.strings("EVENT", "CONTEXTS").unwrap(),
        vec!["Left", "Right", "General"]
    );
    assert_eq!(
        l.params.floats("EVENT", "TIMES").unwrap()[4..6],
        [1.0, 15.25]
    );
    assert_eq!(
        l.params.ints("FORCE_PLATFORM", "CHANNEL").unwrap(),
        (1..=12).collect::<Vec<i64>>()
    );
    // ORIGIN = centre relative to sensor = −origin_m, in mm (z < 0: the C3D manual's sign).
    assert_eq!(
        l.params.floats("FORCE_PLATFORM", "ORIGIN").unwrap()[..3],
        [-1.0f32 as f64, 2.0, -40.0]
    );
}

/// Equal values everywhere, NaN equal to NaN (VAX has no −0, so ±0 compare equal as numbers).
fn assert_same(a: &Trial, b: &Trial) {
    let same = |x: f64, y: f64| x == y || (x.is_nan() && y.is_nan());
    let (ma, mb) = (a.markers.as_ref().unwrap(), b.markers.as_ref().unwrap());
    assert_eq!((&ma.labels, ma.time), (&mb.labels, mb.time));
    for (x, y) in ma
        .positions_m
        .iter()
        .flatten()
        .zip(mb.positions_m.iter().flatten())
    {
        assert!((0..3).all(|k| same(x[k], y[k])), "{x:?} vs {y:?}");
    }
    assert_eq!(a.plates.len(), b.plates.len());
    for (p, q) in a.plates.iter().zip(&b.plates) {
        assert_eq!(
            (&p.label, p.time, p.corners_m, p.origin_m),
            (&q.label, q.time, q.corners_m, q.origin_m)
        );
        assert_eq!(p.channels, q.channels);
    }
    assert_eq!(a.analogs, b.analogs);
    assert_eq!(a.events, b.events);
}

#[test]
fn dec_and_mips_processors_and_integer_data() {
    let t = sample_trial();
    let intel = read_bytes(&written(&t), "intel", &z_up()).unwrap();
    for proc_ in [Processor::Dec, Processor::Mips] {
        let b = encode(&t, &z_up(), Format::Float, proc_).unwrap();
        assert_eq!(b[512 + 3], proc_.to_byte());
        let r = read_bytes(&b, "p", &z_up()).unwrap();
        assert_same(&r, &intel);
    }
    for proc_ in [Processor::Intel, Processor::Dec, Processor::Mips] {
        let b = encode(&t, &z_up(), Format::Int, proc_).unwrap();
        let l = reader::layout(&b, "i").unwrap();
        assert!(!l.float);
        let r = read_bytes(&b, "i", &z_up()).unwrap();
        // Integer words lose at most half a scale step: point scale = max |coordinate| / 32000.
        let step_m = l.point_scale * 1e-3;
        let (m, rm) = (t.markers.as_ref().unwrap(), r.markers.as_ref().unwrap());
        for (a, b) in m
            .positions_m
            .iter()
            .flatten()
            .zip(rm.positions_m.iter().flatten())
        {
            if a[0].is_nan() {
                assert!(b[0].is_nan());
            } else {
                for k in 0..3 {
                    assert!((a[k] - b[k]).abs() <= 0.5 * step_m + 1e-12, "{proc_:?}");
                }
            }
        }
        for (p, q) in t.plates.iter().zip(&r.plates) {
            let max = p.channels.fz_n.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
            for (a, b) in p.channels.fz_n.iter().zip(&q.channels.fz_n) {
                assert!((a - b).abs() <= 0.5 * max / 32000.0 * 1.0001);
            }
        }
        assert_eq!(r.events, intel.events);
    }
}

#[test]
fn long_trial_past_65535_frames_and_late_first_frame() {
    // 70 000 frames at 100 Hz from t = 700 s (frame 70 001): neither fits a 16-bit header word.
    let n = 70_000;
    let t = Trial {
        markers: Some(MarkerSet {
            time: TimeBase {
                rate_hz: 100.0,
                first_time_s: 700.0,
            },
            labels: vec!["M".into()],
            positions_m: vec![(0..n).map(|f| [f as f64 * 1e-3, 1.0, 0.0]).collect()],
        }),
        ..Trial::default()
    };
    let b = written(&t);
    let w = |k: usize| u16::from_le_bytes([b[2 * (k - 1)], b[2 * k - 1]]);
    assert_eq!((w(4), w(5)), (65535, 65535), "header words saturate");
    let l = reader::layout(&b, "long").unwrap();
    // 70 001 = 4465 + 65536 · 1; 140 000 = 8928 + 65536 · 2.
    assert_eq!(
        l.params.counts("TRIAL", "ACTUAL_START_FIELD").unwrap(),
        vec![4465, 1]
    );
    assert_eq!(
        l.params.counts("TRIAL", "ACTUAL_END_FIELD").unwrap(),
        vec![8928, 2]
    );
    let r = read_bytes(&b, "long", &z_up()).unwrap();
    let m = r.markers.unwrap();
    assert_eq!(m.frames(), n);
    assert_eq!(m.time.first_time_s, 700.0);
    assert_eq!(
        m.positions_m[0][n - 1],
        stored_position([(n - 1) as f64 * 1e-3, 1.0, 0.0])
    );
}

#[test]
fn more_than_255_channels_split_labels_and_duplicates_kept() {
    let time = TimeBase {
        rate_hz: 100.0,
        first_time_s: 0.0,
    };
    let analogs: Vec<AnalogChannel> = (0..300)
        .map(|i| AnalogChannel {
            label: format!("EMG{i}"),
            unit: "V".into(),
            time,
            values: vec![i as f64, -(i as f64)],
        })
        .collect();
    let t = Trial {
        markers: Some(MarkerSet {
            time,
            labels: vec!["A".into(), "A".into()],
            positions_m: vec![vec![[0.1, 0.2, 0.3]; 2], vec![[0.4, 0.5, 0.6]; 2]],
        }),
        analogs,
        ..Trial::default()
    };
    let b = written(&t);
    let l = reader::layout(&b, "many").unwrap();
    assert_eq!(l.params.strings("ANALOG", "LABELS").unwrap().len(), 255);
    assert_eq!(l.params.strings("ANALOG", "LABELS2").unwrap().len(), 45);
    assert_eq!(l.params.floats("ANALOG", "SCALE2").unwrap().len(), 45);
    let r = read_bytes(&b, "many", &z_up()).unwrap();
    assert_eq!(r.analogs.len(), 300);
    assert_eq!(r.analogs[299].label, "EMG299");
    assert_eq!(r.analogs[299].values, vec![299.0, -299.0]);
    let m = r.markers.unwrap();
    assert_eq!(
        m.labels,
        vec!["A", "A"],
        "duplicate labels are kept in file order, not renamed"
    );
    assert_eq!(m.positions_m[1][0], stored_position([0.4, 0.5, 0.6]));
}

#[test]
fn files_without_points_or_without_analog() {
    let mut t = sample_trial();
    t.markers = None;
    let r = read_bytes(&written(&t), "nopoints", &z_up()).unwrap();
    assert!(r.markers.is_none());
    assert_eq!(r.plates.len(), 2);
    assert_eq!(
        r.plates[0].time,
        TimeBase {
            rate_hz: 2000.0,
            first_time_s: 0.5
        }
    );
    assert_eq!(r.plates[0].channels.len(), FRAMES * SPF);

    let mut t = sample_trial();
    t.plates.clear();
    t.analogs.clear();
    let b = written(&t);
    let info = info_bytes(&b, "noanalog").unwrap();
    assert_eq!(
        (info.analog_labels.len(), info.analog_samples_per_frame),
        (0, 0)
    );
    let r = read_bytes(&b, "noanalog", &z_up()).unwrap();
    assert!(r.plates.is_empty() && r.analogs.is_empty());
    assert_eq!(r.markers.unwrap().frames(), FRAMES);
}

/// Byte offset of a parameter's data, from its record: name length, id, name, offset word,
/// type, dimension count, dimensions.
fn data_at(b: &[u8], group: &str, name: &str) -> (usize, Kind) {
    let l = reader::layout(b, "patch").unwrap();
    let p = l.params.get(group, name).unwrap();
    (p.offset + 2 + p.name.len() + 2 + 2 + p.dims.len(), p.kind)
}

#[test]
fn point_units_m_and_cm() {
    let t = sample_trial();
    let b = written(&t);
    let mm = read_bytes(&b, "mm", &z_up()).unwrap().markers.unwrap();
    let (at, kind) = data_at(&b, "POINT", "UNITS");
    assert_eq!((kind, &b[at..at + 2]), (Kind::Char, &b"mm"[..]));
    for (units, factor) in [(b"m ", 1000.0), (b"cm", 10.0)] {
        let mut p = b.clone();
        p[at..at + 2].copy_from_slice(units);
        let m = read_bytes(&p, "units", &z_up()).unwrap().markers.unwrap();
        let (a, c) = (mm.positions_m[0][5], m.positions_m[0][5]);
        for k in 0..3 {
            assert!(
                (c[k] - factor * a[k]).abs() < 1e-9 * factor.max(1.0),
                "{units:?}"
            );
        }
    }
    let mut p = b.clone();
    p[at..at + 2].copy_from_slice(b"in");
    let e = read_bytes(&p, "inches.c3d", &z_up())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("inches.c3d") && e.contains("POINT:UNITS") && e.contains("\"in\""),
        "{e}"
    );
}

#[test]
fn analog_offset_scale_and_gen_scale_are_applied_exactly() {
    // Integer data: value = (raw − OFFSET) · SCALE · GEN_SCALE.
    let mut t = sample_trial();
    t.plates.clear();
    t.markers = None;
    let mut b = encode(&t, &z_up(), Format::Int, Processor::Intel).unwrap();
    let (off_at, _) = data_at(&b, "ANALOG", "OFFSET");
    b[off_at..off_at + 2].copy_from_slice(&100i16.to_le_bytes());
    let (gen_at, _) = data_at(&b, "ANALOG", "GEN_SCALE");
    b[gen_at..gen_at + 4].copy_from_slice(&2.5f32.to_le_bytes());
    let (sc_at, _) = data_at(&b, "ANALOG", "SCALE");
    let scale = f32::from_le_bytes(b[sc_at..sc_at + 4].try_into().unwrap()) as f64;
    let ds = u16::from_le_bytes([b[16], b[17]]) as usize;
    let r = read_bytes(&b, "scaled", &z_up()).unwrap();
    let v = &r.analogs[0].values;
    for s in [0, 1, 7, FRAMES * SPF - 1] {
        // One channel, no points: sample s is the s-th 16-bit word of the data section.
        let at = (ds - 1) * 512 + 2 * s;
        let raw = i16::from_le_bytes([b[at], b[at + 1]]) as f64;
        assert_eq!(v[s], (raw - 100.0) * scale * 2.5);
    }
    // And the unpatched value is within a scale step of the written one.
    assert!(((v[0] / 2.5 + 100.0 * scale) - 1.2).abs() <= scale);
}

#[test]
fn header_events_are_read_when_there_is_no_event_group() {
    let mut t = sample_trial();
    t.events.clear();
    let mut b = written(&t);
    b[300..302].copy_from_slice(&2u16.to_le_bytes());
    b[304..308].copy_from_slice(&0.75f32.to_le_bytes());
    b[308..312].copy_from_slice(&1.5f32.to_le_bytes());
    b[396..404].copy_from_slice(b"RHS LTO ");
    let r = read_bytes(&b, "hdr", &z_up()).unwrap();
    assert_eq!(
        r.events,
        vec![
            FileEvent {
                label: "RHS".into(),
                side: None,
                time_s: 0.75
            },
            FileEvent {
                label: "LTO".into(),
                side: None,
                time_s: 1.5
            },
        ]
    );
}

#[test]
fn writer_rejects_what_c3d_cannot_hold() {
    let axes = z_up();
    let err = |t: &Trial| write(t, &axes, &mut Vec::new()).unwrap_err().to_string();
    let mut t = sample_trial();
    t.analogs[0].time.rate_hz = 1500.0;
    assert!(err(&t).contains("share the clock"), "{}", err(&t));
    let mut t = sample_trial();
    for p in &mut t.plates {
        p.time.rate_hz = 250.0;
    }
    t.analogs.clear();
    for p in &mut t.plates {
        p.channels = PlateChannels {
            fx_n: vec![0.0; 50],
            fy_n: vec![0.0; 50],
            fz_n: vec![0.0; 50],
            mx_nm: vec![0.0; 50],
            my_nm: vec![0.0; 50],
            mz_nm: vec![0.0; 50],
        };
    }
    assert!(err(&t).contains("integer multiple"), "{}", err(&t));
    let mut t = sample_trial();
    t.markers.as_mut().unwrap().time.first_time_s = 0.4;
    assert!(err(&t).contains("start"), "{}", err(&t));
    let mut t = sample_trial();
    t.plates[0].origin_m[2] = -0.01;
    assert!(err(&t).contains("origin_m"), "{}", err(&t));
    let mut t = sample_trial();
    t.markers.as_mut().unwrap().time.first_time_s = 0.505;
    t.plates.clear();
    t.analogs.clear();
    assert!(err(&t).contains("whole number of frames"), "{}", err(&t));
}

#[test]
fn empty_and_garbage_input_are_errors_naming_the_file() {
    let e = read_bytes(&[], "empty.c3d", &z_up()).unwrap_err();
    assert!(
        e.to_string().contains("empty.c3d") && e.to_string().contains("empty file"),
        "{e}"
    );
    let e = read_bytes(&[0u8; 512], "zeros.c3d", &z_up()).unwrap_err();
    assert_eq!(e.offset(), Some(1));
    assert!(e.to_string().contains("0x50"), "{e}");
    let e = read_bytes(b"hello, world", "text.c3d", &z_up()).unwrap_err();
    assert!(e.to_string().contains("text.c3d"));
    // A header that claims 65535 points × 65535 frames is refused before any allocation.
    let mut b = written(&sample_trial());
    b[2..4].copy_from_slice(&65535u16.to_le_bytes());
    b[8..10].copy_from_slice(&65535u16.to_le_bytes());
    let e = read_bytes(&b, "huge.c3d", &z_up()).unwrap_err();
    assert!(
        e.to_string().contains("POINT:LABELS") || e.to_string().contains("data section"),
        "{e}"
    );
}

#[test]
fn truncated_and_corrupted_files_never_panic() {
    let b = written(&sample_trial());
    let l = reader::layout(&b, "ok").unwrap();
    let data_end = l.data_offset + l.frames * l.frame_bytes;
    for cut in 0..b.len() {
        let r = read_bytes(&b[..cut], "cut.c3d", &z_up());
        if cut < data_end {
            let e = r.expect_err("a file cut before the end of its data is an error");
            assert!(e.to_string().starts_with("cut.c3d: at byte "), "{e}");
        }
    }
    // Every byte of the header and parameter section set to a few hostile values, then random
    // flips (xorshift, fixed seed) all over the file.
    let mut m = b.clone();
    for i in 0..l.data_offset {
        // 1, 2, 4 and 0xff (−1) are also the parameter type codes; 0xfe a negative length.
        for v in [0x00, 0xff, 0x80, 0x7f, 0x01, 0x02, 0x04, 0xfe] {
            let old = m[i];
            m[i] = v;
            let _ = read_bytes(&m, "flip.c3d", &z_up());
            let _ = info_bytes(&m, "flip.c3d");
            m[i] = old;
        }
    }
    // 32-bit frame fields at their extremes: refused by the data-size check, no overflow.
    let (at, _) = data_at(&b, "TRIAL", "ACTUAL_END_FIELD");
    let mut m = b.clone();
    m[at..at + 4].copy_from_slice(&[0xff; 4]);
    m[8..10].copy_from_slice(&65535u16.to_le_bytes());
    let e = read_bytes(&m, "end.c3d", &z_up()).unwrap_err().to_string();
    assert!(e.contains("data section"), "{e}");
    let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
    for _ in 0..3000 {
        let mut m = b.clone();
        for _ in 0..4 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let i = (s % m.len() as u64) as usize;
            m[i] ^= (s >> 32) as u8 | 1;
        }
        let _ = read_bytes(&m, "rand.c3d", &z_up());
    }
}

/// A minimal Intel float C3D built directly from the parameter encoder: no points, one analog
/// sample per frame at 100 Hz (SCALE 1, OFFSET 0, GEN_SCALE 1), `frames[f][c]` the raw value of
/// channel c in frame f, and the given FORCE_PLATFORM parameters.
fn build_plate_file(
    frames: &[Vec<f32>],
    units: &[&str],
    fp: Vec<(String, super::params::Value, String)>,
) -> Vec<u8> {
    use super::params::{GroupOut, Value, encode as enc};
    let n = units.len();
    let s = |v: &[&str]| Value::Strings {
        values: v.iter().map(|x| x.to_string()).collect(),
        scalar: false,
    };
    let f1 = |v: f32| Value::Floats {
        values: vec![v],
        dims: vec![],
    };
    let i1 = |v: i16| Value::Ints {
        values: vec![v],
        dims: vec![],
    };
    let p = |name: &str, v: Value| (name.to_string(), v, String::new());
    let labels: Vec<String> = (1..=n).map(|k| format!("ch{k}")).collect();
    let label_refs: Vec<&str> = labels.iter().map(String::as_str).collect();
    let groups = |ds: i16| {
        vec![
            GroupOut {
                id: 1,
                name: "POINT",
                description: "",
                params: vec![
                    p("USED", i1(0)),
                    p("SCALE", f1(-1.0)),
                    p("RATE", f1(100.0)),
                    p("DATA_START", i1(ds)),
                    p("UNITS", s(&["mm"])),
                ],
            },
            GroupOut {
                id: 2,
                name: "ANALOG",
                description: "",
                params: vec![
                    p("USED", i1(n as i16)),
                    p("LABELS", s(&label_refs)),
                    p("UNITS", s(units)),
                    p(
                        "SCALE",
                        Value::Floats {
                            values: vec![1.0; n],
                            dims: vec![n],
                        },
                    ),
                    p(
                        "OFFSET",
                        Value::Ints {
                            values: vec![0; n],
                            dims: vec![n],
                        },
                    ),
                    p("GEN_SCALE", f1(1.0)),
                    p("RATE", f1(100.0)),
                ],
            },
            GroupOut {
                id: 3,
                name: "FORCE_PLATFORM",
                description: "",
                params: fp.clone(),
            },
        ]
    };
    let blocks = enc(Processor::Intel, &groups(0)).unwrap().len() / 512;
    let ds = 2 + blocks as u16;
    let params = enc(Processor::Intel, &groups(ds as i16)).unwrap();
    let h = header::Header {
        param_block: 2,
        points: 0,
        analog_per_frame: n as u16,
        first_frame: 1,
        last_frame: frames.len() as u16,
        max_gap: 0,
        scale: -1.0,
        data_start: ds,
        analog_samples_per_frame: 1,
        frame_rate: 100.0,
        events: Vec::new(),
    };
    let mut out = h.encode(Processor::Intel).to_vec();
    out.extend_from_slice(&params);
    for fr in frames {
        for v in fr {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Corners (mm, Z-up file) of a 600 × 400 mm plate centred at (300, −200, 0) whose axes are
/// x = +X, y = −Y, z = −Z (down): c1 − c2 ∥ +X, c2 − c3 ∥ −Y.
fn plate_corners_mm() -> super::params::Value {
    super::params::Value::Floats {
        values: vec![
            600.0, -400.0, 0.0, 0.0, -400.0, 0.0, 0.0, 0.0, 0.0, 600.0, 0.0, 0.0,
        ],
        dims: vec![3, 4, 1],
    }
}

#[test]
fn kistler_type3_hand_derived_from_statics() {
    use super::params::Value;
    // The subject pushes the plate (action, plate axes) with f = (40, −30, 800) N at the surface
    // point (0.1, −0.05) m from the centre, plus a free torque of 0.5 N·m about plate z. The
    // surface lies az0 = −52 mm above the sensor plane, so about the sensor-plane centre
    // M = r × f + (0, 0, 0.5) with r = (0.1, −0.05, −0.052).
    let (a, b) = (0.21, 0.35);
    let f = [40.0, -30.0, 800.0];
    let r = [0.1, -0.05, -0.052];
    let m = [
        r[1] * f[2] - r[2] * f[1],
        r[2] * f[0] - r[0] * f[2],
        r[0] * f[1] - r[1] * f[0] + 0.5,
    ];
    // Sensors 1..4 at (a, b), (−a, b), (−a, −b), (a, −b) (Kistler's layout). Vertical loads from
    // ΣFz, Mx = Σ y_i fz_i, My = −Σ x_i fz_i and the free combination fz1 − fz2 + fz3 − fz4 = 0.
    let (s, ax, ay) = (f[2], m[0] / b, -m[1] / a);
    let fz = [
        (s + ax + ay) / 4.0,
        (s + ax - ay) / 4.0,
        (s - ax - ay) / 4.0,
        (s - ax + ay) / 4.0,
    ];
    // Shear: fx12 at y = +b, fx34 at y = −b, fy14 at x = +a, fy23 at x = −a;
    // Mz = b (fx34 − fx12) + a (fy14 − fy23).
    let (fx12, fx34) = (25.0, 15.0);
    let dy = (m[2] - b * (fx34 - fx12)) / a;
    let (fy14, fy23) = ((f[1] + dy) / 2.0, (f[1] - dy) / 2.0);
    // The file stores the plate's reaction (minus the action), in N.
    let action = [fx12, fx34, fy14, fy23, fz[0], fz[1], fz[2], fz[3]];
    let raw: Vec<f32> = action.iter().map(|&v| -(v as f32)).collect();
    let fp = vec![
        (
            "USED".into(),
            Value::Ints {
                values: vec![1],
                dims: vec![],
            },
            String::new(),
        ),
        (
            "TYPE".into(),
            Value::Ints {
                values: vec![3],
                dims: vec![1],
            },
            String::new(),
        ),
        ("CORNERS".into(), plate_corners_mm(), String::new()),
        (
            "ORIGIN".into(),
            Value::Floats {
                values: vec![210.0, 350.0, -52.0],
                dims: vec![3, 1],
            },
            String::new(),
        ),
        (
            "CHANNEL".into(),
            Value::Ints {
                values: (1..=8).collect(),
                dims: vec![8, 1],
            },
            String::new(),
        ),
    ];
    let bytes = build_plate_file(&[raw.clone(), raw], &["N"; 8], fp);
    let t = read_bytes(&bytes, "kistler", &z_up()).unwrap();
    let p = &t.plates[0];
    assert_eq!(p.plate_type, PlateType::Kistler8);
    assert!((p.origin_m[2] - 0.052).abs() < 1e-12);
    let w = crate::forceplate::lab_wrench(p, 20.0).unwrap()[0];
    // Hand: plate (x, y, z) = file (X, −Y, −Z); lab = (X, Z, −Y). Centre (300, −200, 0) mm.
    // CoP = centre + (100, −(−50), 0) mm = file (400, −150, 0) → lab (0.4, 0, 0.15).
    // GRF on the body = −action: file (−40, −30, 800) → lab (−40, 800, 30).
    // Free moment on the body about lab up (file +Z = plate −z): +0.5 N·m.
    let tol = 1e-4;
    for (got, want) in w.cop_m.iter().zip([0.4, 0.0, 0.15]) {
        assert!((got - want).abs() < 1e-6, "cop {:?}", w.cop_m);
    }
    for (got, want) in w.grf_n.iter().zip([-40.0, 800.0, 30.0]) {
        assert!((got - want).abs() < tol, "grf {:?}", w.grf_n);
    }
    assert!(
        (w.free_moment_nm - 0.5).abs() < 1e-3,
        "{}",
        w.free_moment_nm
    );
}

#[test]
fn type4_cal_matrix_is_column_major_and_origin_sign_normalised() {
    use super::params::Value;
    // CAL_MATRIX dims (6, 6, 1), first index fastest: element (row i, column j) at 6 j + i.
    // Identity plus output 0 (Fx) = v0 + 2 v1: (0, 1) is at index 6.
    let mut cal = vec![0.0f32; 36];
    for i in 0..6 {
        cal[7 * i] = 1.0;
    }
    cal[6] = 2.0;
    let fp = vec![
        (
            "USED".into(),
            Value::Ints {
                values: vec![1],
                dims: vec![],
            },
            String::new(),
        ),
        (
            "TYPE".into(),
            Value::Ints {
                values: vec![4],
                dims: vec![1],
            },
            String::new(),
        ),
        ("CORNERS".into(), plate_corners_mm(), String::new()),
        // Positive z: negated whole (ezc3d), so the sensor is 40 mm below the centre.
        (
            "ORIGIN".into(),
            Value::Floats {
                values: vec![1.0, 2.0, 40.0],
                dims: vec![3, 1],
            },
            String::new(),
        ),
        (
            "CHANNEL".into(),
            Value::Ints {
                values: (1..=6).collect(),
                dims: vec![6, 1],
            },
            String::new(),
        ),
        (
            "CAL_MATRIX".into(),
            Value::Floats {
                values: cal,
                dims: vec![6, 6, 1],
            },
            String::new(),
        ),
    ];
    // Raw reaction channels; the matrix outputs N and N·mm (POINT:UNITS mm).
    let raw = vec![10.0, 5.0, -700.0, 1000.0, 2000.0, 3000.0];
    let bytes = build_plate_file(&[raw], &["V"; 6], fp);
    let t = read_bytes(&bytes, "type4", &z_up()).unwrap();
    let p = &t.plates[0];
    assert_eq!(p.plate_type, PlateType::Calibrated6);
    assert_eq!(p.origin_m, [0.001, 0.002, 0.04]);
    // Action on the plate = −(CAL · raw): Fx = −(10 + 2·5) = −20; moments N·mm → N·m.
    let c = &p.channels;
    assert_eq!([c.fx_n[0], c.fy_n[0], c.fz_n[0]], [-20.0, -5.0, 700.0]);
    assert_eq!([c.mx_nm[0], c.my_nm[0], c.mz_nm[0]], [-1.0, -2.0, -3.0]);
}

#[test]
fn utf8_labels_and_units_round_trip() {
    let time = TimeBase {
        rate_hz: 50.0,
        first_time_s: 0.0,
    };
    let t = Trial {
        markers: Some(MarkerSet {
            time,
            labels: vec!["Fuß".into(), "Knie".into()],
            positions_m: vec![vec![[0.1, 0.2, 0.3]]; 2],
        }),
        analogs: vec![AnalogChannel {
            label: "Drehmoment".into(),
            unit: "N·m".into(),
            time,
            values: vec![2.5],
        }],
        ..Trial::default()
    };
    let r = read_bytes(&written(&t), "utf8", &z_up()).unwrap();
    assert_eq!(r.markers.unwrap().labels, vec!["Fuß", "Knie"]);
    assert_eq!(r.analogs[0].unit, "N·m");
    // Bytes that are not UTF-8 (e.g. Latin-1 0xDF for ß, as older writers store it) are kept as
    // Latin-1 code points.
    let mut b = written(&t);
    let (at, _) = data_at(&b, "POINT", "LABELS");
    // "Fuß " (ß is two bytes in UTF-8) → "Fu\xDF" + two spaces, the same four bytes.
    b[at..at + 4].copy_from_slice(&[b'F', b'u', 0xDF, b' ']);
    let r = read_bytes(&b, "latin1", &z_up()).unwrap();
    assert_eq!(r.markers.unwrap().labels[0], "Fuß");
}

#[test]
fn unsigned_integer_analog_with_unsigned_offsets() {
    use super::params::{GroupOut, Value, encode as enc};
    // A 12-bit-style unsigned converter: raw 40000 with OFFSET 32768 (stored in an int16 word as
    // its bit pattern), SCALE 0.5 V per count, GEN_SCALE 2: (40000 − 32768) · 0.5 · 2 = 7232.
    let p = |name: &str, v: Value| (name.to_string(), v, String::new());
    let groups = |ds: i16| {
        vec![
            GroupOut {
                id: 1,
                name: "POINT",
                description: "",
                params: vec![
                    p(
                        "USED",
                        Value::Ints {
                            values: vec![0],
                            dims: vec![],
                        },
                    ),
                    p(
                        "DATA_START",
                        Value::Ints {
                            values: vec![ds],
                            dims: vec![],
                        },
                    ),
                ],
            },
            GroupOut {
                id: 2,
                name: "ANALOG",
                description: "",
                params: vec![
                    p(
                        "LABELS",
                        Value::Strings {
                            values: vec!["EMG".into()],
                            scalar: false,
                        },
                    ),
                    p(
                        "SCALE",
                        Value::Floats {
                            values: vec![0.5],
                            dims: vec![1],
                        },
                    ),
                    p(
                        "OFFSET",
                        Value::Ints {
                            values: vec![32768u16 as i16],
                            dims: vec![1],
                        },
                    ),
                    p(
                        "GEN_SCALE",
                        Value::Floats {
                            values: vec![2.0],
                            dims: vec![],
                        },
                    ),
                    p(
                        "FORMAT",
                        Value::Strings {
                            values: vec!["UNSIGNED".into()],
                            scalar: true,
                        },
                    ),
                ],
            },
        ]
    };
    let blocks = enc(Processor::Intel, &groups(0)).unwrap().len() / 512;
    let ds = 2 + blocks as u16;
    let h = header::Header {
        param_block: 2,
        points: 0,
        analog_per_frame: 2,
        first_frame: 1,
        last_frame: 1,
        max_gap: 0,
        scale: 1.0, // positive: integer data
        data_start: ds,
        analog_samples_per_frame: 2,
        frame_rate: 50.0,
        events: Vec::new(),
    };
    let mut b = h.encode(Processor::Intel).to_vec();
    b.extend_from_slice(&enc(Processor::Intel, &groups(ds as i16)).unwrap());
    b.extend_from_slice(&40000u16.to_le_bytes());
    b.extend_from_slice(&0u16.to_le_bytes());
    let r = read_bytes(&b, "unsigned", &z_up()).unwrap();
    assert!(r.markers.is_none());
    assert_eq!(
        r.analogs[0].time,
        TimeBase {
            rate_hz: 100.0,
            first_time_s: 0.0
        }
    );
    assert_eq!(r.analogs[0].values, vec![7232.0, -32768.0]);
}

#[test]
fn a_stale_last_offset_past_the_declared_section_ends_the_chain() {
    // Some writers leave a non-zero offset in the last record. If it points past the blocks the
    // section declares (here into the data), the parameters already read are kept.
    let t = sample_trial();
    let mut b = written(&t);
    let l = reader::layout(&b, "ok").unwrap();
    let last = l.params.get("MANUFACTURER", "VERSION_LABEL").unwrap();
    let off_pos = last.offset + 2 + last.name.len();
    assert_eq!(
        &b[off_pos..off_pos + 2],
        &[0, 0],
        "the writer ends the chain with offset 0"
    );
    let next = (l.data_offset + 5 - off_pos) as u16;
    b[off_pos..off_pos + 2].copy_from_slice(&next.to_le_bytes());
    let r = read_bytes(&b, "stale", &z_up()).unwrap();
    assert_same(&r, &read_bytes(&written(&t), "ok", &z_up()).unwrap());
    // Inside the declared section the same corruption is an error.
    let mut c = written(&t);
    let bad = (l.data_offset - 3 - off_pos) as u16;
    c[off_pos..off_pos + 2].copy_from_slice(&bad.to_le_bytes());
    let pad = l.data_offset - 3;
    c[pad..pad + 3].copy_from_slice(&[4, 1, b'X']);
    assert!(read_bytes(&c, "inside", &z_up()).is_err());
}
