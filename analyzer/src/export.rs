//! `wingers log export`: one topic as JSON lines or CSV.
//!
//! CSV needs one row shape: nested objects flatten to dotted columns
//! (`ball.x_mm`), and one list of objects — `robots` where there is one —
//! becomes one row per element, so `/world` exports one row per robot per
//! tick. Columns are found in a first pass over the topic, so a column that
//! appears late is not lost.

use crate::AnalyzerError;
use pipeline::Message;
use recorder::{LogEntry, LogReader, ReadOptions, RecorderError};
use serde_json::{Map, Value, json};
use std::io::Write;
use std::path::Path;

/// Output format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// One JSON object per line: topic, times and the message.
    Jsonl,
    /// Comma-separated, one header line.
    Csv,
}

/// What to export besides the topic.
#[derive(Debug, Clone, Default)]
pub struct ExportOptions {
    /// Only messages logged at or after this time.
    pub start_ns: Option<pipeline::TimeNs>,
    /// Only messages logged before this time.
    pub end_ns: Option<pipeline::TimeNs>,
    /// CSV: the list field that becomes one row per element (default `robots`,
    /// else the first list of objects).
    pub rows_field: Option<String>,
}

/// What an export did.
#[derive(Debug, Clone, Default)]
pub struct ExportReport {
    /// Messages exported.
    pub messages: u64,
    /// Lines written, header excluded.
    pub rows: u64,
    /// Messages that could not be read or decoded, and other damage.
    pub warnings: Vec<String>,
}

fn message_value(message: &Message) -> Value {
    match message {
        // Pixels do not belong in a text export; their shape does.
        Message::CameraFrame(f) => json!({
            "camera_id": f.camera_id,
            "frame_seq": f.frame_seq,
            "width_px": f.width_px,
            "height_px": f.height_px,
            "pixel_format": f.pixel_format.name(),
            "data_bytes": f.data.len(),
        }),
        other => other.to_json().ok().and_then(|j| serde_json::from_slice(&j).ok()).unwrap_or(Value::Null),
    }
}

fn open(
    path: &Path,
    topic: &str,
    options: &ExportOptions,
) -> Result<LogReader<std::io::BufReader<std::fs::File>>, AnalyzerError> {
    // Writers put every channel record outside chunks, so the scan alone knows the topics.
    let probe = LogReader::open(path, ReadOptions::default())?;
    let mut known: Vec<String> = probe.index().channels.values().map(|c| c.topic.clone()).collect();
    if !known.iter().any(|t| t == topic) {
        known.sort();
        known.dedup();
        return Err(AnalyzerError::NoSuchTopic {
            path: path.display().to_string(),
            topic: topic.to_owned(),
            known: known.join(", "),
        });
    }
    Ok(LogReader::open(
        path,
        ReadOptions { topics: Some([topic.to_owned()].into()), start_ns: options.start_ns, end_ns: options.end_ns },
    )?)
}

fn entries(
    reader: &mut LogReader<std::io::BufReader<std::fs::File>>,
    warnings: &mut Vec<String>,
    mut each: impl FnMut(&LogEntry) -> Result<(), AnalyzerError>,
) -> Result<u64, AnalyzerError> {
    let mut n = 0;
    for item in reader.by_ref() {
        match item {
            Ok(entry) => {
                n += 1;
                each(&entry)?;
            }
            Err(e @ RecorderError::Decode { .. }) => warnings.push(e.to_string()),
            Err(e) => return Err(e.into()),
        }
    }
    warnings.extend(reader.warnings().iter().map(|w| w.to_string()));
    Ok(n)
}

