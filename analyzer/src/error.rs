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
}
