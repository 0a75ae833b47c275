//! A recorded gait as the model sees it: the samples and the Fourier
//! series fitted to them (read from files by `crate::scenario::gait`).

use std::path::PathBuf;

use super::fourier::Fourier;

/// A joint-angle record and the series fitted to it. Built when a file is
/// loaded and kept for the process (`&'static`), so scenarios stay cheap to
/// copy; loading the same record again returns the same one
/// (`scenario::gait`'s `intern`), so repeated loads do not leak.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedGait {
    /// The file, resolved against the scenario's folder.
    pub file: PathBuf,
    /// The `columns` mapping as written (name → file header).
    pub columns: Vec<(String, String)>,
    /// Seconds per file time unit (1 for "s", 1/1000 for "ms").
    pub time_unit: &'static str,
    /// "deg" or "rad".
    pub angle_unit: &'static str,
    pub period: Option<f64>,
    /// The samples, time from 0 (s) and per joint (rad), gaps filled.
    pub t: Vec<f64>,
    pub phi: Vec<Vec<f64>>,
    /// What was filled in, and how closely the series meets the samples.
    pub notes: Vec<String>,
    pub fourier: Fourier,
}

impl RecordedGait {
    /// Number of joints the record drives.
    pub fn joints(&self) -> usize {
        self.phi.len()
    }

    /// The `[gait]` lines that reproduce this gait.
    pub fn to_toml(&self) -> String {
        let mut out = format!(
            "kind = \"recorded\"\nfile = {:?}\ntime_unit = \"{}\"\nangle_unit = \"{}\"\nharmonics = {}\nrepeat = {}\n",
            self.file.display().to_string(),
            self.time_unit,
            self.angle_unit,
            self.fourier.harmonics,
            self.fourier.repeat
        );
        if let Some(p) = self.period {
            out.push_str(&format!("period_s = {p:?}\n"));
        }
        if !self.columns.is_empty() {
            let m: Vec<String> = self
                .columns
                .iter()
                .map(|(k, v)| format!("{k} = {v:?}"))
                .collect();
            out.push_str(&format!("columns = {{ {} }}\n", m.join(", ")));
        }
        out
    }
}
