//! The one error of navfuse's config readers (the sensor setup in this crate, the live
//! sources/sinks file in navfuse-live, the baseline filters' file in navfuse-baseline), and
//! the key positions it carries, taken from the TOML parser's spans.

use std::fmt::Write as _;
use std::ops::Range;

/// 1-based line and column (in characters) of a place in a config file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Position {
    pub line: usize,
    pub column: usize,
}

impl Position {
    /// The position of byte `offset` of `text` (clamped to the text, and to a char boundary).
    pub fn of_offset(text: &str, offset: usize) -> Position {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &text[..offset];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        Position {
            line: before.matches('\n').count() + 1,
            column: before[line_start..].chars().count() + 1,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// Not TOML, or not the reader's schema (an unknown key, a wrong type, a missing required
    /// key): the parser's own message, which quotes the line; `at` is where it points.
    #[error("{path}: {msg}")]
    Syntax {
        path: String,
        at: Option<Position>,
        msg: String,
    },
    /// A value, or a combination of keys, the reader does not accept.
    #[error("{}", invalid_text(path, at, value, key, msg))]
    Invalid {
        /// The file, or what else the values came from (`command line`, `live config`);
        /// empty for values built in code until [`ConfigError::in_file`] names them.
        path: String,
        /// Where the file sets `key` (or, for a key the file leaves out, the nearest table
        /// that it has); `None` for values that did not come from a file.
        at: Option<Position>,
        /// Section-qualified: `gnss.lever_arm_m`, `sources.imu_serial.rate_hz`; a top-level
        /// key is bare.
        key: String,
        /// The value as given, when the message is about one value: then the text reads
        /// ``path:line: `key` = value: msg``. Without one, `msg` is a sentence naming the key.
        value: Option<String>,
        msg: String,
    },
}

/// ``path:line: `key` = value: msg``, or `path:line: msg`; without a path (values built
/// in code that no caller has named yet) the message alone.
fn invalid_text(
    path: &str,
    at: &Option<Position>,
    value: &Option<String>,
    key: &str,
    msg: &str,
) -> String {
    let mut s = path.to_string();
    if let Some(p) = at {
        let _ = write!(s, ":{}", p.line);
    }
    if !s.is_empty() {
        s.push_str(": ");
    }
    match value {
        Some(v) => {
            let _ = write!(s, "`{key}` = {v}: {msg}");
        }
        None => s.push_str(msg),
    }
    s
}

impl ConfigError {
    /// The parser's error for the text of `path`, with the position its span points at.
    pub fn syntax(path: &str, text: &str, msg: &str, span: Option<Range<usize>>) -> ConfigError {
        ConfigError::Syntax {
            path: path.to_string(),
            at: span.map(|s| Position::of_offset(text, s.start)),
            msg: msg.trim_end().to_string(),
        }
    }

    /// A rule about `key` said in a sentence (`msg` names the key), for values that may have
    /// been built in code: no file and no position yet; [`ConfigError::in_file`] adds them.
    pub fn rule(key: impl Into<String>, msg: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            path: String::new(),
            at: None,
            key: key.into(),
            value: None,
            msg: msg.into(),
        }
    }

    /// This error as about the file `path` (or whatever the values came from), positioned at
    /// its key by `spans` when given. Only an [`ConfigError::Invalid`] without a path changes.
    pub fn in_file(mut self, path: &str, spans: Option<&Spans>) -> ConfigError {
        if let ConfigError::Invalid {
            path: p, at, key, ..
        } = &mut self
        {
            if p.is_empty() {
                *p = path.to_string();
                if at.is_none() {
                    *at = spans.and_then(|s| s.at(key));
                }
            }
        }
        self
    }

    /// The message alone, without the file and line.
    pub fn message(&self) -> String {
        match self {
            ConfigError::Read { source, .. } => source.to_string(),
            ConfigError::Syntax { msg, .. } => msg.clone(),
            ConfigError::Invalid {
                key,
                value: Some(v),
                msg,
                ..
            } => format!("`{key}` = {v}: {msg}"),
            ConfigError::Invalid { msg, .. } => msg.clone(),
        }
    }

    /// The section-qualified key the error is about, if it is about one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }

    /// Where in the file the error points, if it does.
    pub fn position(&self) -> Option<Position> {
        match self {
            ConfigError::Read { .. } => None,
            ConfigError::Syntax { at, .. } | ConfigError::Invalid { at, .. } => *at,
        }
    }
}

/// Where each key of a TOML text is, from the parser's spans (toml_edit keeps them), so that
/// a message about `gnss.lever_arm_m` names that key's own line, not the first line that
/// assigns some `lever_arm_m`.
pub struct Spans {
    text: String,
    doc: Option<toml_edit::ImDocument<String>>,
}

impl Spans {
    /// The spans of `text`; a text that does not parse has none (its syntax error says where).
    pub fn parse(text: &str) -> Spans {
        Spans {
            text: text.to_string(),
            doc: toml_edit::ImDocument::parse(text.to_string()).ok(),
        }
    }

    /// The position of the dotted `key` (`gnss.heading.gate_probability`; a bare key is
    /// top-level). A key the text does not set gives the deepest table on its path that it
    /// has (its header), and `None` when not even the first one is there.
    pub fn at(&self, key: &str) -> Option<Position> {
        let doc = self.doc.as_ref()?;
        let mut table: &dyn toml_edit::TableLike = doc.as_table();
        let mut found = None;
        for part in key.split('.') {
            let Some((k, item)) = table.get_key_value(part) else {
                break;
            };
            // A table's header (or a dotted key's first part) where it has one, else the key.
            let span = item
                .as_table()
                .and_then(|t| t.span())
                .or_else(|| k.span())
                .or_else(|| item.span());
            if let Some(s) = span {
                found = Some(Position::of_offset(&self.text, s.start));
            }
            match item.as_table_like() {
                Some(t) => table = t,
                None => break,
            }
        }
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_count_lines_and_characters() {
        let t = "a = 1\n[b]\n é = 2\n";
        assert_eq!(Position::of_offset(t, 0), Position { line: 1, column: 1 });
        assert_eq!(
            Position::of_offset(t, t.find('=').expect("an =")),
            Position { line: 1, column: 3 }
        );
        let e = t.find('é').expect("an é");
        assert_eq!(
            Position::of_offset(t, e + 2),
            Position { line: 3, column: 3 }
        );
        // Inside a character, and past the end: clamped.
        assert_eq!(Position::of_offset(t, e + 1).column, 2);
        assert_eq!(Position::of_offset(t, 1000).line, 4);
    }

    #[test]
    fn keys_are_found_in_their_own_table() {
        let t = "[odometer]\nlever_arm_m = [0, 0, 0]\n\n[gnss]\n  lever_arm_m = [1, 0, 0]\nheading.enabled = true\n[gnss.x]\ny = { z = 1 }\n";
        let s = Spans::parse(t);
        let line = |k: &str| s.at(k).map(|p| (p.line, p.column));
        assert_eq!(line("odometer.lever_arm_m"), Some((2, 1)));
        assert_eq!(line("gnss.lever_arm_m"), Some((5, 3)));
        assert_eq!(line("gnss.heading.enabled"), Some((6, 9)));
        assert_eq!(line("gnss.x.y.z"), Some((8, 7)));
        // Absent keys: the deepest table there is; nothing at all: none.
        assert_eq!(line("gnss.pos_std_m"), Some((4, 1)));
        assert_eq!(line("gnss.x.w"), Some((7, 1)));
        assert_eq!(line("zupt.enabled"), None);
        assert_eq!(Spans::parse("a = [").at("a"), None);
    }
}
