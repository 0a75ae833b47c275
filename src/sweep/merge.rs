//! `pamsnake merge`: combines the shards of one sweep into one results.csv,
//! checking that they come from the same study and reporting missing or
//! duplicated indices. Streams a k-way merge by index: bounded memory.

use std::path::{Path, PathBuf};

use super::checkpoint;
use super::runner::{check_index, Shard};
use super::spec::SweepSpec;

/// What a merge found.
#[derive(Debug, Default, serde::Serialize)]
pub struct MergeReport {
    pub rows: u64,
    pub expected: u64,
    pub duplicates: Vec<u64>,
    /// The first missing indices (at most 100 listed) and their count.
    pub missing: Vec<u64>,
    pub missing_count: u64,
    pub shards: Vec<[u64; 2]>,
}

/// The spec a run folder was made from (its source file and overrides).
pub fn spec_of(dir: &Path) -> Result<SweepSpec, String> {
    let p = dir.join("overrides.txt");
    let text = match crate::limits::read_capped(&p) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(format!("cannot read {}: {e}", p.display())),
    };
    let overrides: Vec<String> = text
        .lines()
        .filter(|l| !l.is_empty())
        .map(String::from)
        .collect();
    SweepSpec::load(&dir.join("source.toml"), &overrides)
        .map_err(|e| format!("{}: cannot reload the sweep: {e}", dir.display()))
}

/// Merges the shard folders `dirs` into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(MergeReport, SweepSpec), String> {
    if dirs.is_empty() {
        return Err("merge needs at least one run folder".into());
    }
    let mut checkpoints = Vec::new();
    for d in dirs {
        let c = checkpoint::read(d)
            .map_err(|e| format!("{}: {e}", d.display()))?
            .ok_or_else(|| {
                format!(
                    "{} is not a sweep run (no {})",
                    d.display(),
                    checkpoint::FILE
                )
            })?;
        checkpoints.push(c);
    }
    let spec = spec_of(&dirs[0])?;
    let hash = spec.hash();
    for (d, c) in dirs.iter().zip(&checkpoints) {
        if !spec.is_hash(&c.study_hash) {
            return Err(format!(
                "{} comes from a different study (hash {} ≠ {hash} of {}; a run started before `equality` defaulted to true in [sweep] needs `equality = false` in its source.toml)",
                d.display(),
                c.study_hash,
                dirs[0].display()
            ));
        }
        if c.shard[1] != checkpoints[0].shard[1] {
            return Err(format!(
                "{} was split into {} shards, {} into {}",
                d.display(),
                c.shard[1],
                dirs[0].display(),
                checkpoints[0].shard[1]
            ));
        }
    }
    // Writing into a folder being read would truncate its results.csv.
    if let Ok(o) = out.canonicalize() {
        for d in dirs {
            if d.canonicalize().is_ok_and(|d| d == o) {
                return Err(format!(
                    "--out {} is one of the folders being merged; merging into it would overwrite its results.csv: choose a new --out",
                    out.display()
                ));
            }
        }
    }
    crate::store::check_out_dir(out, false)?;
    let expected_header = super::runner::header(&spec);
    let mut readers = Vec::new();
    for (d, c) in dirs.iter().zip(&checkpoints) {
        readers.push(open_checked(d, c, &spec, &expected_header)?);
    }
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let out_path = out.join("results.csv");
    let mut w = csv::Writer::from_path(&out_path)
        .map_err(|e| format!("cannot write {}: {e}", out_path.display()))?;
    w.write_record(&expected_header)
        .map_err(|e| e.to_string())?;
    let mut heads: Vec<Option<(u64, csv::StringRecord)>> = Vec::new();
    // Every row was checked by `open_checked`: in order, in its shard, and
    // covered by the checkpoint's checksum.
    let next = |r: &mut Option<Rows>| -> Result<Option<(u64, csv::StringRecord)>, String> {
        let Some(r) = r else { return Ok(None) };
        let mut rec = csv::StringRecord::new();
        if r.read_record(&mut rec).map_err(|e| e.to_string())? {
            let first = rec.get(0).unwrap_or("");
            let i = first
                .parse::<u64>()
                .map_err(|e| format!("bad index {first:?}: {e}"))?;
            Ok(Some((i, rec)))
        } else {
            Ok(None)
        }
    };
    for r in readers.iter_mut() {
        heads.push(next(r)?);
    }
    let mut report = MergeReport {
        expected: spec.count(),
        shards: checkpoints.iter().map(|c| c.shard).collect(),
        ..Default::default()
    };
    let mut expect = 0u64;
    let mut last: Option<u64> = None;
    // The smallest index at the head of any file comes next.
    while let Some(k) = (0..heads.len())
        .filter(|&k| heads[k].is_some())
        .min_by_key(|&k| heads[k].as_ref().map(|h| h.0))
    {
        let (i, rec) = heads[k].take().expect("present");
        heads[k] = next(&mut readers[k])?;
        if last == Some(i) {
            report.duplicates.push(i);
            continue;
        }
        while expect < i {
            report.missing_count += 1;
            if report.missing.len() < 100 {
                report.missing.push(expect);
            }
            expect += 1;
        }
        w.write_record(&rec).map_err(|e| e.to_string())?;
        report.rows += 1;
        last = Some(i);
        expect = i + 1;
    }
    while expect < report.expected {
        report.missing_count += 1;
        if report.missing.len() < 100 {
            report.missing.push(expect);
        }
        expect += 1;
    }
    w.flush().map_err(|e| e.to_string())?;
    for f in ["source.toml", "overrides.txt", "study.toml"] {
        // What the merged folder was made from, so it can be merged again.
        std::fs::copy(dirs[0].join(f), out.join(f))
            .map_err(|e| format!("cannot copy {f} into {}: {e}", out.display()))?;
    }
    Ok((report, spec))
}

