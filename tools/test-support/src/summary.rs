//! A process's JSON summary line (`--summary-json`) and the numbers in it.

/// The last line of `text` that starts with `{`, parsed; `what` names the process.
///
/// # Panics
/// If there is no such line or it is not JSON.
#[must_use]
pub fn summary(text: &str, what: &str) -> serde_json::Value {
    let line = text
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON summary from {what} in {text:?}"));
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{what}'s summary: {e}: {line}"))
}

/// The number at `path` (object keys) in `v`.
///
/// # Panics
/// If it is missing or not a number.
#[must_use]
pub fn number(v: &serde_json::Value, path: &[&str]) -> f64 {
    let mut at = v;
    for k in path {
        at = &at[*k];
    }
    at.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number in {v}"))
}
