//! The search loop of `pamsnake optimize`: ask a generation, simulate it in
//! one evaluator call, tell the optimiser, and append every evaluation to
//! the output files as it finishes, so an interrupted run keeps its work.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use super::cmaes::CmaEs;
use super::de::DifferentialEvolution;
use super::hypervolume::{front, hypervolume};
use super::nsga2::Nsga2;
use super::pattern::PatternSearch;
use super::study::{Algorithm, Study};
use super::{Fitness, Optimizer};
use crate::backends::{BackendError, Evaluator};
use crate::integration::Outcome;
use crate::space::Candidate;
use crate::store::{self, Fnv, RunInfo};

/// One evaluated design with everything the outputs report.
#[derive(Clone, Debug)]
pub struct Evaluated {
    /// Position in evaluations.csv (0: the current design).
    pub index: usize,
    pub generation: u32,
    /// "current", "global" or "polish".
    pub phase: &'static str,
    pub candidate: Candidate,
    /// None when a geometric constraint ruled out simulating it.
    pub outcome: Option<Outcome>,
    pub constraints: Vec<f64>,
    pub fitness: Fitness,
    /// The two objectives' values (file units) when feasible, for the
    /// Pareto plot; None in single-objective studies.
    pub scatter: Option<(f64, f64)>,
    /// Replayed from a checkpoint: `outcome` is None until simulated again.
    pub restored: bool,
}

/// One evaluation as a study's checkpoint keeps it (f64 bit patterns):
/// enough to replay the optimiser exactly and to draw the summary.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Recorded {
    pub unit: Vec<u64>,
    pub objectives: Vec<u64>,
    pub violation: u64,
    pub constraints: Vec<u64>,
    pub scatter: Option<[u64; 2]>,
}

/// What a study has durably done, replaced atomically after every
/// generation. A resume replays the optimiser on the recorded fitness
/// values (it is deterministic), so evaluations.csv continues byte for byte.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SearchCheckpoint {
    pub study_hash: String,
    pub info: RunInfo,
    /// Length and FNV-1a of evaluations.csv and progress.csv that the
    /// recorded generations fill (0: nothing written yet).
    pub evaluations_bytes: u64,
    pub evaluations_fnv: String,
    pub progress_bytes: u64,
    pub progress_fnv: String,
    /// Generations 1, 2, … (generation 0, the current design, is simulated
    /// again on resume).
    pub generations: Vec<Vec<Recorded>>,
}

pub const CHECKPOINT: &str = "checkpoint.json";

