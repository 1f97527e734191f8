//! Positions in the text of a map: the one line counter of the loader ([`Lines`]), and the
//! recovery of the key and the section around a serde-stage error ([`serde_error`]), whose
//! message knows only a byte span.
//!
//! Nothing here panics: every slice of the text is taken with `get` or at offsets found in it.

use std::ops::Range;

use super::{MapError, MapErrorKind};

/// Line numbers of byte offsets in one text. Every line number the loader reports comes from
/// here, so the serde stage, validation and the "add it at the end" errors count alike.
pub(super) struct Lines {
    /// Byte offsets of every `\n`, ascending.
    newlines: Vec<usize>,
    /// Length of the text in bytes.
    len: usize,
}

impl Lines {
    /// The line index of `text`.
    pub(super) fn new(text: &str) -> Self {
        Lines {
            newlines: text
                .bytes()
                .enumerate()
                .filter(|&(_, b)| b == b'\n')
                .map(|(i, _)| i)
                .collect(),
            len: text.len(),
        }
    }

    /// The 1-based line of the byte at `offset` (an offset past the end counts as the end).
    pub(super) fn of(&self, offset: usize) -> usize {
        // Lines before `offset` = newlines before it; binary search keeps big maps fast.
        self.newlines.partition_point(|&nl| nl < offset) + 1
    }

    /// The line where a span starts.
    pub(super) fn of_span(&self, span: &Range<usize>) -> usize {
        self.of(span.start)
    }

    /// The last line (the line of the last byte; 1 for an empty text): where a missing
    /// `[[signal]]` would be added.
    pub(super) fn last(&self) -> usize {
        self.of(self.len.saturating_sub(1))
    }
}

/// Turn a serde-stage error into a [`MapError`], recovering the key and the subject
/// (`[device]` / `signal "name"`) from the text around the error's span.
pub(super) fn serde_error(file: &str, text: &str, lines: &Lines, e: &toml::de::Error) -> MapError {
    let msg = e.message();
    let span = e.span();
    let offset = span.as_ref().map_or(0, |s| s.start);
    let line = if span.is_some() { lines.of(offset) } else { 0 };
    let subject = subject_at(text, lines.of(offset));
    let (key, kind) = if let Some(rest) = msg.strip_prefix("unknown field `") {
        let key = rest.split('`').next().unwrap_or("").to_string();
        let expected = rest
            .split_once("expected ")
            .map_or_else(String::new, |(_, ex)| ex.replace('`', ""));
        (key, MapErrorKind::UnknownKey { expected })
    } else if msg == "duplicate key" {
        let key = span
            .as_ref()
            .and_then(|s| text.get(s.clone()))
            .unwrap_or("")
            .trim()
            .trim_matches('"')
            .to_string();
        (key, MapErrorKind::DuplicateKey)
    } else if let Some(rest) = msg.strip_prefix("invalid type: ") {
        (
            key_before(text, offset),
            MapErrorKind::WrongType(plain_types(rest)),
        )
    } else if msg.starts_with("invalid value") || msg.starts_with("missing field") {
        (
            key_before(text, offset),
            MapErrorKind::Malformed(plain_types(msg)),
        )
    } else {
        (
            key_before(text, offset),
            MapErrorKind::Syntax(msg.to_string()),
        )
    };
    MapError {
        file: file.to_string(),
        line,
        subject,
        key,
        kind,
    }
}

