//! The log end to end inside the library: what the writer writes, the reader
//! reads back exactly, in log-time order, with filters; damaged files are
//! read up to the damage with a warning naming file and offset, and
//! `recover` turns them into complete, indexed files.

use pipeline::{Family, Message, Tick, TimeNs};
use recorder::sample::{SampleSpec, SampleStream};
use recorder::{LogEntry, LogMeta, LogReader, LogWriter, ReadOptions, RecorderError, ScanEnd, WriterOptions};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn small_spec(duration_ms: i64) -> SampleSpec {
    SampleSpec { width_px: 80, height_px: 60, duration: Some(TimeNs::from_millis(duration_ms)), ..Default::default() }
}

fn write_log(
    path: &Path,
    entries: impl IntoIterator<Item = LogEntry>,
    options: WriterOptions,
) -> recorder::WriteReport {
    let writer = LogWriter::create(path, &LogMeta::new("0.1.0", "test", 5), options).unwrap();
    for e in entries {
        writer.write(e).unwrap();
    }
    writer.finish().unwrap()
}

fn read_all(path: &Path, options: ReadOptions) -> (Vec<LogEntry>, Vec<String>) {
    let mut reader = LogReader::open(path, options).unwrap();
    let entries: Vec<LogEntry> = reader.by_ref().map(|e| e.unwrap()).collect();
    (entries, reader.warnings().iter().map(|w| w.to_string()).collect())
}

fn sorted_by_receive(mut entries: Vec<LogEntry>) -> Vec<LogEntry> {
    entries.sort_by_key(|e| e.receive_ns);
    entries
}

/// Compares entry lists, reporting the first difference briefly (frames are large).
#[track_caller]
fn assert_same(read: &[LogEntry], expected: &[LogEntry]) {
    for (i, (a, b)) in read.iter().zip(expected).enumerate() {
        if a != b {
            let brief = |e: &LogEntry| format!("{} at {:?}", recorder::topics::topic_of(&e.message), e.receive_ns);
            panic!("entry {i} differs: read {}, expected {}", brief(a), brief(b));
        }
    }
    assert_eq!(read.len(), expected.len(), "entry counts differ");
}

fn tmp() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("log.mcap");
    (dir, path)
}

#[test]
fn every_family_round_trips_exactly_in_log_time_order() {
    let (_dir, path) = tmp();
    let written: Vec<LogEntry> = SampleStream::new(small_spec(1000)).collect();
    let families: BTreeSet<Family> = written.iter().map(|e| e.message.family()).collect();
    assert_eq!(families.len(), Family::ALL.len(), "the sample covers every family");
    let report = write_log(&path, written.clone(), WriterOptions { chunk_bytes: 64 << 10, ..Default::default() });
    assert_eq!(report.messages(), written.len() as u64);
    let (read, warnings) = read_all(&path, ReadOptions::default());
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_same(&read, &sorted_by_receive(written));
}

#[test]
fn out_of_order_writes_come_back_sorted_across_chunks() {
    let (_dir, path) = tmp();
    // Log times jump back and forth by up to 40 ticks over many tiny chunks.
    let entries: Vec<LogEntry> = (0..2000u64)
        .map(|i| {
            let jitter = (i * 7919) % 40;
            let now_ns = TimeNs::from_millis((i + jitter) as i64);
            LogEntry::at(now_ns, Message::Tick(Tick { tick_seq: i, now_ns }))
        })
        .collect();
    write_log(&path, entries.clone(), WriterOptions { chunk_bytes: 1024, ..Default::default() });
    let (read, _) = read_all(&path, ReadOptions::default());
    assert_same(&read, &sorted_by_receive(entries));
    assert!(LogReader::open(&path, ReadOptions::default()).unwrap().index().blocks.len() > 20);
}

#[test]
fn memory_is_bounded_by_overlapping_chunks_not_by_the_log() {
    let (_dir, path) = tmp();
    let entries: Vec<LogEntry> = (0..20_000u64)
        .map(|i| {
            let now_ns = TimeNs::from_millis(i as i64);
            LogEntry::at(now_ns, Message::Tick(Tick { tick_seq: i, now_ns }))
        })
        .collect();
    write_log(&path, entries, WriterOptions { chunk_bytes: 2048, ..Default::default() });
    let mut reader = LogReader::open(&path, ReadOptions::default()).unwrap();
    let blocks = reader.index().blocks.len();
    assert_eq!(reader.by_ref().count(), 20_000);
    let per_chunk = 20_000 / blocks as u64;
    assert!(blocks > 300 && reader.stats().peak_pending <= 3 * per_chunk, "{blocks} chunks, {:?}", reader.stats());
}

