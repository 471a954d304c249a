use thiserror::Error;

/// Everything that can go wrong in offline analysis.
#[derive(Debug, Error)]
pub enum AnalyzerError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] recorder::RecorderError),
    /// The topic asked for is not in the log.
    #[error("{path}: no topic {topic:?}; the log has: {known}")]
    NoSuchTopic {
        /// The log.
        path: String,
        /// The topic asked for.
        topic: String,
        /// The topics the log has, comma separated.
        known: String,
    },
    /// Writing the output failed.
    #[error("cannot write the export: {0}")]
    Output(#[source] std::io::Error),
    /// A log made by another log format than this build reads.
    #[error(
        "{path}: made by log format {found}, this build reads {supported}; {}",
        if found < supported {
            "re-record it with `wingers check --bless` (or check it with the older wingers that made it)"
        } else {
            "check it with the newer wingers that made it"
        }
    )]
    FormatVersion {
        /// The log.
        path: String,
        /// The format version in its metadata.
        found: u32,
        /// The version this build reads.
        supported: u32,
    },
    /// The metadata lacks or garbles what a re-run needs.
    #[error("{path}: {reason}")]
    Metadata {
        /// The log.
        path: String,
        /// What is missing or wrong, and what to do.
        reason: String,
    },
    /// A `--tolerance` that cannot be used.
    #[error("tolerance {text:?}: {reason}")]
    BadTolerance {
        /// The text given.
        text: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A configuration change that cannot be made.
    #[error("configuration change {text:?}: {reason}")]
    BadConfigEdit {
        /// The text given.
        text: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A policy file cannot be read, written or fitted.
    #[error("{path}: {reason}")]
    Policy {
        /// The policy file (or what was given).
        path: String,
        /// What is wrong, and what to do.
        reason: String,
    },
    /// A log could not be put in place.
    #[error("{path}: {reason}")]
    Write {
        /// The log.
        path: String,
        /// What failed.
        reason: String,
    },
    /// A log given to the report that cannot be read at all.
    #[error("{path}: {reason}; {hint}")]
    ReportInput {
        /// The log, as given.
        path: String,
        /// What is wrong with it.
        reason: String,
        /// What to do.
        hint: &'static str,
    },
    /// A plot of the report could not be drawn.
    #[error("plot {plot} of {path}: {reason}")]
    Plot {
        /// The log.
        path: String,
        /// The plot.
        plot: String,
        /// What failed.
        reason: String,
    },
}
