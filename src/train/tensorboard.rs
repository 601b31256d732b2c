//! TensorBoard's event files, written in plain Rust: every numeric key of
//! `metrics.jsonl` as a scalar per generation, with env steps as the step,
//! under `train/KEY` (`eval/REST` for `eval_REST`), in
//! `RUN/tb/events.out.tfevents.<unix time>.shes`.
//!
//! The file is TFRecord framing (length, masked CRC-32C of the length,
//! data, masked CRC-32C of the data) around `Event` protobuf messages
//! (tensorflow/core/util/event.proto): `wall_time` (1, double), `step` (2,
//! int64), `file_version` (3, string) or `summary` (5), whose `Value`s are
//! `tag` (1, string) and `simple_value` (2, float).
//!
//! The file is derived from `metrics.jsonl`: a session rewrites it from the
//! metrics it keeps (so a resume after a kill has no duplicate steps), then
//! appends one event per generation.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// The folder in a run that TensorBoard reads.
pub const DIR: &str = "tb";

/// CRC-32C (Castagnoli, reflected 0x82F63B78), as TFRecord checks records.
pub fn crc32c(data: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ 0x82F6_3B78
                } else {
                    c >> 1
                };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    let mut crc = !0u32;
    for &b in data {
        crc = TABLE[((crc ^ b as u32) & 0xff) as usize] ^ (crc >> 8);
    }
    !crc
}

/// TFRecord's masked CRC (a CRC of data holding CRCs is otherwise weak).
fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c(data);
    (c.rotate_right(15)).wrapping_add(0xa282_ead8)
}

/// One TFRecord around `data`.
fn record(out: &mut Vec<u8>, data: &[u8]) {
    let len = (data.len() as u64).to_le_bytes();
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A length-delimited field (wire type 2).
fn bytes_field(out: &mut Vec<u8>, field: u64, data: &[u8]) {
    varint(out, field << 3 | 2);
    varint(out, data.len() as u64);
    out.extend_from_slice(data);
}

/// An `Event` of `wall_time` and `step`, with the summary `values` (tag,
/// value) or, when `None`, the file version that opens every file.
fn event(wall_time: f64, step: u64, values: Option<&[(String, f32)]>) -> Vec<u8> {
    let mut e = Vec::new();
    varint(&mut e, 1 << 3 | 1);
    e.extend_from_slice(&wall_time.to_le_bytes());
    varint(&mut e, 2 << 3);
    varint(&mut e, step);
    match values {
        None => bytes_field(&mut e, 3, b"brain.Event:2"),
        Some(values) => {
            let mut summary = Vec::new();
            for (tag, value) in values {
                let mut v = Vec::new();
                bytes_field(&mut v, 1, tag.as_bytes());
                varint(&mut v, 2 << 3 | 5);
                v.extend_from_slice(&value.to_le_bytes());
                bytes_field(&mut summary, 1, &v);
            }
            bytes_field(&mut e, 5, &summary);
        }
    }
    e
}

/// TensorBoard's name for a metrics key.
pub fn tag(key: &str) -> String {
    match key.strip_prefix("eval_") {
        Some(rest) => format!("eval/{rest}"),
        None => format!("train/{key}"),
    }
}

/// The numeric keys of one metrics line as (tag, value), in key order, and
/// its env steps (the step); `None` for a line without `env_steps`.
fn scalars(line: &serde_json::Value) -> Option<(u64, Vec<(String, f32)>)> {
    let fields = line.as_object()?;
    let step = fields.get("env_steps")?.as_u64()?;
    let mut values: Vec<(String, f32)> = fields
        .iter()
        .filter(|(_, v)| v.is_number())
        .filter_map(|(k, v)| Some((tag(k), v.as_f64()? as f32)))
        .collect();
    values.sort_by(|a, b| a.0.cmp(&b.0));
    Some((step, values))
}

fn unix_time() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The run's event file: the one it holds, else a new name.
fn file_of(run: &Path) -> Result<PathBuf> {
    let dir = run.join(DIR);
    if let Ok(entries) = std::fs::read_dir(&dir) {
        let mut ours: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("events.out.tfevents.") && n.ends_with(".shes"))
            })
            .collect();
        ours.sort();
        if let Some(p) = ours.pop() {
            return Ok(p);
        }
    }
    Ok(dir.join(format!("events.out.tfevents.{}.shes", unix_time() as u64)))
}