#[test]
fn a_chunk_with_a_wrong_crc_is_named_and_skipped() {
    let (dir, path) = tmp();
    write_log(&path, SampleStream::new(small_spec(500)), WriterOptions { chunk_bytes: 16 << 10, ..Default::default() });
    let victim = LogReader::open(&path, ReadOptions::default()).unwrap().index().blocks[3].clone();
    let mut bytes = std::fs::read(&path).unwrap();
    // The CRC sits after the opcode, length, two times and the uncompressed size.
    let crc_at = victim.offset as usize + 9 + 24;
    bytes[crc_at] ^= 0xff;
    let bad = dir.path().join("crc.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let mut reader = LogReader::open(&bad, ReadOptions::default()).unwrap();
    let _ = reader.by_ref().count();
    let warning = reader.warnings()[0].to_string();
    assert!(warning.contains("CRC mismatch") && warning.contains(&format!("byte {}", victim.offset)), "{warning}");
}

#[test]
fn topic_and_time_filters_select_exactly() {
    let (_dir, path) = tmp();
    let written: Vec<LogEntry> = SampleStream::new(small_spec(1000)).collect();
    write_log(&path, written.clone(), WriterOptions { chunk_bytes: 16 << 10, ..Default::default() });
    let options = ReadOptions {
        topics: Some(["/world".to_owned(), "/camera/1/image".to_owned()].into()),
        start_ns: Some(TimeNs::from_millis(300)),
        end_ns: Some(TimeNs::from_millis(600)),
    };
    let (read, _) = read_all(&path, options);
    let expected: Vec<LogEntry> = sorted_by_receive(written)
        .into_iter()
        .filter(|e| {
            let topic = recorder::topics::topic_of(&e.message);
            (topic == "/world" || topic == "/camera/1/image")
                && e.receive_ns >= TimeNs::from_millis(300)
                && e.receive_ns < TimeNs::from_millis(600)
        })
        .collect();
    assert!(!expected.is_empty());
    assert_same(&read, &expected);
}

#[test]
fn metadata_carries_the_run() {
    let (_dir, path) = tmp();
    let mut meta = LogMeta::new("0.1.0", "abc", 99);
    meta.config_toml = "[match]\nhalf_s = 300\n".into();
    let writer = LogWriter::create(&path, &meta, WriterOptions::default()).unwrap();
    writer.finish().unwrap();
    let reader = LogReader::open(&path, ReadOptions::default()).unwrap();
    assert_eq!(reader.meta(), Some(&meta));
    assert!(reader.index().is_complete());
}

#[test]
fn a_dropped_writer_still_closes_its_file() {
    let (_dir, path) = tmp();
    {
        let writer = LogWriter::create(&path, &LogMeta::new("0.1.0", "t", 1), WriterOptions::default()).unwrap();
        for e in SampleStream::new(small_spec(200)) {
            writer.write(e).unwrap();
        }
    }
    let reader = LogReader::open(&path, ReadOptions::default()).unwrap();
    assert!(reader.index().is_complete());
    assert!(reader.count() > 50);
}

#[test]
fn a_bad_message_is_left_out_and_the_rest_recorded() {
    let (_dir, path) = tmp();
    let writer = LogWriter::create(&path, &LogMeta::new("0.1.0", "t", 1), WriterOptions::default()).unwrap();
    let mut frame = pipeline::CameraFrame::black(0, 0, TimeNs::ZERO, 8, 8);
    frame.data.truncate(5);
    writer.write(LogEntry::at(TimeNs::ZERO, Message::CameraFrame(frame))).unwrap();
    for tick_seq in 0..10 {
        writer
            .write(LogEntry::at(
                TimeNs(tick_seq as i64),
                Message::Tick(Tick { tick_seq, now_ns: TimeNs(tick_seq as i64) }),
            ))
            .unwrap();
    }
    let report = writer.finish().unwrap();
    assert_eq!((report.rejected, report.messages()), (1, 10));
    assert!(
        report.rejected_reasons[0].contains("/camera/0/image")
            && report.rejected_reasons[0].contains("needs 192 bytes")
    );
    let (read, warnings) = read_all(&path, ReadOptions::default());
    assert_eq!(read.len(), 10);
    assert!(warnings.is_empty());
}

#[test]
fn a_truncated_log_reads_with_a_time_filter() {
    let (dir, path) = tmp();
    let written: Vec<LogEntry> = SampleStream::new(small_spec(2000)).collect();
    write_log(&path, written.clone(), WriterOptions { chunk_bytes: 16 << 10, ..Default::default() });
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 4]).unwrap();
    let options = ReadOptions { start_ns: Some(TimeNs::from_millis(500)), ..Default::default() };
    let (read, warnings) = read_all(&cut, options);
    assert!(warnings.iter().all(|w| w.contains("truncated")), "channels are all known: {warnings:?}");
    let topics: BTreeSet<String> = read.iter().map(|e| recorder::topics::topic_of(&e.message)).collect();
    assert!(topics.contains("/world") && topics.contains("/camera/0/image"), "{topics:?}");
    assert!(read.iter().all(|e| e.receive_ns >= TimeNs::from_millis(500)));
}

