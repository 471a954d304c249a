//! The `wingers` metadata record: what a log needs to be re-run with nothing else.

use crate::RecorderError;
use std::collections::BTreeMap;

/// The log format version this build writes, and the newest it reads.
pub const LOG_FORMAT_VERSION: u32 = 1;

/// The MCAP metadata record name.
pub const METADATA_NAME: &str = "wingers";

/// What a run was made with, stored once at the start of its log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogMeta {
    /// Log format version (see [`LOG_FORMAT_VERSION`]).
    pub format_version: u32,
    /// The wingers version that wrote it.
    pub program_version: String,
    /// The git commit wingers was built from, or `unknown`.
    pub git_commit: String,
    /// The full configuration, as TOML.
    pub config_toml: String,
    /// The camera and colour calibration, as TOML.
    pub calibration_toml: String,
    /// The seed of every random generator in the run.
    pub seed: u64,
    /// Anything else a tool wants to keep (command line, host, ...).
    pub extra: BTreeMap<String, String>,
}

impl LogMeta {
    /// Metadata for a run of this program version.
    pub fn new(program_version: &str, git_commit: &str, seed: u64) -> LogMeta {
        LogMeta {
            format_version: LOG_FORMAT_VERSION,
            program_version: program_version.to_owned(),
            git_commit: git_commit.to_owned(),
            config_toml: String::new(),
            calibration_toml: String::new(),
            seed,
            extra: BTreeMap::new(),
        }
    }

    /// As the string map of an MCAP metadata record.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut map: BTreeMap<String, String> =
            self.extra.iter().map(|(k, v)| (format!("extra.{k}"), v.clone())).collect();
        map.insert("format_version".into(), self.format_version.to_string());
        map.insert("wingers_version".into(), self.program_version.clone());
        map.insert("git_commit".into(), self.git_commit.clone());
        map.insert("config".into(), self.config_toml.clone());
        map.insert("calibration".into(), self.calibration_toml.clone());
        map.insert("seed".into(), self.seed.to_string());
        map
    }

    /// From an MCAP metadata record's map; checks the format version.
    pub fn from_map(path: &str, map: &BTreeMap<String, String>) -> Result<LogMeta, RecorderError> {
        let bad = |reason: String| RecorderError::BadMetadata { path: path.to_owned(), reason };
        let get = |key: &str| map.get(key).cloned().ok_or_else(|| bad(format!("key `{key}` is missing")));
        let format_version: u32 = get("format_version")?.parse().map_err(|e| bad(format!("format_version: {e}")))?;
        if format_version > LOG_FORMAT_VERSION || format_version == 0 {
            return Err(RecorderError::FormatVersion {
                path: path.to_owned(),
                found: format_version,
                supported: LOG_FORMAT_VERSION,
            });
        }
        Ok(LogMeta {
            format_version,
            program_version: get("wingers_version")?,
            git_commit: get("git_commit")?,
            config_toml: get("config")?,
            calibration_toml: get("calibration")?,
            seed: get("seed")?.parse().map_err(|e| bad(format!("seed: {e}")))?,
            extra: map.iter().filter_map(|(k, v)| Some((k.strip_prefix("extra.")?.to_owned(), v.clone()))).collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_round_trip() {
        let mut meta = LogMeta::new("0.1.0", "abc123", 42);
        meta.config_toml = "[field]\npreset = \"div-b\"\n".into();
        meta.extra.insert("command".into(), "wingers play".into());
        assert_eq!(LogMeta::from_map("x.mcap", &meta.to_map()).unwrap(), meta);
    }

    #[test]
    fn newer_format_is_refused_naming_both_versions() {
        let mut map = LogMeta::new("9.0.0", "c", 1).to_map();
        map.insert("format_version".into(), "7".into());
        let text = LogMeta::from_map("new.mcap", &map).unwrap_err().to_string();
        assert!(text.contains("new.mcap") && text.contains("version 7") && text.contains("up to 1"), "{text}");
    }
}
