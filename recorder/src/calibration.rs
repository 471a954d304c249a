//! Colour calibration files: TOML on disk, checked when read, with the file,
//! line and key of a mistake.

use crate::RecorderError;
use pipeline::vision::ColourCalibration;
use std::path::Path;

/// Reads and checks a calibration file.
pub fn load(path: &Path) -> Result<ColourCalibration, RecorderError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| RecorderError::io(&name, "read", e))?;
    parse(&text, &name)
}

/// Parses and checks calibration text; `source` names it in errors.
pub fn parse(text: &str, source: &str) -> Result<ColourCalibration, RecorderError> {
    let cal: ColourCalibration =
        toml::from_str(text).map_err(|e| RecorderError::Config { path: source.to_owned(), reason: e.to_string() })?;
    cal.table().map_err(|reason| RecorderError::Config { path: source.to_owned(), reason })?;
    Ok(cal)
}

/// Writes a calibration file.
pub fn save(cal: &ColourCalibration, path: &Path) -> Result<(), RecorderError> {
    let name = path.display().to_string();
    let text = toml::to_string(cal).map_err(|e| RecorderError::Config { path: name.clone(), reason: e.to_string() })?;
    std::fs::write(path, text).map_err(|e| RecorderError::io(&name, "write", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_round_trip_and_mistakes_name_line_and_key() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cal.toml");
        let cal = ColourCalibration::ssl_default();
        save(&cal, &path).unwrap();
        assert_eq!(load(&path).unwrap(), cal);
        let text = std::fs::read_to_string(&path).unwrap().replacen("version = 1", "version = \"one\"", 1);
        let err = parse(&text, "mine.toml").unwrap_err().to_string();
        assert!(err.contains("mine.toml") && err.contains("line") && err.contains("version"), "{err}");
        let text = std::fs::read_to_string(&path).unwrap().replacen("label = \"orange\"", "label = \"mauve\"", 1);
        let err = parse(&text, "mine.toml").unwrap_err().to_string();
        assert!(err.contains("mauve") && err.contains("regions[0]"), "{err}");
        let err = parse("", "empty.toml").unwrap_err().to_string();
        assert!(err.contains("empty.toml") && err.contains("version"), "{err}");
    }
}