/// Cuts a finished log at every tenth of its length and checks what survives.
#[test]
fn truncated_logs_read_up_to_the_last_complete_chunk() {
    let (dir, path) = tmp();
    let written: Vec<LogEntry> = SampleStream::new(small_spec(2000)).collect();
    write_log(&path, written.clone(), WriterOptions { chunk_bytes: 32 << 10, ..Default::default() });
    let bytes = std::fs::read(&path).unwrap();
    let full = sorted_by_receive(written);
    let mut last_count = 0;
    for tenth in 1..10 {
        let cut = dir.path().join(format!("cut{tenth}.mcap"));
        std::fs::write(&cut, &bytes[..bytes.len() * tenth / 10]).unwrap();
        let (read, warnings) = read_all(&cut, ReadOptions::default());
        assert!(
            warnings.iter().any(|w| w.contains("truncated at byte") && w.contains("wingers log recover")),
            "{warnings:?}"
        );
        assert!(read.len() >= last_count, "a longer prefix never yields fewer messages");
        last_count = read.len();
        // Everything read is a message that was written, with nothing altered.
        let index: BTreeSet<String> = full.iter().map(|e| format!("{e:?}")).collect();
        assert!(read.iter().all(|e| index.contains(&format!("{e:?}"))));

        let fixed = dir.path().join(format!("fixed{tenth}.mcap"));
        let report = recorder::recover(&cut, &fixed, |_, _| {}).unwrap();
        assert!(report.cut.is_some());
        let (again, warnings) = read_all(&fixed, ReadOptions::default());
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(again.len() as u64, report.messages());
        assert_same(&again, &read);
        let fixed_bytes = std::fs::read(&fixed).unwrap();
        let summary = mcap::Summary::read(&fixed_bytes).unwrap().expect("recovered logs are indexed");
        assert_eq!(summary.stats.unwrap().message_count, report.messages());
    }
    assert!(last_count > full.len() * 8 / 10);
}

#[test]
fn corrupt_chunk_is_skipped_with_a_warning_and_the_rest_is_read() {
    let (dir, path) = tmp();
    let written: Vec<LogEntry> = SampleStream::new(small_spec(1000)).collect();
    write_log(&path, written.clone(), WriterOptions { chunk_bytes: 16 << 10, ..Default::default() });
    let reader = LogReader::open(&path, ReadOptions::default()).unwrap();
    let victim = reader.index().blocks[5].clone();
    let mut bytes = std::fs::read(&path).unwrap();
    let inside = (victim.offset + victim.body_len / 2) as usize;
    bytes[inside] ^= 0x55;
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();

    let mut reader = LogReader::open(&bad, ReadOptions::default()).unwrap();
    let read: Vec<LogEntry> = reader.by_ref().map(|e| e.unwrap()).collect();
    assert_eq!(reader.stats().blocks_corrupt, 1);
    let warning = reader.warnings()[0].to_string();
    assert!(warning.contains(&format!("chunk at byte {}", victim.offset)) && warning.contains("bad.mcap"), "{warning}");
    assert!(read.len() < written.len() && read.len() > written.len() * 3 / 4);

    let fixed = dir.path().join("fixed.mcap");
    let report = recorder::recover(&bad, &fixed, |_, _| {}).unwrap();
    assert_eq!(report.blocks_lost, 1);
    assert_eq!(report.messages(), read.len() as u64);
}

