//! Any bytes into the C3D reader: an error or a trial, never a panic or a huge allocation.
#![no_main]
use gaitlab_ingest::frame::AxisMap;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = gaitlab_ingest::c3d::read_bytes(data, "fuzz.c3d", &AxisMap::IDENTITY);
    let _ = gaitlab_ingest::c3d::info_bytes(data, "fuzz.c3d");
});
