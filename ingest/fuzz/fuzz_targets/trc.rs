//! Any bytes as an OpenSim TRC or MOT file: an error or data, never a panic.
#![no_main]
use gaitlab_ingest::frame::AxisMap;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().unwrap();
    let trc = dir.path().join("f.trc");
    std::fs::write(&trc, data).unwrap();
    let _ = gaitlab_ingest::text::trc::read(&trc, &AxisMap::IDENTITY);
    let mot = dir.path().join("f.mot");
    std::fs::write(&mot, data).unwrap();
    let _ = gaitlab_ingest::text::mot::read(&mot, &AxisMap::IDENTITY);
});
