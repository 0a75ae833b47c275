//! The files of a running search, written as its observer: evaluations.csv
//! (every evaluation) and progress.csv (one line per generation), in whole
//! lines, with lengths and checksums for the checkpoint.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{cell, outcome_cells, outcome_header};
use crate::search::run::{io, Evaluated, Observer, Progress, SearchCheckpoint, SearchError};
use crate::search::study::Study;
use crate::space::constraint_names;
use crate::store::{self, Fnv};

/// A CSV file written in whole lines only: records are staged in memory
/// and written with one `write_all` per flush, so a kill never leaves a
/// torn last line from a full buffer.
struct LineFile {
    file: File,
    path: PathBuf,
    staged: csv::Writer<Vec<u8>>,
    /// Bytes written and their checksum.
    len: u64,
    fnv: Fnv,
}

impl LineFile {
    fn create(path: PathBuf) -> Result<Self, SearchError> {
        crate::store::make_way(&path).map_err(io(&path))?;
        let file = File::create(&path).map_err(io(&path))?;
        Ok(Self {
            file,
            path,
            staged: csv::Writer::from_writer(Vec::new()),
            len: 0,
            fnv: Fnv::default(),
        })
    }

    /// Reopens a file a checkpoint covers `len` bytes of (checksum `fnv`),
    /// refusing it when shorter or changed and dropping what follows.
    fn resume(path: PathBuf, len: u64, fnv: &str) -> Result<Self, SearchError> {
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| {
                SearchError::Refused(format!(
                    "cannot open {} ({e}), which the checkpoint covers {len} bytes of; restore it, or start over with --force",
                    path.display()
                ))
            })?;
        let what = format!("checkpoint.json covers {len} bytes of {}", path.display());
        match store::prefix_hash(&mut file, len).map_err(io(&path))? {
            None => Err(SearchError::Refused(format!(
                "{what}, but the file is shorter: evaluations were lost or the file was replaced. Nothing was changed; restore it, or start over with --force"
            ))),
            Some(h) if h.hex() != fnv => Err(SearchError::Refused(format!(
                "{what}, but those bytes have changed since (checksum {} ≠ {fnv} recorded). Nothing was changed; restore it, or start over with --force",
                h.hex()
            ))),
            Some(h) => {
                // What follows is a generation a kill left unrecorded.
                file.set_len(len).map_err(io(&path))?;
                use std::io::{Seek, SeekFrom};
                file.seek(SeekFrom::End(0)).map_err(io(&path))?;
                Ok(Self {
                    file,
                    path,
                    staged: csv::Writer::from_writer(Vec::new()),
                    len,
                    fnv: h,
                })
            }
        }
    }

    fn write_record<I, T>(&mut self, record: I) -> Result<(), SearchError>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.staged.write_record(record).map_err(csv_io(&self.path))
    }

    fn flush(&mut self) -> Result<(), SearchError> {
        let staged = std::mem::replace(&mut self.staged, csv::Writer::from_writer(Vec::new()));
        let bytes = staged
            .into_inner()
            .map_err(|e| io(&self.path)(e.into_error()))?;
        self.file.write_all(&bytes).map_err(io(&self.path))?;
        self.len += bytes.len() as u64;
        self.fnv.update(&bytes);
        Ok(())
    }

    fn sync(&mut self) -> Result<(), SearchError> {
        self.file.sync_data().map_err(io(&self.path))
    }
}

/// Streams evaluations.csv and progress.csv.
struct Writers {
    evaluations: LineFile,
    progress: LineFile,
}

fn csv_io(path: &Path) -> impl FnOnce(csv::Error) -> SearchError + '_ {
    move |e| SearchError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    }
}

/// The columns of evaluations.csv and best.csv.
pub fn header(study: &Study) -> Vec<String> {
    let mut h: Vec<String> = ["generation", "phase", "index"].map(String::from).to_vec();
    h.extend(study.space.variables.iter().map(|v| v.key.name.to_string()));
    if study.space.derive_h2 {
        h.push("h2_mm".into());
    }
    h.push("equality_residual_mm".into());
    h.extend(outcome_header());
    h.extend(constraint_names(&study.space).iter().map(|c| c.to_string()));
    h.extend(["feasible", "violation"].map(String::from));
    h
}