fn open_err(bytes: &[u8]) -> String {
    let (_dir, path) = tmp();
    std::fs::write(&path, bytes).unwrap();
    match LogReader::open(&path, ReadOptions::default()) {
        Ok(_) => panic!("{} bytes opened as a log", bytes.len()),
        Err(e) => {
            let text = e.to_string();
            assert!(text.contains("log.mcap"), "errors name the file: {text}");
            text
        }
    }
}

#[test]
fn bad_files_get_clear_errors() {
    assert!(open_err(b"").contains("empty"));
    assert!(open_err(b"PK\x03\x04 this is a zip").contains("not an MCAP file: it starts with 50 4b 03 04"));
    assert!(open_err(b"\x89MCA").contains("inside the opening magic"));
    let (_dir, path) = tmp();
    write_log(&path, [], WriterOptions::default());
    let bytes = std::fs::read(&path).unwrap();
    let text = open_err(&bytes[..20]);
    assert!(text.contains("truncated at byte 8") && text.contains("header record"), "{text}");
}

#[test]
fn newer_format_version_is_refused() {
    let (_dir, path) = tmp();
    let mut meta = LogMeta::new("9.9.9", "future", 1);
    meta.format_version = 7;
    LogWriter::create(&path, &meta, WriterOptions::default()).unwrap().finish().unwrap();
    let err = LogReader::open(&path, ReadOptions::default()).err().unwrap();
    assert!(matches!(err, RecorderError::FormatVersion { found: 7, supported: 1, .. }), "{err}");
}

#[test]
fn undecodable_and_foreign_messages_are_reported_not_fatal() {
    let (_dir, path) = tmp();
    {
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::Writer::new(file).unwrap();
        let world = w.add_schema("wingers.WorldState", "jsonschema", b"{}").unwrap();
        let other = w.add_schema("acme.Thing", "jsonschema", b"{}").unwrap();
        let meta = [("wingers.version".to_owned(), "1".to_owned())].into();
        let c_world = w.add_channel(world, "/world", "json", &meta).unwrap();
        let c_other = w.add_channel(other, "/acme", "json", &Default::default()).unwrap();
        let tick = w.add_schema("wingers.Tick", "jsonschema", b"{}").unwrap();
        let c_tick = w.add_channel(tick, "/tick", "json", &meta).unwrap();
        let header =
            |channel_id, t| mcap::records::MessageHeader { channel_id, sequence: 0, log_time: t, publish_time: t };
        w.write_to_known_channel(&header(c_world, 1), b"{\"now_ns\": \"soon\"}").unwrap();
        w.write_to_known_channel(&header(c_other, 2), b"{}").unwrap();
        w.write_to_known_channel(&header(c_tick, 3), b"{\"tick_seq\":1,\"now_ns\":3}").unwrap();
        w.finish().unwrap();
    }
    let mut reader = LogReader::open(&path, ReadOptions::default()).unwrap();
    assert!(reader.meta().is_none(), "a file without wingers metadata still reads");
    let results: Vec<_> = reader.by_ref().collect();
    assert_eq!(results.len(), 2);
    let err = results[0].as_ref().unwrap_err().to_string();
    assert!(err.contains("/world") && err.contains("log time 1 ns") && err.contains("does not decode"), "{err}");
    assert!(matches!(&results[1], Ok(LogEntry { message: Message::Tick(_), .. })));
    let warnings: Vec<String> = reader.warnings().iter().map(|w| w.to_string()).collect();
    assert!(warnings.iter().any(|w| w.contains("/acme") && w.contains("acme.Thing")), "{warnings:?}");
}

#[test]
fn scan_marks_complete_files() {
    let (_dir, path) = tmp();
    write_log(&path, SampleStream::new(small_spec(100)), WriterOptions::default());
    let reader = LogReader::open(&path, ReadOptions::default()).unwrap();
    assert_eq!(reader.index().end, ScanEnd::Complete);
    assert_eq!(reader.index().valid_len, reader.index().file_len);
}

