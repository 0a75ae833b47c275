//! A parsed TOML file that remembers where each key was written.

use toml_edit::{Document, Item, Table};

use super::ConfigError;

/// A TOML document with its origin, for errors that name file and line.
pub struct Source {
    pub origin: String,
    text: String,
    doc: Document<String>,
}

impl Source {
    /// Parses `text`, read from `origin` (a path, or a name like `<built-in>`).
    pub fn parse(origin: &str, text: &str) -> Result<Self, ConfigError> {
        let doc = Document::parse(text.to_string()).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start));
            ConfigError::at(origin, line, format!("not valid TOML: {}", e.message()))
        })?;
        Ok(Self {
            origin: origin.to_string(),
            text: text.to_string(),
            doc,
        })
    }

    /// Reads and parses a file.
    pub fn read(path: &std::path::Path) -> Result<Self, ConfigError> {
        let origin = path.display().to_string();
        let text = crate::limits::read_input(path)
            .map_err(|e| ConfigError::at(&origin, None, format!("cannot read the file: {e}")))?;
        Self::parse(&origin, &text)
    }

    pub fn root(&self) -> &Table {
        self.doc.as_table()
    }

    /// 1-based line of key `key` in `table`.
    pub fn key_line(&self, table: &Table, key: &str) -> Option<usize> {
        let span = table.key(key)?.span()?;
        Some(line_of(&self.text, span.start))
    }

    /// 1-based line of an item.
    pub fn item_line(&self, item: &Item) -> Option<usize> {
        item.span().map(|s| line_of(&self.text, s.start))
    }

    /// An error at key `key` of `table`.
    pub fn error(&self, table: &Table, key: &str, message: impl Into<String>) -> ConfigError {
        ConfigError::at(&self.origin, self.key_line(table, key), message)
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}