/// Writes every message of `topic` in `path` to `out`.
pub fn export(
    path: impl AsRef<Path>,
    topic: &str,
    format: ExportFormat,
    options: &ExportOptions,
    out: &mut dyn Write,
) -> Result<ExportReport, AnalyzerError> {
    let path = path.as_ref();
    let mut report = ExportReport::default();
    let mut reader = open(path, topic, options)?;
    match format {
        ExportFormat::Jsonl => {
            let mut rows = 0;
            report.messages = entries(&mut reader, &mut report.warnings, |e| {
                let line = json!({
                    "topic": topic,
                    "receive_ns": e.receive_ns.0,
                    "capture_ns": e.capture_ns.0,
                    "message": message_value(&e.message),
                });
                serde_json::to_writer(&mut *out, &line).map_err(|e| AnalyzerError::Output(e.into()))?;
                out.write_all(b"\n").map_err(AnalyzerError::Output)?;
                rows += 1;
                Ok(())
            })?;
            report.rows = rows;
        }
        ExportFormat::Csv => {
            // First pass: the columns, in the order they first appear.
            let mut columns: Vec<String> = vec!["receive_ns".into(), "capture_ns".into()];
            let mut rows_field = options.rows_field.clone();
            let mut ignored = Vec::new();
            entries(&mut reader, &mut ignored, |e| {
                let value = message_value(&e.message);
                if rows_field.is_none() {
                    rows_field = pick_rows_field(&value);
                }
                for row in csv_rows(&value, rows_field.as_deref()) {
                    for (k, _) in row {
                        if !columns.contains(&k) {
                            columns.push(k);
                        }
                    }
                }
                Ok(())
            })?;
            let mut reader = open(path, topic, options)?;
            writeln!(out, "{}", columns.iter().map(|c| csv_field(c)).collect::<Vec<_>>().join(","))
                .map_err(AnalyzerError::Output)?;
            let mut rows = 0;
            report.messages = entries(&mut reader, &mut report.warnings, |e| {
                let value = message_value(&e.message);
                for row in csv_rows(&value, rows_field.as_deref()) {
                    let mut cells = vec![String::new(); columns.len()];
                    cells[0] = e.receive_ns.0.to_string();
                    cells[1] = e.capture_ns.0.to_string();
                    for (k, v) in row {
                        if let Some(i) = columns.iter().position(|c| *c == k) {
                            cells[i] = csv_field(&v);
                        }
                    }
                    writeln!(out, "{}", cells.join(",")).map_err(AnalyzerError::Output)?;
                    rows += 1;
                }
                Ok(())
            })?;
            report.rows = rows;
        }
    }
    out.flush().map_err(AnalyzerError::Output)?;
    Ok(report)
}

fn pick_rows_field(value: &Value) -> Option<String> {
    let obj = value.as_object()?;
    let is_rows = |v: &Value| v.as_array().is_some_and(|a| a.first().is_none_or(Value::is_object));
    if obj.get("robots").is_some_and(is_rows) {
        return Some("robots".into());
    }
    obj.iter()
        .find(|(_, v)| v.as_array().is_some_and(|a| a.first().is_some_and(Value::is_object)))
        .map(|(k, _)| k.clone())
}

fn flatten(prefix: &str, value: &Value, out: &mut Vec<(String, String)>) {
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, v, out);
            }
        }
        Value::Array(items) if items.iter().all(|v| !v.is_object() && !v.is_array()) => {
            let joined: Vec<String> = items.iter().map(scalar).collect();
            out.push((prefix.to_owned(), joined.join(";")));
        }
        Value::Array(_) => out.push((prefix.to_owned(), value.to_string())),
        other => out.push((prefix.to_owned(), scalar(other))),
    }
}

fn scalar(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn csv_rows(value: &Value, rows_field: Option<&str>) -> Vec<Vec<(String, String)>> {
    let empty = Map::new();
    let obj = value.as_object().unwrap_or(&empty);
    let elements = rows_field.and_then(|f| obj.get(f)).and_then(Value::as_array).filter(|a| !a.is_empty());
    let one_row = |element: Option<&Value>| {
        // Columns keep the message's field order, the row's fields where the list was.
        let mut row = Vec::new();
        for (k, v) in obj {
            match element {
                Some(item) if Some(k.as_str()) == rows_field => flatten(k, item, &mut row),
                _ if Some(k.as_str()) == rows_field && v.is_array() => {}
                _ => flatten(k, v, &mut row),
            }
        }
        row
    };
    match elements {
        Some(items) => items.iter().map(|item| one_row(Some(item))).collect(),
        None => vec![one_row(None)],
    }
}

fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) { format!("\"{}\"", text.replace('"', "\"\"")) } else { text.to_owned() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_rows_are_one_per_robot_with_flattened_ball() {
        let value = json!({"now_ns": 5, "robots": [{"robot_id": 1, "x_mm": 2.5}, {"robot_id": 2, "x_mm": -1.0}],
                           "ball": {"x_mm": 3.0}, "possession": {"holder": "free"}});
        let field = pick_rows_field(&value);
        assert_eq!(field.as_deref(), Some("robots"));
        let rows = csv_rows(&value, field.as_deref());
        assert_eq!(rows.len(), 2);
        assert!(rows[1].contains(&("robots.x_mm".into(), "-1.0".into())));
        assert!(rows[0].contains(&("ball.x_mm".into(), "3.0".into())));
    }

    #[test]
    fn csv_quotes_what_needs_quoting() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
