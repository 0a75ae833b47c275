//! Global sensitivity of every metric from a finished Saltelli or Morris
//! sweep: `sensitivity.csv` (Sobol S1, ST with bootstrap intervals, or
//! Morris μ, μ*, σ), `sensitivity-s2.csv` where second order was sampled,
//! and a bar figure per metric. Read from results.csv by index, so a
//! resumed, sharded or merged run gives the same bytes as an uninterrupted
//! one.
//!
//! Failed designs: a base row (Saltelli) or trajectory (Morris) is used
//! only if every one of its designs ended `ok` with a finite value of the
//! metric; the others are dropped and counted in the file. Dropping is a
//! bias where failures depend on the inputs, so a metric with more than
//! `max_failed` of its rows dropped gets no indices (the file says why).

pub mod estimators;
mod figure;

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::sampler::{mix, morris_delta, morris_path, Sampler};
use super::spec::SweepSpec;
use crate::metrics::{Metric, METRICS};
use crate::report::cell;
use estimators::{Morris, Sobol, Trajectory};

/// How the indices are estimated.
#[derive(Clone, Debug)]
pub struct Options {
    /// Bootstrap resamples for the intervals.
    pub resamples: usize,
    /// The largest share of base rows or trajectories that may be dropped
    /// for failed designs before a metric's indices are refused.
    pub max_failed: f64,
    /// Only these metrics (names); all applicable ones when empty.
    pub metrics: Vec<String>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            resamples: 1000,
            max_failed: 0.05,
            metrics: Vec::new(),
        }
    }
}

/// The indices of one metric, or why there are none.
#[derive(Clone, Debug)]
pub enum Indices {
    Sobol(Sobol),
    Morris(Morris),
    /// Too many failed designs, or a metric that does not vary.
    Refused(String),
}

/// One metric's result.
#[derive(Clone, Debug)]
pub struct MetricResult {
    pub metric: &'static Metric,
    /// Base rows or trajectories used, and dropped for failed designs.
    pub used: usize,
    pub dropped: usize,
    pub indices: Indices,
    /// A warning that goes with the indices (a heavy tail), or empty.
    pub note: String,
}

/// Where the largest 0.1% of the designs (at least one) carry most of the
/// variance, variance-based indices describe those few designs, and the
/// Saltelli and Jansen estimators break down (indices far outside [0, 1]):
/// say so, with the share.
fn tail_note(y: &[f64]) -> String {
    if y.len() < 2 {
        return String::new();
    }
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let mut sq: Vec<f64> = y.iter().map(|v| (v - mean).powi(2)).collect();
    let total: f64 = sq.iter().sum();
    if !(total > 0.0) {
        return String::new();
    }
    sq.sort_by(|a, b| b.total_cmp(a));
    let k = (y.len() / 1000).max(1);
    let share = sq[..k].iter().sum::<f64>() / total;
    if share > 0.5 {
        format!(
            "heavy-tailed: {k} of {} designs carry {:.0}% of the variance; the indices describe those few designs and their estimates are unreliable (analyse the metric's log or ranks, or bound it)",
            y.len(),
            100.0 * share
        )
    } else {
        String::new()
    }
}

/// The analysis of a sweep.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// "saltelli" or "morris".
    pub method: &'static str,
    pub variables: Vec<String>,
    pub results: Vec<MetricResult>,
    /// Metrics with no finite value in any design (e.g. the pneumatic
    /// metrics of a PD sweep): not analysed.
    pub not_applicable: Vec<&'static str>,
}

/// Reads every metric's values by design index (NaN for a design that
/// did not end ok or has no value of the metric) from `results` (rows in any order:
/// they are placed by their index); fails on a missing or duplicated index.
fn read(results: &Path, count: u64, metrics: &[&'static Metric]) -> Result<Vec<Vec<f64>>, String> {
    let n = usize::try_from(count).map_err(|_| "the sweep is too large to analyse".to_string())?;
    let what = |e: csv::Error| format!("cannot read {}: {e}", results.display());
    let mut r = csv::Reader::from_path(results).map_err(what)?;
    let head = r.headers().map_err(what)?.clone();
    let col = |name: &str| {
        head.iter().position(|c| c == name).ok_or_else(|| {
            format!(
                "{} has no column `{name}` (a damaged header?)",
                results.display()
            )
        })
    };
    let (ci, cs) = (col("index")?, col("status")?);
    let cols: Vec<usize> = metrics
        .iter()
        .map(|m| col(m.column))
        .collect::<Result<_, _>>()?;
    let mut out: Vec<Vec<f64>> = metrics.iter().map(|_| vec![f64::NAN; n]).collect();
    let mut seen = vec![false; n];
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(what)?;
        let at = || format!("{} line {}", results.display(), line + 2);
        let index: usize = rec
            .get(ci)
            .and_then(|s| s.parse().ok())
            .filter(|&i| i < n)
            .ok_or_else(|| format!("{}: `index` is not a design of this sweep", at()))?;
        if std::mem::replace(&mut seen[index], true) {
            return Err(format!("{}: design {index} is there twice", at()));
        }
        let ok = rec.get(cs) == Some("ok");
        for (c, &k) in out.iter_mut().zip(&cols) {
            let text = rec.get(k).unwrap_or("");
            c[index] = if !ok || text.is_empty() {
                f64::NAN
            } else {
                text.parse::<f64>()
                    .map_err(|_| format!("{}: `{}` is not a number: {text:?}", at(), &head[k]))?
            };
        }
    }
    let missing = seen.iter().filter(|s| !**s).count();
    if missing > 0 {
        return Err(format!(
            "{} has {} of the sweep's {n} designs: finish the run (--resume), or merge every shard, before the sensitivity analysis",
            results.display(),
            n - missing
        ));
    }
    Ok(out)
}