/// Appends one event per generation to a run's event file, opened for each
/// event ([`crate::fsutil::append`]).
pub struct Writer {
    path: PathBuf,
}

impl Writer {
    /// Rewrites the run's event file from its `metrics.jsonl` (its wall
    /// times spaced by each generation's `wall_s`, ending now), to append to.
    pub fn rebuild(run: &Path) -> Result<Writer> {
        let path = file_of(run)?;
        let metrics = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap_or_default();
        let lines: Vec<serde_json::Value> = metrics
            .lines()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect();
        // A file that already holds every line (a sweep's next step) is
        // appended to, not replaced under a TensorBoard reading it.
        let steps: Vec<u64> = lines.iter().filter_map(|l| Some(scalars(l)?.0)).collect();
        if let Ok(events) = read(&path) {
            let mut held: Vec<u64> = events.iter().map(|e| e.0).collect();
            held.dedup();
            if held == steps {
                return Ok(Writer { path });
            }
        }
        let total: f64 = lines.iter().filter_map(|l| l["wall_s"].as_f64()).sum();
        let mut t = unix_time() - total;
        let mut bytes = Vec::new();
        record(&mut bytes, &event(t, 0, None));
        for line in &lines {
            t += line["wall_s"].as_f64().unwrap_or(0.0);
            if let Some((step, values)) = scalars(line) {
                record(&mut bytes, &event(t, step, Some(&values)));
            }
        }
        std::fs::create_dir_all(run.join(DIR))
            .with_context(|| format!("cannot create {}", run.join(DIR).display()))?;
        crate::fsutil::write_atomically(&path, &bytes)?;
        Ok(Writer { path })
    }

    /// Appends `line` (a metrics line) as of now.
    pub fn append(&mut self, line: &serde_json::Value) -> Result<()> {
        let Some((step, values)) = scalars(line) else {
            return Ok(());
        };
        let mut bytes = Vec::new();
        record(&mut bytes, &event(unix_time(), step, Some(&values)));
        crate::fsutil::append(&self.path, &bytes)
    }
}

/// The scalars of an event file as (step, tag, value), in file order:
/// what [`Writer`] wrote, read back (for tests and tools). Records whose
/// CRCs do not match are an error.
pub fn read(path: &Path) -> Result<Vec<(u64, String, f32)>> {
    let bytes = crate::fsutil::read_bytes(path)?;
    let bad = || anyhow::anyhow!("{}: not a well-formed event file", path.display());
    let mut out = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        let take = |from: usize, n: usize| {
            let end = from.checked_add(n).ok_or_else(bad)?;
            bytes.get(from..end).ok_or_else(bad)
        };
        let len_bytes = take(at, 8)?;
        let len = u64::from_le_bytes(len_bytes.try_into().unwrap()) as usize;
        let crc = u32::from_le_bytes(take(at + 8, 4)?.try_into().unwrap());
        anyhow::ensure!(crc == masked_crc(len_bytes), bad());
        let data = take(at + 12, len)?;
        let end = (at + 12).checked_add(len).ok_or_else(bad)?;
        let crc = u32::from_le_bytes(take(end, 4)?.try_into().unwrap());
        anyhow::ensure!(crc == masked_crc(data), bad());
        decode_event(data, &mut out).ok_or_else(bad)?;
        at += 16 + len;
    }
    Ok(out)
}

/// One protobuf field: its number, and its varint or its bytes.
enum Field<'a> {
    Varint(u64),
    Fixed(&'a [u8]),
    Bytes(&'a [u8]),
}

fn read_varint(data: &[u8], at: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let b = *data.get(*at)?;
        *at += 1;
        v |= ((b & 0x7f) as u64) << shift;
        if b < 0x80 {
            return Some(v);
        }
    }
    None
}

