//! Feeds arbitrary bytes to the log reader's whole decode path: the scan of
//! top-level records, chunk loading (CRC, zstd), inner record parsing and
//! typed message decoding. Anything may be an error; nothing may panic,
//! hang or allocate without bound.
#![no_main]
#![allow(missing_docs)]

use libfuzzer_sys::fuzz_target;
use recorder::{LogReader, ReadOptions};
use std::io::Cursor;

fuzz_target!(|data: &[u8]| {
    let Ok(mut reader) = LogReader::new(Cursor::new(data), "fuzz.mcap", ReadOptions::default()) else {
        return;
    };
    // Bounded: every block is loaded at most once, every message handed out once.
    for entry in reader.by_ref().take(100_000) {
        let _ = entry;
    }
    let _ = reader.warnings().len();
});
