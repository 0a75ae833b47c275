//! Reading tracking files as exported by video trackers (Kinovea, Tracker):
//! `,`, `;` or tab delimiters, decimal commas under `;`, an optional units
//! row, blank cells. Cells are parsed lazily, column by column, so a text
//! column nobody asks for does no harm.

use crate::scenario::ConfigError;

/// A delimited text file: its header, optional units row and raw cells.
#[derive(Clone, Debug)]
pub struct Table {
    /// The file path, for messages.
    pub origin: String,
    pub headers: Vec<String>,
    /// The units row under the header, when the file has one.
    pub units: Option<Vec<String>>,
    /// Data rows: 1-based file line and trimmed cells.
    rows: Vec<(usize, Vec<String>)>,
    /// Whether `,` inside a cell is a decimal separator.
    decimal_comma: bool,
}

/// One numeric column: a value per row, `None` where the cell is blank.
#[derive(Clone, Debug)]
pub struct Column {
    pub name: String,
    pub values: Vec<Option<f64>>,
}

impl Table {
    /// Reads `path`; `origin` is how messages name it.
    pub fn read(path: &std::path::Path) -> Result<Self, ConfigError> {
        let origin = path.display().to_string();
        let text = crate::limits::read_input(path)
            .map_err(|e| ConfigError::at(&origin, None, format!("cannot read: {e}")))?;
        Self::parse(&origin, &text)
    }

