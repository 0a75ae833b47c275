//! Configuration errors that point at the file and line they come from.

use std::fmt;

/// A scenario or study that cannot be used as written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// Where the bad input came from: a file path or `--set`.
    pub origin: Option<String>,
    /// 1-based line in the file, where known.
    pub line: Option<usize>,
    pub message: String,
}

impl ConfigError {
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            origin: None,
            line: None,
            message: message.into(),
        }
    }

    pub fn at(origin: impl Into<String>, line: Option<usize>, message: impl Into<String>) -> Self {
        Self {
            origin: Some(origin.into()),
            line,
            message: message.into(),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.origin, self.line) {
            (Some(o), Some(l)) => write!(f, "{o}:{l}: {}", self.message),
            (Some(o), None) => write!(f, "{o}: {}", self.message),
            _ => write!(f, "{}", self.message),
        }
    }
}

impl std::error::Error for ConfigError {}

/// How a suggestion is quoted: a key (`` `x` ``), a text value (`"x"`) or a
/// section (`[x]`).
#[derive(Clone, Copy, Debug)]
pub enum Quote {
    Key,
    Text,
    Section,
}

/// The one "did you mean" builder: ` (did you mean `x`?)` for the candidate
/// nearest `word`, or nothing when none is close.
pub fn did_you_mean<'a>(
    word: &str,
    candidates: impl IntoIterator<Item = &'a str>,
    quote: Quote,
) -> String {
    nearest(word, candidates).map_or(String::new(), |s| {
        let quoted = match quote {
            Quote::Key => format!("`{s}`"),
            Quote::Text => format!("\"{s}\""),
            Quote::Section => format!("[{s}]"),
        };
        format!(" (did you mean {quoted}?)")
    })
}

/// The candidate closest to `word` by edit distance, if any is close enough
/// to be a plausible typo.
pub fn nearest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| {
            // A word that is a unit-less prefix of a key (`h1` for `h1_mm`) counts as close.
            let d = if c.starts_with(word) && !word.is_empty() {
                1
            } else {
                edit_distance(word, c)
            };
            (d, c)
        })
        .filter(|(d, c)| *d <= (c.len().max(word.len()) / 2).max(2))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Levenshtein distance between two strings, by characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_close_keys_only() {
        assert_eq!(nearest("h1", ["h1_mm", "h2_mm", "w_mm"]), Some("h1_mm"));
        assert_eq!(nearest("linsk", ["links", "h1_mm"]), Some("links"));
        assert_eq!(nearest("zzzzzzzz", ["links", "h1_mm"]), None);
    }
}
