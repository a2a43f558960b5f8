//! `--set key.path=value`: the value parsed as TOML (a bare word as a string) and written into
//! the case table, through tables by name and arrays of tables by index; parse errors with the
//! nearest valid key.

use crate::error::{Error, Result};

pub(super) fn parse_error(origin: &str, msg: &str) -> Error {
    let mut m = format!("{origin}: {}", msg.trim_end());
    if let Some(hint) = did_you_mean(msg) {
        m.push_str(&format!("\n  did you mean `{hint}`?"));
    }
    Error::Input(m)
}

/// From serde's "unknown field `x`, expected one of `a`, `b`", the nearest expected name.
fn did_you_mean(msg: &str) -> Option<String> {
    let rest = msg.split("unknown field `").nth(1)?;
    let (unknown, rest) = rest.split_once('`')?;
    let expected: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
    expected
        .into_iter()
        .map(|e| (strsim::jaro_winkler(unknown, e), e))
        .filter(|(s, _)| *s > 0.7)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, e)| e.to_string())
}

/// Applies one `key.path=value` to the table; returns the key path.
pub(super) fn apply_override(table: &mut toml::Table, o: &str) -> Result<String> {
    let (key, raw) = o
        .split_once('=')
        .ok_or_else(|| Error::Input(format!("--set {o}: expected key.path=value, e.g. --set resolution.dx=0.025")))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() || key.split('.').any(|p| p.is_empty()) {
        return Err(Error::Input(format!("--set {o}: the key path `{key}` is malformed")));
    }
    // The value in TOML syntax; a bare word (no quotes) is taken as a string.
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").unwrap(),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    // Walk tables by name and arrays of tables by index (`setup.body.0.motion.kind=fixed`).
    let mut root = toml::Value::Table(std::mem::take(table));
    let walked = set_path(&mut root, &parts, value, o);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    walked?;
    Ok(key.to_string())
}

fn set_path(root: &mut toml::Value, parts: &[&str], value: toml::Value, o: &str) -> Result<()> {
    let mut cur = root;
    for (k, part) in parts.iter().enumerate() {
        let path = || parts[..=k].join(".");
        let last = k + 1 == parts.len();
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), value);
                    break;
                }
                t.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let idx: usize = part.parse().map_err(|_| {
                    Error::Input(format!(
                        "--set {o}: `{}` is a list; name an element by its index, e.g. `{}.0`",
                        parts[..k].join("."),
                        parts[..k].join(".")
                    ))
                })?;
                let len = a.len();
                let el = a.get_mut(idx).ok_or_else(|| {
                    Error::Input(format!(
                        "--set {o}: `{}` has {len} element(s); index {idx} is out of range",
                        parts[..k].join(".")
                    ))
                })?;
                if last {
                    *el = value;
                    break;
                }
                el
            }
            _ => return Err(Error::Input(format!("--set {o}: `{}` is a value, not a section", parts[..k].join(".")))),
        };
        if !(cur.is_table() || cur.is_array()) {
            return Err(Error::Input(format!("--set {o}: `{}` is a value, not a section", path())));
        }
    }
    Ok(())
}