/// Analyses the finished sweep in `dir` (its results.csv).
pub fn analyse(spec: &SweepSpec, dir: &Path, opts: &Options) -> Result<Analysis, String> {
    let (method, rows, block, seed) = match spec.sampler {
        Sampler::Saltelli { base, seed, .. } => (spec.sampler.name(), base, spec.sampler.block(), seed),
        Sampler::Morris {
            trajectories, seed, ..
        } => (spec.sampler.name(), trajectories, spec.sampler.block(), seed),
        _ => {
            return Err(format!(
                "{} is not a sensitivity sweep: its sampler is {}; use `sampler = \"saltelli\"` (Sobol indices) or `\"morris\"` (elementary effects)",
                dir.display(),
                spec.sampler.name()
            ))
        }
    };
    let metrics: Vec<&'static Metric> = if opts.metrics.is_empty() {
        METRICS.iter().collect()
    } else {
        opts.metrics
            .iter()
            .map(|m| {
                crate::metrics::metric(m).ok_or_else(|| {
                    format!(
                        "unknown metric `{m}`; metrics: {}",
                        crate::metrics::names().join(", ")
                    )
                })
            })
            .collect::<Result<_, _>>()?
    };
    let columns = read(&dir.join("results.csv"), spec.count(), &metrics)?;
    let d = spec.variables.len();
    let rows = rows as usize;
    let block = block as usize;
    let mut not_applicable = Vec::new();
    let jobs: Vec<(usize, &'static Metric, &Vec<f64>)> = metrics
        .iter()
        .zip(&columns)
        .enumerate()
        .filter_map(|(i, (m, c))| {
            if c.iter().any(|v| v.is_finite()) {
                Some((i, *m, c))
            } else {
                not_applicable.push(m.name);
                None
            }
        })
        .collect();
    let results = jobs
        .par_iter()
        .map(|&(i, metric, c)| {
            let whole: Vec<usize> = (0..rows)
                .filter(|&r| c[r * block..(r + 1) * block].iter().all(|v| v.is_finite()))
                .collect();
            let dropped = rows - whole.len();
            // The usable rows' values, in block order.
            let y: Vec<f64> = whole
                .iter()
                .flat_map(|&r| c[r * block..(r + 1) * block].iter().copied())
                .collect();
            let boot = mix(seed ^ 0x5E45_171F, i as u64);
            let indices = if dropped as f64 > opts.max_failed * rows as f64 {
                Indices::Refused(format!(
                    "{dropped} of {rows} {} hold a design that failed (diverged, step limit, not simulated) or has no value of the metric, more than the {}% allowed (--max-failed): dropping them would bias the indices",
                    if method == "saltelli" { "base rows" } else { "trajectories" },
                    100.0 * opts.max_failed
                ))
            } else if method == "saltelli" {
                let second = block == 2 * d + 2;
                match estimators::sobol(&y, d, second, opts.resamples, boot) {
                    Some(s) => Indices::Sobol(s),
                    None => Indices::Refused("the metric does not vary over the usable designs".into()),
                }
            } else {
                let Sampler::Morris { levels, seed, .. } = spec.sampler else {
                    unreachable!("method morris")
                };
                let delta = morris_delta(levels);
                let paths: Vec<Trajectory> = whole
                    .iter()
                    .zip(y.chunks(block))
                    .map(|(&r, y)| {
                        let (_, order, up) = morris_path(d, levels, mix(seed, r as u64));
                        let mut moved_at = vec![0; d];
                        for (step, &j) in order.iter().enumerate() {
                            moved_at[j] = step;
                        }
                        Trajectory {
                            y,
                            moved_at,
                            delta: up.iter().map(|&u| if u { delta } else { -delta }).collect(),
                        }
                    })
                    .collect();
                match estimators::morris(&paths, d, opts.resamples, boot) {
                    Some(m) => Indices::Morris(m),
                    None => Indices::Refused("fewer than 2 usable trajectories".into()),
                }
            };
            MetricResult {
                metric,
                used: whole.len(),
                dropped,
                note: tail_note(&y),
                indices,
            }
        })
        .collect();
    Ok(Analysis {
        method,
        variables: spec
            .variables
            .iter()
            .map(|v| v.key.name.to_string())
            .collect(),
        results,
        not_applicable,
    })
}