/// The chunked writer is our own; the `mcap` crate's reader must agree with it.
#[test]
fn the_mcap_crate_reads_our_files_with_their_index() {
    let (_dir, path) = tmp();
    let written: Vec<LogEntry> = SampleStream::new(small_spec(1000)).collect();
    write_log(&path, written.clone(), WriterOptions { chunk_bytes: 32 << 10, ..Default::default() });
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary section");
    let stats = summary.stats.clone().unwrap();
    assert_eq!(stats.message_count, written.len() as u64);
    assert_eq!(stats.chunk_count as usize, summary.chunk_indexes.len());
    let topics: BTreeSet<&str> = summary.channels.values().map(|c| c.topic.as_str()).collect();
    assert!(topics.contains("/camera/1/image") && topics.contains("/radio/tx"), "{topics:?}");
    // Every chunk through its index, every message through its message index.
    let mut via_index = 0;
    for chunk in &summary.chunk_indexes {
        assert!(!chunk.message_index_offsets.is_empty(), "every chunk holds messages");
        let indexes = summary.read_message_indexes(&bytes, chunk).unwrap_or_else(|e| panic!("{chunk:?}: {e}"));
        for entries in indexes.values() {
            for entry in entries {
                let m = summary.seek_message(&bytes, chunk, entry).unwrap_or_else(|e| {
                    panic!("chunk at {} len {}, entry {:?}: {e}", chunk.chunk_start_offset, chunk.chunk_length, entry)
                });
                assert_eq!(m.log_time, entry.log_time);
                via_index += 1;
            }
        }
    }
    assert_eq!(via_index, written.len());
    let streamed = mcap::MessageStream::new(&bytes).unwrap().filter(|m| m.is_ok()).count();
    assert_eq!(streamed, written.len());
    let meta = summary.metadata_indexes.iter().find(|m| m.name == "wingers").expect("metadata index");
    let record = mcap::read::metadata(&bytes, meta).unwrap();
    assert_eq!(record.metadata["seed"], "5");
}

/// Frames with sensor noise go into chunks stored uncompressed, which a reader takes in place; a chunk
/// of ticks is still zstd. Both come back exactly, through our reader and through the mcap crate's.
#[test]
fn noisy_frames_are_stored_uncompressed_and_read_back_exactly() {
    let (_dir, path) = tmp();
    let mut state = 12_345u32;
    let mut noise = |n: usize| -> Vec<u8> {
        (0..n)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (state >> 24) as u8
            })
            .collect()
    };
    let mut written = Vec::new();
    for i in 0..40u32 {
        let at = TimeNs::from_millis(i64::from(i) * 16);
        let frame = pipeline::CameraFrame {
            camera_id: 0,
            frame_seq: i,
            capture_ns: at,
            width_px: 160,
            height_px: 120,
            pixel_format: pipeline::PixelFormat::Rgb8,
            data: noise(160 * 120 * 3).into(),
        };
        written.push(LogEntry { receive_ns: at, capture_ns: at, message: Message::CameraFrame(frame) });
    }
    for i in 0..2000u64 {
        let now_ns = TimeNs::from_millis(1000 + i as i64);
        written.push(LogEntry::at(now_ns, Message::Tick(Tick { tick_seq: i, now_ns })));
    }
    write_log(&path, written.clone(), WriterOptions { chunk_bytes: 256 << 10, ..Default::default() });
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary section");
    let kinds: BTreeSet<&str> = summary.chunk_indexes.iter().map(|c| c.compression.as_str()).collect();
    assert_eq!(kinds, BTreeSet::from(["", "zstd"]), "frame chunks raw, tick chunks zstd");
    assert_eq!(mcap::MessageStream::new(&bytes).unwrap().filter(|m| m.is_ok()).count(), written.len());
    let (read, warnings) = read_all(&path, ReadOptions::default());
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_same(&read, &written);
}

#[test]
fn same_input_gives_the_same_file_bytes() {
    let (dir, path) = tmp();
    let other = dir.path().join("again.mcap");
    // Idle flushes follow the wall clock; with them out of reach the bytes depend on the input alone.
    let options = || WriterOptions {
        chunk_bytes: 8 << 10,
        idle_flush: std::time::Duration::from_secs(3600),
        ..Default::default()
    };
    write_log(&path, SampleStream::new(small_spec(500)), options());
    write_log(&other, SampleStream::new(small_spec(500)), options());
    assert_eq!(std::fs::read(&path).unwrap(), std::fs::read(&other).unwrap(), "parallel compression keeps chunk order");
}

