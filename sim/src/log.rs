//! The run log: named columns sampled at a fixed rate, written as CSV (PlotJuggler opens it as
//! is: a header row and a `time_s` column) and as MCAP (Foxglove opens it: one JSON message per
//! sample on `/omav/state`, and the true and set-point poses as `foxglove.PoseInFrame`).

use std::io::Write;
use std::path::Path;

/// A columnar log.
#[derive(Debug, Clone, Default)]
pub struct Log {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl Log {
    /// A log with these column names; the first must be `time_s`.
    #[must_use]
    pub fn new(names: Vec<String>) -> Self {
        let columns = vec![Vec::new(); names.len()];
        Self { names, columns }
    }

    /// Reserves room for `rows` more rows in every column.
    pub fn reserve(&mut self, rows: usize) {
        for c in &mut self.columns {
            c.reserve(rows);
        }
    }

    /// Column names.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of rows.
    #[must_use]
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// True without rows.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends a row; values beyond the column count are ignored, missing ones are NaN.
    pub fn push(&mut self, row: &[f64]) {
        for (k, c) in self.columns.iter_mut().enumerate() {
            c.push(row.get(k).copied().unwrap_or(f64::NAN));
        }
    }

    /// A column by name.
    #[must_use]
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|k| self.columns[k].as_slice())
    }

    /// Writes the log as CSV.
    ///
    /// # Errors
    /// I/O errors of the file.
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
        writeln!(w, "{}", self.names.join(","))?;
        for r in 0..self.len() {
            let mut first = true;
            for c in &self.columns {
                if !first {
                    w.write_all(b",")?;
                }
                first = false;
                let v = c[r];
                if v.is_finite() {
                    write!(w, "{v}")?;
                }
            }
            w.write_all(b"\n")?;
        }
        w.flush()
    }

    /// Writes the log as MCAP.
    ///
    /// # Errors
    /// I/O or encoding errors, as text.
    #[cfg(feature = "mcap")]
    pub fn write_mcap(&self, path: &Path) -> Result<(), String> {
        use std::collections::BTreeMap;
        let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .create(std::io::BufWriter::new(file))
            .map_err(|e| e.to_string())?;
        let props: serde_json::Map<String, serde_json::Value> = self
            .names
            .iter()
            .map(|n| (n.clone(), serde_json::json!({"type": "number"})))
            .collect();
        let state_schema = serde_json::json!({"type": "object", "properties": props});
        let sid = w
            .add_schema(
                "omav.State",
                "jsonschema",
                state_schema.to_string().as_bytes(),
            )
            .map_err(|e| e.to_string())?;
        let state_ch = w
            .add_channel(sid, "/omav/state", "json", &BTreeMap::new())
            .map_err(|e| e.to_string())?;
        let pose_schema = serde_json::json!({
            "type": "object",
            "properties": {
                "timestamp": {"type": "object", "properties": {
                    "sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
                "frame_id": {"type": "string"},
                "pose": {"type": "object", "properties": {
                    "position": {"type": "object", "properties": {
                        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
                    "orientation": {"type": "object", "properties": {
                        "x": {"type": "number"}, "y": {"type": "number"},
                        "z": {"type": "number"}, "w": {"type": "number"}}}}}
            }
        });
        let pid = w
            .add_schema(
                "foxglove.PoseInFrame",
                "jsonschema",
                pose_schema.to_string().as_bytes(),
            )
            .map_err(|e| e.to_string())?;
        let mut pose_channels = Vec::new();
        for (topic, prefix) in [("/omav/pose_true", "true"), ("/omav/pose_setpoint", "sp")] {
            let keys = [
                format!("{prefix}_x_m"),
                format!("{prefix}_y_m"),
                format!("{prefix}_z_m"),
                format!("{prefix}_qx"),
                format!("{prefix}_qy"),
                format!("{prefix}_qz"),
                format!("{prefix}_qw"),
            ];
            let cols: Option<Vec<&[f64]>> = keys.iter().map(|k| self.column(k)).collect();
            if let Some(cols) = cols {
                let ch = w
                    .add_channel(pid, topic, "json", &BTreeMap::new())
                    .map_err(|e| e.to_string())?;
                pose_channels.push((ch, cols));
            }
        }
        let time = self.column("time_s").unwrap_or(&[]);
        for r in 0..self.len() {
            let t_ns = (time.get(r).copied().unwrap_or(0.0).max(0.0) * 1e9) as u64;
            let obj: serde_json::Map<String, serde_json::Value> = self
                .names
                .iter()
                .zip(&self.columns)
                .map(|(n, c)| {
                    let v = c[r];
                    (
                        n.clone(),
                        if v.is_finite() {
                            serde_json::json!(v)
                        } else {
                            serde_json::Value::Null
                        },
                    )
                })
                .collect();
            let header = mcap::records::MessageHeader {
                channel_id: state_ch,
                sequence: r as u32,
                log_time: t_ns,
                publish_time: t_ns,
            };
            w.write_to_known_channel(
                &header,
                serde_json::Value::Object(obj).to_string().as_bytes(),
            )
            .map_err(|e| e.to_string())?;
            for (ch, cols) in &pose_channels {
                let v: Vec<f64> = cols.iter().map(|c| c[r]).collect();
                if v.iter().any(|x| !x.is_finite()) {
                    continue;
                }
                let msg = serde_json::json!({
                    "timestamp": {"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000},
                    "frame_id": "world",
                    "pose": {
                        "position": {"x": v[0], "y": v[1], "z": v[2]},
                        "orientation": {"x": v[3], "y": v[4], "z": v[5], "w": v[6]}
                    }
                });
                let header = mcap::records::MessageHeader {
                    channel_id: *ch,
                    sequence: r as u32,
                    log_time: t_ns,
                    publish_time: t_ns,
                };
                w.write_to_known_channel(&header, msg.to_string().as_bytes())
                    .map_err(|e| e.to_string())?;
            }
        }
        w.finish().map_err(|e| e.to_string())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_has_header_and_time_column() {
        let mut log = Log::new(vec!["time_s".into(), "x_m".into()]);
        log.push(&[0.0, 1.5]);
        log.push(&[0.01, f64::NAN]);
        let dir = std::env::temp_dir().join(format!("omav-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("log.csv");
        log.write_csv(&p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text, "time_s,x_m\n0,1.5\n0.01,\n");
        assert_eq!(log.column("x_m").unwrap()[0], 1.5);
        assert!(log.column("nope").is_none());
    }

    #[cfg(feature = "mcap")]
    #[test]
    fn mcap_file_reads_back() {
        let mut names: Vec<String> = vec!["time_s".into()];
        for p in ["true", "sp"] {
            for k in ["x_m", "y_m", "z_m", "qx", "qy", "qz", "qw"] {
                names.push(format!("{p}_{k}"));
            }
        }
        let mut log = Log::new(names);
        for k in 0..10 {
            let mut row = vec![k as f64 * 0.01];
            for _ in 0..2 {
                row.extend([1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0]);
            }
            log.push(&row);
        }
        let dir = std::env::temp_dir().join(format!("omav-mcap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("log.mcap");
        log.write_mcap(&p).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let count = mcap::MessageStream::new(&bytes).unwrap().count();
        // 10 state messages and 10 of each pose.
        assert_eq!(count, 30);
    }
}
