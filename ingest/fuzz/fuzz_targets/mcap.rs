//! Any bytes as an MCAP file: an error, a trial or a channel list, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.mcap");
    std::fs::write(&p, data).unwrap();
    let _ = gaitlab_ingest::mcap_io::read(&p);
    let _ = gaitlab_ingest::mcap_io::list_channels(&p);
});