/// The stored log in `logs/` is made by `wingers log sample` (see logs/README.md);
/// it must decode to exactly the stream that command generates.
#[test]
fn stored_sample_log_decodes_to_the_stream_that_made_it() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../logs/sample-2cam-160x120.mcap");
    let spec = SampleSpec {
        width_px: 160,
        height_px: 120,
        duration: Some(TimeNs::from_secs(1)),
        seed: 1,
        ..Default::default()
    };
    let expected = sorted_by_receive(SampleStream::new(spec).collect());
    let mut reader = LogReader::open(&path, ReadOptions::default()).unwrap();
    assert!(reader.index().is_complete());
    assert_eq!(reader.meta().unwrap().seed, 1);
    let read: Vec<LogEntry> = reader.by_ref().map(|e| e.unwrap()).collect();
    assert!(reader.warnings().is_empty());
    assert_same(&read, &expected);
}

/// Regression (found by fuzzing): this 3.6 kB file has a metadata record
/// whose string claims 2.6 GB; reading it must fail cleanly, allocating nothing large.
#[test]
fn fuzz_oom_metadata_string_is_a_clear_error() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz-oom-metadata-string.mcap");
    match LogReader::open(&path, ReadOptions::default()) {
        Ok(mut reader) => {
            let _ = reader.by_ref().count();
            assert!(!reader.warnings().is_empty(), "a damaged file reads with warnings");
        }
        Err(e) => assert!(e.to_string().contains("fuzz-oom-metadata-string.mcap"), "{e}"),
    }
}

/// Regression (found by fuzzing): a chunk whose records length is near
/// `u64::MAX` overflowed the length check; it must read as damage.
#[test]
fn fuzz_overflow_chunk_records_length_is_damage_not_a_panic() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz-overflow-chunk-records-length.mcap");
    if let Ok(mut reader) = LogReader::open(&path, ReadOptions::default()) {
        let _ = reader.by_ref().count();
        assert!(!reader.warnings().is_empty(), "a damaged file reads with warnings");
    }
}

/// Chunks of camera frames are decompressed ahead on other threads; a corrupt one among them must
/// still be skipped at its own turn, with its warning, and everything around it read in order.
#[test]
fn a_corrupt_chunk_among_those_read_ahead_is_skipped_at_its_turn() {
    let (dir, path) = tmp();
    let spec = SampleSpec { duration: Some(TimeNs::from_millis(300)), ..Default::default() };
    let written = sorted_by_receive(SampleStream::new(spec).collect());
    write_log(&path, written.clone(), WriterOptions::default());
    let (read, warnings) = read_all(&path, ReadOptions::default());
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_same(&read, &written);

    let blocks = LogReader::open(&path, ReadOptions::default()).unwrap().index().blocks.clone();
    let big = |b: &recorder::Block| matches!(b.kind, recorder::BlockKind::Chunk { compressed_bytes, .. } if compressed_bytes >= 256 << 10);
    assert!(blocks.iter().filter(|b| big(b)).count() >= 6, "frames make chunks worth reading ahead");
    let victim = blocks.iter().filter(|b| big(b)).nth(3).unwrap().clone();
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[(victim.offset + victim.body_len / 2) as usize] ^= 0x55;
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();

    let mut reader = LogReader::open(&bad, ReadOptions::default()).unwrap();
    let read: Vec<LogEntry> = reader.by_ref().map(|e| e.unwrap()).collect();
    assert_eq!(reader.stats().blocks_corrupt, 1);
    assert_eq!(reader.warnings().len(), 1);
    assert!(reader.warnings()[0].to_string().contains(&format!("chunk at byte {}", victim.offset)));
    // What is read is what was written, in order, less the corrupt chunk's messages.
    let mut rest = written.iter();
    for entry in &read {
        assert!(rest.any(|w| w == entry), "a message out of order or changed at {:?}", entry.receive_ns);
    }
    assert!(read.len() < written.len() && read.len() > written.len() / 2);
}
