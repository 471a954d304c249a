//! Feeds arbitrary bytes to the radio decoder, as one packet and as a
//! serial stream cut into reads. Anything may be rejected; nothing may
//! panic, and whatever is accepted must encode back to the same bytes.
#![no_main]
#![allow(missing_docs)]

use libfuzzer_sys::fuzz_target;
use pipeline::radio::{Deframer, decode, encode};

fuzz_target!(|data: &[u8]| {
    if let Ok(packet) = decode(data) {
        assert_eq!(encode(packet.seq, &packet.commands).ok().as_deref(), Some(data));
    }
    let mut deframer = Deframer::new();
    let cut = usize::from(data.first().copied().unwrap_or(1)).max(1);
    for piece in data.chunks(cut) {
        deframer.push(piece);
        while let Some(packet) = deframer.next_packet() {
            assert!(packet.commands.len() <= pipeline::radio::MAX_ROBOTS);
        }
    }
    let counts = deframer.counts();
    assert!(counts.skipped_bytes <= data.len() as u64);
});