/// The rows of one shard's results.csv that its checkpoint covers.
type Rows = csv::Reader<std::io::Take<std::fs::File>>;

/// Opens the results.csv of the run folder `dir` for merging, after checking
/// it against `cp`, its checkpoint: the header is the sweep's, the bytes the
/// checkpoint covers match its checksum and hold exactly its rows, each the
/// index the shard has there (so no row is duplicated, missing or foreign).
/// Rows after them (an unfinished chunk) are left out. None when the
/// checkpoint covers no rows yet.
fn open_checked(
    dir: &Path,
    cp: &checkpoint::Checkpoint,
    spec: &SweepSpec,
    expected_header: &[String],
) -> Result<Option<Rows>, String> {
    let p = dir.join("results.csv");
    let damaged = |why: String| {
        format!(
            "{} is damaged: {why}. Refusing to merge {}: restore its files, or rerun that shard",
            checkpoint::path(dir).display(),
            dir.display()
        )
    };
    let [index, count] = cp.shard;
    if count == 0 || index >= count {
        return Err(damaged(format!("its shard {index}/{count} is not one")));
    }
    let shard = Shard { index, count };
    let total = shard.len(spec.count());
    if cp.rows > total {
        return Err(damaged(format!(
            "it records {} rows done, but shard {index}/{count} of the sweep has only {total} designs",
            cp.rows
        )));
    }
    if cp.results_bytes == 0 {
        if cp.rows > 0 {
            return Err(damaged(format!(
                "it records {} rows done but no bytes of {} covering them",
                cp.rows,
                p.display()
            )));
        }
        return Ok(None);
    }
    let mut file =
        crate::limits::open_regular(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
    let len = file
        .metadata()
        .map_err(|e| format!("cannot read {}: {e}", p.display()))?
        .len();
    let what = format!(
        "{} covers {} bytes ({} rows) of {}",
        checkpoint::FILE,
        cp.results_bytes,
        cp.rows,
        p.display()
    );
    let scan = crate::store::scan_csv_prefix(&mut file, cp.results_bytes, |h| {
        if h.iter().ne(expected_header.iter().map(String::as_str)) {
            return Err(format!(
                "{} has a damaged or foreign header (expected {} columns starting {:?}, found {} starting {:?}); restore the file or rerun that shard",
                p.display(),
                expected_header.len(),
                expected_header.first().map(String::as_str).unwrap_or(""),
                h.len(),
                h.get(0).unwrap_or("")
            ));
        }
        Ok(|k: u64, row: &csv::StringRecord| check_index(shard, k, row))
    })
    .map_err(|e| format!("cannot read {}: {e}", p.display()))?;
    let Some(scan) = scan else {
        return Err(format!(
            "{what}, but the file has only {len} bytes: rows were lost or the file was replaced. Refusing to merge {}: restore results.csv, or rerun that shard",
            dir.display()
        ));
    };
    if let Some(why) = &scan.header_problem {
        return Err(why.clone());
    }
    if scan.fnv.hex() != cp.results_fnv {
        return Err(format!(
            "{what}, but those bytes have changed since (checksum {} ≠ {} recorded): the file was edited or replaced. Refusing to merge {}: restore results.csv, or rerun that shard",
            scan.fnv.hex(),
            cp.results_fnv,
            dir.display()
        ));
    }
    // The checksum matches: the bytes are the ones written, so what
    // disagrees with them is the checkpoint.
    if let Some(why) = scan.disagreement(cp.rows, "rows") {
        return Err(damaged(format!("{what}, but {why}")));
    }
    if len > cp.results_bytes {
        errln!(
            "note: leaving out the {} bytes after the checkpointed rows of {} (a chunk that was not finished; resume that shard to complete it)",
            len - cp.results_bytes,
            p.display()
        );
    }
    use std::io::{Read, Seek, SeekFrom};
    file.seek(SeekFrom::Start(0))
        .map_err(|e| format!("cannot read {}: {e}", p.display()))?;
    let mut r = csv::Reader::from_reader(file.take(cp.results_bytes));
    r.headers()
        .map_err(|e| format!("cannot read the header of {}: {e}", p.display()))?;
    Ok(Some(r))
}