impl SearchCheckpoint {
    /// The checkpoint in `dir`, if any.
    pub fn read(dir: &Path) -> Result<Option<Self>, SearchError> {
        let p = dir.join(CHECKPOINT);
        match crate::limits::read_capped(&p) {
            Ok(t) => serde_json::from_str(&t).map(Some).map_err(|e| {
                SearchError::Refused(format!(
                    "{} is damaged or not a study's ({e}); start over with --force or use a new --out",
                    p.display()
                ))
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(SearchError::Refused(format!("cannot read {}: {e}", p.display()))),
        }
    }

    fn write(&self, dir: &Path) -> Result<(), SearchError> {
        let text = serde_json::to_string(self).expect("plain data");
        store::write_atomic(dir, CHECKPOINT, text.as_bytes()).map_err(io(dir))
    }
}

fn bits(xs: &[f64]) -> Vec<u64> {
    xs.iter().map(|x| x.to_bits()).collect()
}

fn floats(xs: &[u64]) -> Vec<f64> {
    xs.iter().map(|&x| f64::from_bits(x)).collect()
}

impl Recorded {
    fn of(e: &Evaluated) -> Self {
        Recorded {
            unit: bits(&e.candidate.unit),
            objectives: bits(&e.fitness.objectives),
            violation: e.fitness.violation.to_bits(),
            constraints: bits(&e.constraints),
            scatter: e.scatter.map(|(a, b)| [a.to_bits(), b.to_bits()]),
        }
    }
}

/// Why a search could not run.
#[derive(Debug, thiserror::Error)]
pub enum SearchError {
    #[error("{0}")]
    Backend(#[from] BackendError),
    #[error("{0}")]
    Refused(String),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// What a finished search returns.
pub struct Summary {
    pub current: Evaluated,
    /// Best by the feasibility rules on the first objective.
    pub best: Evaluated,
    /// Best after the global phase, before the polish.
    pub global_best: Evaluated,
    /// The feasible non-dominated set (two-objective studies).
    pub pareto: Vec<Evaluated>,
    pub evaluations: usize,
    pub generations: u32,
    pub wall_s: f64,
    /// Hypervolume reference used (objective file units), if two objectives.
    pub hv_reference: Option<[f64; 2]>,
    pub history: Vec<Progress>,
    /// (mean_vt mm/s, cost of transport) of every feasible evaluation.
    pub scatter: Vec<(f64, f64)>,
    /// Stopped by a signal before the budget was spent.
    pub interrupted: bool,
}

/// One row of progress.csv.
#[derive(Clone, Debug)]
pub struct Progress {
    pub generation: u32,
    pub phase: &'static str,
    pub evaluations: usize,
    /// Best feasible first objective so far, in its file unit and sense.
    pub best: f64,
    /// Mean of this generation's feasible first objective.
    pub mean: f64,
    pub feasible_share: f64,
    pub hypervolume: f64,
}

/// What a running search reports to, argmin-style: every evaluation as it
/// is made, each generation's progress, and commit points whose state goes
/// into the checkpoint (so a resume can verify and continue what was
/// reported). `report::evaluations::Files` writes evaluations.csv and
/// progress.csv; the search itself writes nothing but its checkpoint.
pub trait Observer {
    /// Starts a new run, or continues the one `resume` describes.
    fn open(&mut self, study: &Study, resume: Option<&SearchCheckpoint>)
        -> Result<(), SearchError>;
    fn evaluation(&mut self, study: &Study, e: &Evaluated) -> Result<(), SearchError>;
    fn progress(&mut self, p: &Progress) -> Result<(), SearchError>;
    /// Makes everything reported so far durable and records its state in `cp`.
    fn commit(&mut self, cp: &mut SearchCheckpoint) -> Result<(), SearchError>;
    /// Pushes what is reported to the OS (at the end of a run).
    fn flush(&mut self) -> Result<(), SearchError>;
}

/// A `SearchError` for a failed file operation on `path`.
pub fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SearchError + '_ {
    move |source| SearchError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Simulates one generation: geometric-infeasible candidates are not
/// simulated; all the others go to the evaluator in one call.
fn evaluate(
    study: &Study,
    evaluator: &mut dyn Evaluator,
    points: &[Vec<f64>],
    generation: u32,
    phase: &'static str,
) -> Result<Vec<Evaluated>, SearchError> {
    let candidates: Vec<Candidate> = points
        .iter()
        .map(|u| study.space.candidate(&study.base, u))
        .collect();
    let runnable: Vec<usize> = (0..candidates.len())
        .filter(|&i| candidates[i].simulable())
        .collect();
    let batch: Vec<_> = runnable
        .iter()
        .map(|&i| candidates[i].scenario.clone())
        .collect();
    let outcomes = evaluator.evaluate(&batch, &mut |_| {})?;
    let mut by_index: Vec<Option<Outcome>> = vec![None; candidates.len()];
    for (&i, o) in runnable.iter().zip(outcomes) {
        by_index[i] = Some(o);
    }
    Ok(candidates
        .into_iter()
        .zip(by_index)
        .map(|(candidate, outcome)| {
            let (constraints, violation) = study.space.constraints(&candidate, outcome.as_ref());
            let objectives = match &outcome {
                Some(o) if violation.is_finite() => study
                    .objectives
                    .iter()
                    .map(|obj| obj.minimised(&o.metrics))
                    .collect(),
                _ => vec![f64::INFINITY; study.objectives.len()],
            };
            let fitness = Fitness {
                objectives,
                violation,
            };
            let scatter = match (&outcome, &study.objectives[..]) {
                (Some(o), [x, y]) if fitness.feasible() => {
                    let v = |ob: &super::study::Objective| {
                        o.metrics.in_file_units(ob.metric).unwrap_or(f64::NAN)
                    };
                    Some((v(x), v(y)))
                }
                _ => None,
            };
            Evaluated {
                index: 0,
                generation,
                phase,
                candidate,
                outcome,
                constraints,
                fitness,
                scatter,
                restored: false,
            }
        })
        .collect())
}

/// The column of `header` named `name`, or why the header is not one of
/// the files this search writes.
fn column(header: &csv::StringRecord, name: &str) -> Result<usize, String> {
    header
        .iter()
        .position(|c| c == name)
        .ok_or_else(|| format!("their header has no {name:?} column"))
}

/// Checks that the bytes of evaluations.csv and progress.csv that `cp`
/// covers hold exactly what it records: the current design and then every
/// evaluation of its generations, in order (the `index` column counting
/// from 0, `generation` the generation), and one progress line per
/// generation. A checkpoint that records fewer or more generations than the
/// files hold would replay the wrong number and write evaluations again or
/// leave a gap. Where a file is missing, shorter or changed, this leaves
/// the refusal to the observer, which reopens the files.
fn check_covered(dir: &Path, cp: &SearchCheckpoint) -> Result<(), SearchError> {
    let damaged = |why: String| {
        SearchError::Refused(format!(
            "{} is damaged: {why}. Nothing was changed; restore it, or start over with --force or a new --out",
            dir.join(CHECKPOINT).display()
        ))
    };
    let recorded = cp.generations.len() as u64;
    // Generation of each evaluation, the current design's (0) first.
    let generation_of: Vec<u64> = std::iter::once(0)
        .chain(
            cp.generations
                .iter()
                .enumerate()
                .flat_map(|(g, rec)| std::iter::repeat_n(g as u64 + 1, rec.len())),
        )
        .collect();
    let evaluations = generation_of.len() as u64;
    let files: [(&str, u64, &str, u64); 2] = [
        (
            "evaluations.csv",
            cp.evaluations_bytes,
            &cp.evaluations_fnv,
            evaluations,
        ),
        (
            "progress.csv",
            cp.progress_bytes,
            &cp.progress_fnv,
            recorded,
        ),
    ];
    for (name, bytes, fnv, expected) in files {
        let path = dir.join(name);
        let mut file = match crate::limits::open_regular(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(damaged(format!("cannot read {}: {e}", path.display()))),
        };
        let progress = name == "progress.csv";
        let generation_of = &generation_of;
        let scan = store::scan_csv_prefix(&mut file, bytes, |header| {
            let index = if progress {
                None
            } else {
                Some(column(header, "index")?)
            };
            let generation = column(header, "generation")?;
            Ok(move |k: u64, row: &csv::StringRecord| {
                if k >= expected {
                    // Counted: the total says what is wrong.
                    return Ok(());
                }
                let line = k + 2;
                if let Some(c) = index {
                    let v = row.get(c).unwrap_or("");
                    if v.parse::<u64>().ok() != Some(k) {
                        return Err(format!(
                            "line {line} has index {v:?} where evaluation {k} belongs"
                        ));
                    }
                }
                let want = if progress {
                    k + 1
                } else {
                    generation_of[k as usize]
                };
                let v = row.get(generation).unwrap_or("");
                if v.parse::<u64>().ok() != Some(want) {
                    return Err(format!(
                        "line {line} is of generation {v:?} where generation {want} belongs"
                    ));
                }
                Ok(())
            })
        })
        .map_err(io(&path))?;
        let Some(scan) = scan else { continue };
        if scan.fnv.hex() != fnv {
            continue;
        }
        let what = format!(
            "it records {recorded} generations ({} evaluations with the current design) and covers {bytes} bytes of {}",
            evaluations,
            path.display()
        );
        let unit = if progress {
            "generations"
        } else {
            "evaluations"
        };
        if let Some(why) = scan.disagreement(expected, unit) {
            return Err(damaged(format!("{what}, but {why}")));
        }
    }
    Ok(())
}

fn optimizer(study: &Study, start: &[f64], start_fitness: &Fitness) -> Box<dyn Optimizer> {
    let d = study.space.dims();
    match study.algorithm {
        Algorithm::Cmaes => Box::new(CmaEs::new(d, start, 0.3, study.population, study.seed)),
        Algorithm::De => Box::new(DifferentialEvolution::new(
            d,
            study.population.unwrap_or(10 * d).max(4),
            Some(start),
            study.seed,
        )),
        Algorithm::Nsga2 => Box::new(Nsga2::new(d, study.population.unwrap_or(40), study.seed)),
        Algorithm::Pattern => Box::new(PatternSearch::new(start, start_fitness.clone(), 0.1)),
    }
}

/// Runs a study, reporting to `observer` and checkpointing into `dir` as
/// it goes, or continues the one
/// `resume` describes. `stop` is polled between generations (SIGINT/SIGTERM
/// set it): the summary is then of what is done.
pub fn run(
    study: &Study,
    evaluator: &mut dyn Evaluator,
    dir: &Path,
    stop: &AtomicBool,
    resume: Option<SearchCheckpoint>,
    observer: &mut dyn Observer,
    mut on_generation: impl FnMut(&Progress),
) -> Result<Summary, SearchError> {
    let started = Instant::now();
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    if let Some(cp) = &resume {
        if cp.evaluations_bytes == 0 && (!cp.generations.is_empty() || cp.progress_bytes > 0) {
            return Err(SearchError::Refused(format!(
                "{} is damaged: it records {} generations but no bytes of evaluations.csv covering them. Nothing was changed; restore it, or start over with --force or a new --out",
                dir.join(CHECKPOINT).display(),
                cp.generations.len()
            )));
        }
    }
    let resume = resume.filter(|cp| cp.evaluations_bytes > 0);
    let mut checkpoint = SearchCheckpoint {
        study_hash: study.hash(),
        info: RunInfo::new(evaluator),
        evaluations_bytes: 0,
        evaluations_fnv: Fnv::default().hex(),
        progress_bytes: 0,
        progress_fnv: Fnv::default().hex(),
        generations: Vec::new(),
    };
    let replay = match resume {
        Some(cp) => {
            check_covered(dir, &cp)?;
            observer.open(study, Some(&cp))?;
            checkpoint = SearchCheckpoint {
                info: checkpoint.info,
                ..cp
            };
            std::mem::take(&mut checkpoint.generations)
        }
        None => {
            // Claim the folder first: a run killed from here on resumes.
            checkpoint.write(dir)?;
            observer.open(study, None)?;
            Vec::new()
        }
    };
    let resumed = checkpoint.evaluations_bytes > 0;
    let mut all: Vec<Evaluated> = Vec::new();
    let history = Vec::new();

    // Generation 0: the scenario's own (current) design (simulated again on
    // resume, not written again).
    let start = study.space.unit_of(&study.scenario);
    let current = evaluate(study, evaluator, std::slice::from_ref(&start), 0, "current")?.remove(0);
    if !resumed {
        observer.evaluation(study, &current)?;
        observer.commit(&mut checkpoint)?;
        checkpoint.write(dir)?;
    }
    all.push(current.clone());
    let hv_reference = (study.objectives.len() == 2).then(|| {
        study.hv_reference.unwrap_or_else(|| {
            let cot = current
                .outcome
                .as_ref()
                .map_or(f64::NAN, |o| study.objectives[1].minimised(&o.metrics));
            [
                0.0,
                if cot.is_finite() && cot > 0.0 {
                    10.0 * cot
                } else {
                    100.0
                },
            ]
        })
    });
    let mut search = Search {
        study,
        evaluator,
        observer,
        all,
        history,
        generation: 0,
        hv_reference,
        on_generation: &mut on_generation,
        stop,
        dir,
        checkpoint,
        replay: replay.into(),
    };
    let mut global = optimizer(study, &start, &current.fitness);
    search.phase(
        global.as_mut(),
        "global",
        study.generations,
        study.evaluations,
    )?;
    let global_index = best_of(&search.all).index;
    if study.polish && study.objectives.len() == 1 && !stop.load(Ordering::SeqCst) {
        let global_best = &search.all[global_index];
        let mut polish = PatternSearch::new(
            &global_best.candidate.unit,
            global_best.fitness.clone(),
            0.05,
        );
        search.phase(
            &mut polish,
            "polish",
            Some(search.generation.saturating_add(study.polish_generations)),
            None,
        )?;
    }
    if !search.replay.is_empty() {
        return Err(SearchError::Refused(format!(
            "the checkpoint in {} records more generations than this study runs: the study changed; start over with --force or use a new --out",
            dir.display()
        )));
    }
    let Search {
        evaluator,
        observer,
        mut all,
        history,
        generation,
        ..
    } = search;
    observer.flush()?;

    // The designs the outputs describe in full, simulated again where they
    // were replayed from the checkpoint.
    let best_index = best_of(&all).index;
    let pareto_indices: Vec<usize> = if study.objectives.len() == 2 {
        pareto_set(&all).iter().map(|e| e.index).collect()
    } else {
        Vec::new()
    };
    let mut needed: Vec<usize> = [best_index, global_index]
        .into_iter()
        .chain(pareto_indices.iter().copied())
        .filter(|&i| all[i].restored && all[i].candidate.simulable())
        .collect();
    needed.sort_unstable();
    needed.dedup();
    if !needed.is_empty() {
        let batch: Vec<_> = needed
            .iter()
            .map(|&i| all[i].candidate.scenario.clone())
            .collect();
        let outcomes = evaluator.evaluate(&batch, &mut |_| {})?;
        for (&i, o) in needed.iter().zip(outcomes) {
            all[i].outcome = Some(o);
        }
    }
    let best = all[best_index].clone();
    let global_best = all[global_index].clone();
    let pareto = pareto_indices.iter().map(|&i| all[i].clone()).collect();
    let scatter = all.iter().filter_map(|e| e.scatter).collect();
    Ok(Summary {
        current,
        best,
        global_best,
        pareto,
        evaluations: all.len(),
        generations: generation,
        wall_s: started.elapsed().as_secs_f64(),
        hv_reference,
        history,
        scatter,
        interrupted: stop.load(Ordering::SeqCst),
    })
}

/// The state of a running search, shared by its phases.
struct Search<'a> {
    study: &'a Study,
    evaluator: &'a mut dyn Evaluator,
    observer: &'a mut dyn Observer,
    all: Vec<Evaluated>,
    history: Vec<Progress>,
    generation: u32,
    hv_reference: Option<[f64; 2]>,
    on_generation: &'a mut dyn FnMut(&Progress),
    stop: &'a AtomicBool,
    dir: &'a Path,
    checkpoint: SearchCheckpoint,
    /// Recorded generations still to replay.
    replay: std::collections::VecDeque<Vec<Recorded>>,
}

impl Search<'_> {
    /// Runs `opt` generation by generation until it converges or a budget
    /// (the last generation number, or total evaluations) is spent.
    fn phase(
        &mut self,
        opt: &mut dyn Optimizer,
        phase: &'static str,
        last_generation: Option<u32>,
        evaluations: Option<usize>,
    ) -> Result<(), SearchError> {
        loop {
            let budget_left = last_generation.is_none_or(|g| self.generation < g)
                && evaluations.is_none_or(|e| self.all.len() < e);
            let stopped = self.replay.is_empty() && self.stop.load(Ordering::SeqCst);
            if !budget_left || opt.converged() || stopped {
                return Ok(());
            }
            let points = opt.ask();
            if points.is_empty() {
                return Ok(());
            }
            self.generation += 1;
            let (fresh, replayed) = match self.replay.pop_front() {
                Some(rec) => (self.restore(&points, rec, phase)?, true),
                None => (
                    evaluate(self.study, self.evaluator, &points, self.generation, phase)?,
                    false,
                ),
            };
            let fitness: Vec<Fitness> = fresh.iter().map(|e| e.fitness.clone()).collect();
            opt.tell(&fitness);
            self.record(fresh, phase, replayed)?;
        }
    }

    /// A recorded generation, for the points the optimiser asks again.
    fn restore(
        &self,
        points: &[Vec<f64>],
        rec: Vec<Recorded>,
        phase: &'static str,
    ) -> Result<Vec<Evaluated>, SearchError> {
        if rec.len() != points.len() || points.iter().zip(&rec).any(|(p, r)| bits(p) != r.unit) {
            return Err(SearchError::Refused(format!(
                "replaying the checkpoint in {} gave other designs than it records at generation {}: the study or pamsnake changed; start over with --force or use a new --out",
                self.dir.display(),
                self.generation
            )));
        }
        Ok(points
            .iter()
            .zip(rec)
            .map(|(u, r)| Evaluated {
                index: 0,
                generation: self.generation,
                phase,
                candidate: self.study.space.candidate(&self.study.base, u),
                outcome: None,
                constraints: floats(&r.constraints),
                fitness: Fitness {
                    objectives: floats(&r.objectives),
                    violation: f64::from_bits(r.violation),
                },
                scatter: r
                    .scatter
                    .map(|[a, b]| (f64::from_bits(a), f64::from_bits(b))),
                restored: true,
            })
            .collect())
    }

    /// Appends a generation to the files (unless `replayed`: they hold it),
    /// the checkpoint and the progress history.
    fn record(
        &mut self,
        mut fresh: Vec<Evaluated>,
        phase: &'static str,
        replayed: bool,
    ) -> Result<(), SearchError> {
        let study = self.study;
        let offset = self.all.len();
        for (k, e) in fresh.iter_mut().enumerate() {
            e.index = offset + k;
            if !replayed {
                self.observer.evaluation(study, e)?;
            }
        }
        let feasible: Vec<f64> = fresh
            .iter()
            .filter(|e| e.fitness.feasible())
            .map(|e| e.fitness.objectives[0])
            .collect();
        self.all.extend(fresh.iter().cloned());
        let sense = if study.objectives[0].maximize {
            -1.0
        } else {
            1.0
        };
        let best = self
            .all
            .iter()
            .filter(|e| e.fitness.feasible())
            .map(|e| e.fitness.objectives[0])
            .fold(f64::INFINITY, f64::min);
        let hv = self.hv_reference.map_or(f64::NAN, |r| {
            let pts: Vec<[f64; 2]> = self
                .all
                .iter()
                .filter(|e| e.fitness.feasible())
                .map(|e| [e.fitness.objectives[0], e.fitness.objectives[1]])
                .collect();
            hypervolume(
                &pts,
                [
                    minimised_reference(study, 0, r[0]),
                    minimised_reference(study, 1, r[1]),
                ],
            )
        });
        let p = Progress {
            generation: self.generation,
            phase,
            evaluations: self.all.len(),
            best: sense * best,
            mean: if feasible.is_empty() {
                f64::NAN
            } else {
                sense * feasible.iter().sum::<f64>() / feasible.len() as f64
            },
            feasible_share: feasible.len() as f64 / fresh.len().max(1) as f64,
            hypervolume: hv,
        };
        self.checkpoint
            .generations
            .push(fresh.iter().map(Recorded::of).collect());
        if !replayed {
            self.observer.progress(&p)?;
            self.observer.commit(&mut self.checkpoint)?;
            self.checkpoint.write(self.dir)?;
            (self.on_generation)(&p);
        }
        self.history.push(p);
        Ok(())
    }
}

/// A reference coordinate in the minimised space of objective `k`.
fn minimised_reference(study: &Study, k: usize, r: f64) -> f64 {
    if study.objectives[k].maximize {
        -r
    } else {
        r
    }
}

fn best_of(all: &[Evaluated]) -> &Evaluated {
    let i = super::best_index(&all.iter().map(|e| e.fitness.clone()).collect::<Vec<_>>())
        .expect("at least the current design");
    &all[i]
}

/// The feasible evaluations no other feasible one dominates, by the first objective.
fn pareto_set(all: &[Evaluated]) -> Vec<Evaluated> {
    let pts: Vec<[f64; 2]> = all
        .iter()
        .filter(|e| e.fitness.feasible())
        .map(|e| [e.fitness.objectives[0], e.fitness.objectives[1]])
        .collect();
    let f = front(&pts);
    let mut out: Vec<Evaluated> = Vec::new();
    for p in f {
        if let Some(e) = all.iter().find(|e| {
            e.fitness.feasible()
                && e.fitness.objectives[0] == p[0]
                && e.fitness.objectives[1] == p[1]
        }) {
            out.push(e.clone());
        }
    }
    out
}