/// `text` with the line holding `offset` blanked (spaces, so that every later offset and
/// line stays where it was), if that line is one plain `key = value` pair whose value ends
/// on the line: how an unknown key is set aside so that the rest of the file is still
/// checked. None for a table header or a value that may continue on later lines.
pub(super) fn without_key_line(text: &str, offset: usize) -> Option<String> {
    let start = text.get(..offset)?.rfind('\n').map_or(0, |i| i + 1);
    let end = text
        .get(offset..)?
        .find('\n')
        .map_or(text.len(), |i| offset + i);
    let line = text.get(start..end)?;
    let (key, value) = line.split_once('=')?;
    let key = key.trim();
    let value = value.trim();
    let plain_key = !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '"' | ' '));
    // A multi-line string, array or inline table may go on past this line.
    let single_line = !value.contains("\"\"\"")
        && !value.contains("'''")
        && value.matches('[').count() == value.matches(']').count()
        && value.matches('{').count() == value.matches('}').count();
    if !(plain_key && single_line) {
        return None;
    }
    let mut out = String::with_capacity(text.len());
    out.push_str(&text[..start]);
    for c in line.chars() {
        // As many spaces as the character's bytes: every later byte offset stays.
        let blank = if c == '\r' {
            "\r"
        } else {
            &"    "[..c.len_utf8()]
        };
        out.push_str(blank);
    }
    out.push_str(&text[end..]);
    Some(out)
}

/// serde's Rust type names in the words of the file.
fn plain_types(msg: &str) -> String {
    msg.replace("expected i64", "expected an integer")
        .replace("expected f64", "expected a number")
}

/// The key of the `key = value` pair whose value starts at `offset`.
fn key_before(text: &str, offset: usize) -> String {
    let before = text.get(..offset).unwrap_or("");
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let segment = &before[line_start..];
    let Some(eq) = segment.rfind('=') else {
        return String::new();
    };
    let head = segment[..eq].trim_end();
    let key: String = head
        .chars()
        .rev()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-' || *c == '"')
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    key.trim_matches('"').to_string()
}

/// `[device]`, `device #N`, `[plant…]`, `signal "name"` or `signal #N` for the section containing line `line`.
fn subject_at(text: &str, line: usize) -> String {
    let mut subject = String::new();
    let mut signal_index = 0usize;
    let mut device_index = 0usize;
    for line in text.lines().take(line) {
        let line = line.trim();
        if line.starts_with("[[") {
            if line.starts_with("[[signal]]") {
                signal_index += 1;
                subject = format!("signal #{signal_index}");
            } else if line.starts_with("[[device]]") {
                device_index += 1;
                subject = format!("device #{device_index}");
            } else {
                subject.clear();
            }
        } else if line.starts_with('[') {
            subject = if line.starts_with("[device]") {
                "[device]".to_string()
            } else if line.starts_with("[plant") {
                line.split_inclusive(']').next().unwrap_or("").to_string()
            } else {
                String::new()
            };
        }
    }
    // Prefer the signal's name when the block has a plain `name = "..."` line.
    if signal_index > 0
        && subject.starts_with("signal #")
        && let Some(name) = block_name(text, signal_index)
    {
        subject = format!("signal \"{name}\"");
    }
    subject
}

/// The `name = "..."` of the `index`-th (1-based) `[[signal]]` block, if plainly written.
fn block_name(text: &str, index: usize) -> Option<String> {
    let mut current = 0usize;
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            if current == index {
                return None;
            }
            if line.starts_with("[[signal]]") {
                current += 1;
            }
            continue;
        }
        if current == index
            && let Some(rest) = line.strip_prefix("name")
            && let Some(value) = rest.trim_start().strip_prefix('=')
            && let Some(inner) = value.trim().strip_prefix('"')
            && let Some(end) = inner.find('"')
        {
            return Some(inner[..end].to_string());
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::Lines;

    #[test]
    fn lines_count_from_one_and_end_at_the_last_line() {
        // (text, offset, its line, the last line): the last line is where `str::lines`
        // stops, so a trailing newline does not open a line of its own.
        let cases = [
            ("", 0, 1, 1),
            ("\n", 0, 1, 1),
            ("a", 5, 1, 1),
            ("a\nb", 1, 1, 2),
            ("a\nb", 2, 2, 2),
            ("a\nb\n", 4, 3, 2),
            ("a\r\n\r\nb\r\n", 5, 3, 3),
        ];
        for (text, offset, line, last) in cases {
            let lines = Lines::new(text);
            assert_eq!(lines.of(offset), line, "{text:?} at {offset}");
            assert_eq!(lines.last(), last, "{text:?}");
            assert_eq!(lines.last(), text.lines().count().max(1), "{text:?}");
        }
    }
}
