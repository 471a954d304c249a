use thiserror::Error;

/// Everything that can go wrong in the recorder (log, simulator, devices). Each variant names the file
/// and, where there is one, the byte offset or topic, and what to do.
#[derive(Debug, Error)]
pub enum RecorderError {
    /// The file could not be opened or created.
    #[error("{path}: cannot {action}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What was being done (`open`, `create`, `read byte 42 of`, ...).
        action: String,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// The file has no bytes at all.
    #[error("{path}: the file is empty (0 bytes), so it holds no log; was it written by a run that died at once?")]
    Empty {
        /// The file.
        path: String,
    },
    /// The file does not start with the MCAP magic.
    #[error("{path}: not an MCAP file: it starts with {found}, MCAP files start with 89 4d 43 41 50 30 0d 0a")]
    NotMcap {
        /// The file.
        path: String,
        /// The first bytes, as hex.
        found: String,
    },
    /// The file ends inside a record that a reader needs before any message.
    #[error(
        "{path}: truncated at byte {offset} of {file_len}, inside the {what}; nothing before it can be read. `wingers log recover` cannot help either"
    )]
    TruncatedHeader {
        /// The file.
        path: String,
        /// Where the record starts.
        offset: u64,
        /// The file's length.
        file_len: u64,
        /// Which record.
        what: &'static str,
    },
    /// The log ends before its footer (a crash, a full disk, a copy cut short).
    #[error(
        "{path}: truncated at byte {offset} of {file_len} ({reason}); the {chunks_before} complete chunks before it were read. Run `wingers log recover {path} FIXED.mcap` for an indexed copy"
    )]
    Truncated {
        /// Complete chunks (and loose messages) before the cut.
        chunks_before: usize,
        /// The file.
        path: String,
        /// Where the incomplete record starts.
        offset: u64,
        /// The file's length.
        file_len: u64,
        /// What is wrong there.
        reason: String,
    },
    /// A chunk failed its CRC or did not decompress; its messages are lost.
    #[error(
        "{path}: chunk at byte {offset} (log time {start_ns}..{end_ns} ns) is corrupt: {reason}; its messages were skipped. `wingers log recover` keeps every other chunk"
    )]
    CorruptChunk {
        /// The file.
        path: String,
        /// Where the chunk record starts.
        offset: u64,
        /// First message time the chunk claims.
        start_ns: u64,
        /// Last message time the chunk claims.
        end_ns: u64,
        /// CRC mismatch, bad compression, ...
        reason: String,
    },
    /// A record inside the data could not be parsed.
    #[error("{path}: record at byte {offset} is malformed: {reason}")]
    BadRecord {
        /// The file.
        path: String,
        /// Where the record (or the chunk holding it) starts.
        offset: u64,
        /// What the parser said.
        reason: String,
    },
    /// The log was written by a newer wingers.
    #[error(
        "{path}: log format version {found}, but this wingers reads format versions up to {supported}; read it with a newer wingers"
    )]
    FormatVersion {
        /// The file.
        path: String,
        /// The version in the log's metadata.
        found: u32,
        /// The newest version this build reads.
        supported: u32,
    },
    /// A topic's schema version is not the one this build reads.
    #[error(
        "{path}: topic {topic} carries {schema} version {found}, this wingers reads version {supported}; its messages were skipped"
    )]
    TopicVersion {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// The schema name.
        schema: String,
        /// The version on the channel.
        found: String,
        /// The version this build reads.
        supported: u32,
    },
    /// A topic whose schema is not one of wingers' families (a foreign file, or a newer one).
    #[error("{path}: topic {topic} has schema {schema:?}, which wingers does not know; its messages were skipped")]
    UnknownSchema {
        /// The file.
        path: String,
        /// The topic.
        topic: String,
        /// Its schema name.
        schema: String,
    },
    /// A message references a channel no record defines.
    #[error(
        "{path}: message in the record at byte {offset} is on channel {channel_id}, which no channel record defines; skipped"
    )]
    UnknownChannel {
        /// The file.
        path: String,
        /// The chunk or message record.
        offset: u64,
        /// The channel id.
        channel_id: u16,
    },
    /// One message's payload did not decode.
    #[error(
        "{path}: message on {topic} at log time {log_time_ns} ns (record at byte {offset}) does not decode: {reason}"
    )]
    Decode {
        /// The file.
        path: String,
        /// Its topic.
        topic: String,
        /// Its log time.
        log_time_ns: u64,
        /// The chunk or message record holding it.
        offset: u64,
        /// What the decoder said.
        reason: String,
    },
    /// The metadata record is present but unreadable.
    #[error("{path}: the `wingers` metadata record is malformed: {reason}")]
    BadMetadata {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// The writer failed earlier; it refuses further writes.
    #[error("log writer for {path} failed: {reason}; further writes are refused")]
    WriterFailed {
        /// The file.
        path: String,
        /// The first failure.
        reason: String,
    },
    /// The mcap library refused a write.
    #[error("{path}: MCAP write failed: {source}")]
    Mcap {
        /// The file.
        path: String,
        /// The library's error.
        #[source]
        source: mcap::McapError,
    },
    /// A message could not be encoded or is invalid.
    #[error("{path}: {source}")]
    Message {
        /// The file.
        path: String,
        /// What the message model said.
        #[source]
        source: pipeline::PipelineError,
    },
    /// A preset or configuration file is wrong.
    #[error("{path}: {reason}")]
    Config {
        /// The file (or built-in preset) at fault.
        path: String,
        /// What is wrong, with line and key where the parser knows them.
        reason: String,
    },
    /// The radio's serial port could not be opened or written.
    #[error(
        "radio {port}: cannot {action}: {reason}; check that the radio is plugged in, that {port} is its port (e.g. /dev/ttyUSB0) and that you may open it (the dialout group)"
    )]
    Radio {
        /// The serial port.
        port: String,
        /// What was being done (`open`, `write a packet to`).
        action: String,
        /// What the operating system said.
        reason: String,
    },
    /// A thread of the live loop stopped by panicking.
    #[error("the {thread} thread of the live loop panicked; the log holds what was recorded up to then")]
    LiveThread {
        /// Which thread.
        thread: &'static str,
    },
    /// A camera could not be opened or read.
    #[error("camera {camera}: cannot {action}: {reason}; {hint}")]
    Camera {
        /// The camera (`v4l:/dev/video0`).
        camera: String,
        /// What was being done.
        action: String,
        /// What the driver or the build said.
        reason: String,
        /// What to do about it.
        hint: String,
    },
    /// The rerun viewer could not be reached or its stream not written.
    #[error("rerun viewer ({target}): cannot {action}: {reason}; {hint}")]
    Viewer {
        /// Where the stream was going (`spawn`, `connect=URL`, `save=FILE`).
        target: String,
        /// What was being done.
        action: String,
        /// What rerun said.
        reason: String,
        /// What to do about it.
        hint: String,
    },
    /// Recover was asked to overwrite its own input.
    #[error("{path}: recover would overwrite its input; give a different output file")]
    SameFile {
        /// The file.
        path: String,
    },
}

impl RecorderError {
    pub(crate) fn io(path: &str, action: impl Into<String>, source: std::io::Error) -> RecorderError {
        RecorderError::Io { path: path.to_owned(), action: action.into(), source }
    }
}