impl Writers {
    fn new(dir: &Path, study: &Study) -> Result<Self, SearchError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let mut evaluations = LineFile::create(dir.join("evaluations.csv"))?;
        evaluations.write_record(header(study))?;
        let mut progress = LineFile::create(dir.join("progress.csv"))?;
        progress.write_record([
            "generation",
            "phase",
            "evaluations",
            "best",
            "mean",
            "feasible_share",
            "hypervolume",
        ])?;
        Ok(Self {
            evaluations,
            progress,
        })
    }

    fn evaluation(&mut self, study: &Study, e: &Evaluated) -> Result<(), SearchError> {
        self.evaluations.write_record(record(study, e))
    }

    fn progress(&mut self, p: &Progress) -> Result<(), SearchError> {
        self.progress.write_record([
            p.generation.to_string(),
            p.phase.to_string(),
            p.evaluations.to_string(),
            cell(p.best),
            cell(p.mean),
            cell(p.feasible_share),
            cell(p.hypervolume),
        ])
    }

    /// Pushes both files to the OS after each generation, whole lines only.
    fn flush(&mut self) -> Result<(), SearchError> {
        self.evaluations.flush()?;
        self.progress.flush()
    }

    /// Reopens both files where `cp` left them.
    fn resume(dir: &Path, cp: &SearchCheckpoint) -> Result<Self, SearchError> {
        Ok(Self {
            evaluations: LineFile::resume(
                dir.join("evaluations.csv"),
                cp.evaluations_bytes,
                &cp.evaluations_fnv,
            )?,
            progress: LineFile::resume(
                dir.join("progress.csv"),
                cp.progress_bytes,
                &cp.progress_fnv,
            )?,
        })
    }

    /// Flushes durably and records the files' state in `cp`.
    fn commit(&mut self, cp: &mut SearchCheckpoint) -> Result<(), SearchError> {
        self.flush()?;
        self.evaluations.sync()?;
        self.progress.sync()?;
        cp.evaluations_bytes = self.evaluations.len;
        cp.evaluations_fnv = self.evaluations.fnv.hex();
        cp.progress_bytes = self.progress.len;
        cp.progress_fnv = self.progress.fnv.hex();
        Ok(())
    }
}

/// A full CSV record of one evaluation.
pub fn record(study: &Study, e: &Evaluated) -> Vec<String> {
    let mut r = vec![
        e.generation.to_string(),
        e.phase.to_string(),
        e.index.to_string(),
    ];
    r.extend(e.candidate.values.iter().map(|&v| cell(v)));
    let robot = &e.candidate.scenario.model.robot;
    if study.space.derive_h2 {
        r.push(cell(e.candidate.h2_mm));
    }
    r.push(cell(
        2.0 * robot.h2 * 1000.0 - robot.lm0 * 1000.0 - robot.ls0 * 1000.0,
    ));
    r.extend(outcome_cells(e.outcome.as_ref(), "not_simulated"));
    r.extend(e.constraints.iter().map(|&g| cell(g)));
    r.push(e.fitness.feasible().to_string());
    r.push(cell(e.fitness.violation));
    r
}

/// evaluations.csv and progress.csv in a folder: a search's observer.
pub struct Files {
    dir: PathBuf,
    writers: Option<Writers>,
}

impl Files {
    /// The files of `dir`, created or reopened when the search opens them.
    pub fn new(dir: &Path) -> Self {
        Files {
            dir: dir.to_path_buf(),
            writers: None,
        }
    }

    fn writers(&mut self) -> &mut Writers {
        self.writers
            .as_mut()
            .expect("the search opens its observer first")
    }
}

impl Observer for Files {
    fn open(
        &mut self,
        study: &Study,
        resume: Option<&SearchCheckpoint>,
    ) -> Result<(), SearchError> {
        self.writers = Some(match resume {
            Some(cp) => Writers::resume(&self.dir, cp)?,
            None => Writers::new(&self.dir, study)?,
        });
        Ok(())
    }

    fn evaluation(&mut self, study: &Study, e: &Evaluated) -> Result<(), SearchError> {
        self.writers().evaluation(study, e)
    }

    fn progress(&mut self, p: &Progress) -> Result<(), SearchError> {
        self.writers().progress(p)
    }

    fn commit(&mut self, cp: &mut SearchCheckpoint) -> Result<(), SearchError> {
        self.writers().commit(cp)
    }

    fn flush(&mut self) -> Result<(), SearchError> {
        self.writers().flush()
    }
}