fn fields(data: &[u8]) -> Option<Vec<(u64, Field<'_>)>> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < data.len() {
        let key = read_varint(data, &mut at)?;
        let field = match key & 7 {
            0 => Field::Varint(read_varint(data, &mut at)?),
            1 | 5 => {
                let n = if key & 7 == 1 { 8 } else { 4 };
                let f = data.get(at..at + n)?;
                at += n;
                Field::Fixed(f)
            }
            2 => {
                let n = read_varint(data, &mut at)? as usize;
                let f = data.get(at..at + n)?;
                at += n;
                Field::Bytes(f)
            }
            _ => return None,
        };
        out.push((key >> 3, field));
    }
    Some(out)
}

fn decode_event(data: &[u8], out: &mut Vec<(u64, String, f32)>) -> Option<()> {
    let event = fields(data)?;
    let step = event.iter().find_map(|(n, f)| match (n, f) {
        (2, Field::Varint(s)) => Some(*s),
        _ => None,
    });
    for (n, f) in &event {
        let (5, Field::Bytes(summary)) = (n, f) else {
            continue;
        };
        for (n, f) in fields(summary)? {
            let (1, Field::Bytes(value)) = (n, f) else {
                continue;
            };
            let (mut tag, mut simple) = (None, None);
            for (n, f) in fields(value)? {
                match (n, f) {
                    (1, Field::Bytes(t)) => tag = Some(String::from_utf8(t.to_vec()).ok()?),
                    (2, Field::Fixed(v)) => simple = Some(f32::from_le_bytes(v.try_into().ok()?)),
                    _ => {}
                }
            }
            out.push((step.unwrap_or(0), tag?, simple?));
        }
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_of_the_standard_check_string() {
        // RFC 3720's check value for CRC-32C.
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
    }

    #[test]
    fn metrics_keys_become_train_and_eval_tags() {
        assert_eq!(
            tag("primitive_fitness_mean"),
            "train/primitive_fitness_mean"
        );
        assert_eq!(tag("eval_score_best"), "eval/score_best");
        let line = serde_json::json!({
            "generation": 3, "env_steps": 1920, "eval_score": 0.5,
            "bits_switch": {"generation": 2}, "name": "x"
        });
        let (step, values) = scalars(&line).unwrap();
        assert_eq!(step, 1920);
        let tags: Vec<&str> = values.iter().map(|(t, _)| t.as_str()).collect();
        assert_eq!(tags, ["eval/score", "train/env_steps", "train/generation"]);
    }

    #[test]
    fn a_rebuilt_file_reads_back_and_appends() {
        let dir = std::env::temp_dir().join(format!("shes-tb-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let lines = [
            r#"{"generation":1,"env_steps":100,"wall_s":2.0,"x":1.5}"#,
            r#"{"generation":2,"env_steps":200,"wall_s":2.0,"x":-2.25,"eval_score":3.0}"#,
        ];
        std::fs::write(dir.join("metrics.jsonl"), lines.join("\n") + "\n").unwrap();
        let mut w = Writer::rebuild(&dir).unwrap();
        w.append(&serde_json::json!({"generation": 3, "env_steps": 300, "x": 7.0}))
            .unwrap();
        let read = read(&file_of(&dir).unwrap()).unwrap();
        let x: Vec<(u64, f32)> = read
            .iter()
            .filter(|(_, t, _)| t == "train/x")
            .map(|(s, _, v)| (*s, *v))
            .collect();
        assert_eq!(x, [(100, 1.5), (200, -2.25), (300, 7.0)]);
        assert!(read.contains(&(200, "eval/score".into(), 3.0)));
        // A rebuild keeps the file's name and drops nothing it should keep.
        let name = file_of(&dir).unwrap();
        Writer::rebuild(&dir).unwrap();
        assert_eq!(file_of(&dir).unwrap(), name);
        assert_eq!(read_steps(&name), [100, 200]);
        // A damaged record is an error, not a wrong number.
        let mut bytes = std::fs::read(&name).unwrap();
        let last = bytes.len() - 6;
        bytes[last] ^= 1;
        std::fs::write(&name, bytes).unwrap();
        assert!(super::read(&name).is_err());
    }

    fn read_steps(path: &Path) -> Vec<u64> {
        let mut steps: Vec<u64> = read(path).unwrap().iter().map(|r| r.0).collect();
        steps.dedup();
        steps
    }
}