    /// Parses file text: the first non-blank line is the header; the
    /// delimiter is `;` or tab if the header has one, else `,`. Cells are
    /// read as RFC 4180 says (the `csv` crate: `"1;2"` is one cell), and a
    /// row whose cell count differs from the header's is refused with its
    /// line, since its cells would be read under the wrong columns.
    pub fn parse(origin: &str, text: &str) -> Result<Self, ConfigError> {
        let text = text.trim_start_matches('\u{feff}');
        let head = text
            .lines()
            .find(|l| !l.trim().is_empty())
            .ok_or_else(|| ConfigError::at(origin, None, "the file is empty"))?;
        let delim = [';', '\t']
            .into_iter()
            .find(|d| head.contains(*d))
            .unwrap_or(',');
        let mut reader = csv::ReaderBuilder::new()
            .delimiter(delim as u8)
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let mut records = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|e| {
                let line = e.position().map(|p| p.line() as usize);
                ConfigError::at(origin, line, format!("not a delimited row: {e}"))
            })?;
            if record.iter().all(|c| c.is_empty()) {
                continue;
            }
            let line = record.position().map_or(0, |p| p.line() as usize);
            records.push((line, record.iter().map(String::from).collect::<Vec<_>>()));
        }
        let headers = records.remove(0).1;
        let delim_name = match delim {
            ';' => "\";\"",
            '\t' => "tab",
            _ => "\",\"",
        };
        if let Some((line, cells)) = records.iter().find(|(_, c)| c.len() != headers.len()) {
            return Err(ConfigError::at(
                origin,
                Some(*line),
                format!(
                    "this row has {} cells, the header {} (delimiter {delim_name}): its values would fall under the wrong columns",
                    cells.len(),
                    headers.len()
                ),
            ));
        }
        let decimal_comma = delim != ',';
        let mut rows = records;
        // A units row: no cell of it reads as a number ("s; deg; mm").
        let units = match rows.first() {
            Some((_, cells))
                if cells
                    .iter()
                    .all(|c| c.is_empty() || number(c, decimal_comma).is_none()) =>
            {
                Some(rows.remove(0).1)
            }
            _ => None,
        };
        Ok(Self {
            origin: origin.to_string(),
            headers,
            units,
            rows,
            decimal_comma,
        })
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The file line of data row `i`.
    pub fn line(&self, i: usize) -> usize {
        self.rows[i].0
    }

    /// The numeric column headed `name`; a missing column names those
    /// present, a cell that is not a number names its line and column.
    pub fn column(&self, name: &str) -> Result<Column, ConfigError> {
        let idx = self.headers.iter().position(|h| h == name).ok_or_else(|| {
            let hint = crate::scenario::nearest(name, self.headers.iter().map(|s| s.as_str()))
                .map(|s| format!(" (did you mean \"{s}\"?)"))
                .unwrap_or_default();
            ConfigError::at(
                &self.origin,
                None,
                format!(
                    "no column \"{name}\"{hint}; the columns are {}",
                    self.headers
                        .iter()
                        .map(|h| format!("\"{h}\""))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        })?;
        let mut values = Vec::with_capacity(self.rows.len());
        for (line, cells) in &self.rows {
            let cell = cells.get(idx).map_or("", |c| c.as_str());
            if cell.is_empty() {
                values.push(None);
                continue;
            }
            let x = number(cell, self.decimal_comma).ok_or_else(|| {
                ConfigError::at(
                    &self.origin,
                    Some(*line),
                    format!("column \"{name}\": \"{cell}\" is not a number"),
                )
            })?;
            if x.abs() > MAX_MEASURED {
                return Err(ConfigError::at(
                    &self.origin,
                    Some(*line),
                    format!("column \"{name}\": {cell} is no measurement (beyond ±{MAX_MEASURED:e} in any unit)"),
                ));
            }
            values.push(Some(x));
        }
        Ok(Column {
            name: name.to_string(),
            values,
        })
    }
}

/// Largest magnitude a tracked value may have: a position in pixels or mm,
/// an angle or a time beyond it is a damaged file, and squaring it in a
/// misfit would overflow.
const MAX_MEASURED: f64 = 1e15;

/// A finite number, with `,` read as the decimal point where allowed.
fn number(cell: &str, decimal_comma: bool) -> Option<f64> {
    let s = if decimal_comma {
        cell.replace(',', ".")
    } else {
        cell.to_string()
    };
    s.parse::<f64>().ok().filter(|x| x.is_finite())
}

/// The times of `column`: present in every row and strictly increasing;
/// an unsorted or repeated time names its line.
pub fn times(table: &Table, column: &Column) -> Result<Vec<f64>, ConfigError> {
    let mut out = Vec::with_capacity(column.values.len());
    for (i, v) in column.values.iter().enumerate() {
        let t = v.ok_or_else(|| {
            ConfigError::at(
                &table.origin,
                Some(table.line(i)),
                format!("the time column \"{}\" is blank", column.name),
            )
        })?;
        if let Some(&prev) = out.last() {
            if !(t > prev) {
                let what = if t == prev {
                    "repeats"
                } else {
                    "goes backwards from"
                };
                return Err(ConfigError::at(
                    &table.origin,
                    Some(table.line(i)),
                    format!(
                        "the time column \"{}\" {what} {prev} to {t}: times must increase",
                        column.name
                    ),
                ));
            }
        }
        out.push(t);
    }
    Ok(out)
}

/// Fills blank cells by linear interpolation in time (the ends by the
/// nearest value); returns the values and, when any were blank, a note
/// naming how many and the lines. A column with no value is an error.
pub fn fill_gaps(
    table: &Table,
    t: &[f64],
    column: &Column,
) -> Result<(Vec<f64>, Option<String>), ConfigError> {
    let known: Vec<usize> = (0..t.len())
        .filter(|&i| column.values[i].is_some())
        .collect();
    if known.is_empty() {
        return Err(ConfigError::at(
            &table.origin,
            None,
            format!("column \"{}\" has no values", column.name),
        ));
    }
    let mut out = Vec::with_capacity(t.len());
    let mut blank = Vec::new();
    let mut next = 0;
    for i in 0..t.len() {
        if let Some(x) = column.values[i] {
            out.push(x);
            continue;
        }
        blank.push(table.line(i));
        while next < known.len() && known[next] < i {
            next += 1;
        }
        let x = match (next.checked_sub(1).map(|k| known[k]), known.get(next)) {
            (Some(a), Some(&b)) => {
                let (xa, xb) = (column.values[a].unwrap(), column.values[b].unwrap());
                xa + (xb - xa) * (t[i] - t[a]) / (t[b] - t[a])
            }
            (Some(a), None) => column.values[a].unwrap(),
            (None, Some(&b)) => column.values[b].unwrap(),
            (None, None) => unreachable!("known is not empty"),
        };
        out.push(x);
    }
    let note = (!blank.is_empty()).then(|| {
        format!(
            "{}: {} blank cell(s) in \"{}\" (line(s) {}) filled by linear interpolation",
            table.origin,
            blank.len(),
            column.name,
            lines_list(&blank)
        )
    });
    Ok((out, note))
}

/// `3–5, 9` for lines 3, 4, 5, 9.
fn lines_list(lines: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let mut j = i;
        while j + 1 < lines.len() && lines[j + 1] == lines[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            lines[i].to_string()
        } else {
            format!("{}–{}", lines[i], lines[j])
        });
        i = j + 1;
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_semicolon_file_with_decimal_commas_units_and_a_gap() {
        let text = "Time;Angle 1\ns;deg\n0,0;1,5\n0,1;\n0,2;3,5\n";
        let t = Table::parse("x.csv", text).unwrap();
        assert_eq!(
            t.units.as_deref(),
            Some(&["s".to_string(), "deg".into()][..])
        );
        let time = times(&t, &t.column("Time").unwrap()).unwrap();
        assert_eq!(time, vec![0.0, 0.1, 0.2]);
        let (phi, note) = fill_gaps(&t, &time, &t.column("Angle 1").unwrap()).unwrap();
        assert!((phi[1] - 2.5).abs() < 1e-12, "{phi:?}");
        assert!(note.unwrap().contains("line(s) 4"));
    }
}