impl Analysis {
    /// sensitivity.csv: a row per metric and variable.
    pub fn csv(&self) -> String {
        let mut w = csv::Writer::from_writer(Vec::new());
        let saltelli = self.method == "saltelli";
        let head: &[&str] = if saltelli {
            &[
                "metric",
                "variable",
                "S1",
                "S1_conf",
                "ST",
                "ST_conf",
                "base_rows",
                "dropped",
                "note",
            ]
        } else {
            &[
                "metric",
                "variable",
                "mu",
                "mu_star",
                "mu_star_conf",
                "sigma",
                "trajectories",
                "dropped",
                "note",
            ]
        };
        w.write_record(head).expect("in memory");
        for r in &self.results {
            for (j, v) in self.variables.iter().enumerate() {
                let (nums, note): ([f64; 4], &str) = match &r.indices {
                    Indices::Sobol(s) => ([s.s1[j], s.s1_conf[j], s.st[j], s.st_conf[j]], ""),
                    Indices::Morris(m) => {
                        ([m.mu[j], m.mu_star[j], m.mu_star_conf[j], m.sigma[j]], "")
                    }
                    Indices::Refused(why) => ([f64::NAN; 4], why),
                };
                let mut rec = vec![r.metric.name.to_string(), v.clone()];
                rec.extend(nums.iter().map(|&x| cell(x)));
                rec.extend([r.used.to_string(), r.dropped.to_string(), note.to_string()]);
                w.write_record(&rec).expect("in memory");
            }
        }
        String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8")
    }

    /// sensitivity-s2.csv, where second-order indices were estimated.
    pub fn s2_csv(&self) -> Option<String> {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(["metric", "variable_1", "variable_2", "S2", "S2_conf"])
            .expect("in memory");
        let mut any = false;
        for r in &self.results {
            if let Indices::Sobol(Sobol {
                s2: Some((m, conf)),
                ..
            }) = &r.indices
            {
                any = true;
                for j in 0..self.variables.len() {
                    for k in j + 1..self.variables.len() {
                        w.write_record([
                            r.metric.name,
                            &self.variables[j],
                            &self.variables[k],
                            &cell(m[j][k]),
                            &cell(conf[j][k]),
                        ])
                        .expect("in memory");
                    }
                }
            }
        }
        any.then(|| String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8"))
    }

    /// The most and least influential variable of a metric (by ST or μ*).
    pub fn ranking(&self, metric: &str) -> Option<Vec<(String, f64)>> {
        let r = self.results.iter().find(|r| r.metric.name == metric)?;
        let key: Vec<f64> = match &r.indices {
            Indices::Sobol(s) => s.st.clone(),
            Indices::Morris(m) => m.mu_star.clone(),
            Indices::Refused(_) => return None,
        };
        let mut v: Vec<(String, f64)> = self.variables.iter().cloned().zip(key).collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        Some(v)
    }
}

/// Analyses the sweep in `dir` and writes sensitivity.csv, the
/// second-order file and a figure per analysed metric; returns the
/// analysis and the files written.
pub fn write_all(
    spec: &SweepSpec,
    dir: &Path,
    opts: &Options,
) -> Result<(Analysis, Vec<PathBuf>), String> {
    let a = analyse(spec, dir, opts)?;
    let mut out = Vec::new();
    let mut put = |name: String, bytes: &[u8]| -> Result<(), String> {
        crate::store::write_atomic(dir, &name, bytes)
            .map_err(|e| format!("cannot write {}: {e}", dir.join(&name).display()))?;
        out.push(dir.join(name));
        Ok(())
    };
    put("sensitivity.csv".into(), a.csv().as_bytes())?;
    if let Some(s2) = a.s2_csv() {
        put("sensitivity-s2.csv".into(), s2.as_bytes())?;
    }
    for r in &a.results {
        if matches!(r.indices, Indices::Refused(_)) {
            continue;
        }
        let png = dir.join(format!("sensitivity-{}.png", r.metric.name));
        figure::bars(&png, &a, r).map_err(|e| format!("cannot draw {}: {e}", png.display()))?;
        out.push(png.clone());
        out.push(png.with_extension("svg"));
    }
    Ok((a, out))
}
