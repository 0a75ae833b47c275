//! The search loop of `pamsnake optimize`: ask a generation, simulate it in
//! one evaluator call, tell the optimiser, and append every evaluation to
//! the output files as it finishes, so an interrupted run keeps its work.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use super::cmaes::CmaEs;
use super::de::DifferentialEvolution;
use super::hypervolume::{front, hypervolume};
use super::nsga2::Nsga2;
use super::pattern::PatternSearch;
use super::space::{constraint_names, Candidate};
use super::study::{Algorithm, Study};
use super::{Fitness, Optimizer};
use crate::backends::{BackendError, Evaluator};
use crate::integration::Outcome;
use crate::report::{cell, outcome_cells, outcome_header};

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
}

/// Why a search could not run.
#[derive(Debug, thiserror::Error)]
pub enum SearchError {
    #[error("{0}")]
    Backend(#[from] BackendError),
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

/// A CSV file written in whole lines only: records are staged in memory
/// and written with one `write_all` per flush, so a kill never leaves a
/// torn last line from a full buffer.
struct LineFile {
    file: File,
    path: PathBuf,
    staged: csv::Writer<Vec<u8>>,
}

impl LineFile {
    fn create(path: PathBuf) -> Result<Self, SearchError> {
        let file = File::create(&path).map_err(io(&path))?;
        Ok(Self {
            file,
            path,
            staged: csv::Writer::from_writer(Vec::new()),
        })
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
        self.file.write_all(&bytes).map_err(io(&self.path))
    }
}

/// Streams evaluations.csv and progress.csv.
struct Writers {
    evaluations: LineFile,
    progress: LineFile,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SearchError + '_ {
    move |source| SearchError::Io {
        path: path.to_path_buf(),
        source,
    }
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
            Evaluated {
                index: 0,
                generation,
                phase,
                candidate,
                outcome,
                constraints,
                fitness: Fitness {
                    objectives,
                    violation,
                },
            }
        })
        .collect())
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

/// Runs a study, writing into `dir` as it goes. `stop` is polled between
/// generations (SIGINT/SIGTERM set it): the summary is then of what is done.
pub fn run(
    study: &Study,
    evaluator: &mut dyn Evaluator,
    dir: &Path,
    stop: &AtomicBool,
    mut on_generation: impl FnMut(&Progress),
) -> Result<Summary, SearchError> {
    let started = Instant::now();
    let mut writers = Writers::new(dir, study)?;
    let mut all: Vec<Evaluated> = Vec::new();
    let history = Vec::new();

    // Generation 0: the scenario's own (current) design.
    let start = study.space.unit_of(&study.scenario);
    let current = evaluate(study, evaluator, std::slice::from_ref(&start), 0, "current")?.remove(0);
    writers.evaluation(study, &current)?;
    writers.flush()?;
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
        writers,
        all,
        history,
        generation: 0,
        hv_reference,
        on_generation: &mut on_generation,
        stop,
    };
    let mut global = optimizer(study, &start, &current.fitness);
    search.phase(
        global.as_mut(),
        "global",
        study.generations,
        study.evaluations,
    )?;
    let global_best = best_of(&search.all).clone();
    if study.polish && study.objectives.len() == 1 && !stop.load(Ordering::SeqCst) {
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
    let Search {
        mut writers,
        all,
        history,
        generation,
        ..
    } = search;
    writers.flush()?;

    let best = best_of(&all).clone();
    let pareto = if study.objectives.len() == 2 {
        pareto_set(&all)
    } else {
        Vec::new()
    };
    let scatter = all
        .iter()
        .filter(|e| e.fitness.feasible())
        .filter_map(|e| e.outcome.as_ref())
        .map(|o| (o.metrics.mean_vt * 1000.0, o.metrics.cost_of_transport))
        .collect();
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
    writers: Writers,
    all: Vec<Evaluated>,
    history: Vec<Progress>,
    generation: u32,
    hv_reference: Option<[f64; 2]>,
    on_generation: &'a mut dyn FnMut(&Progress),
    stop: &'a AtomicBool,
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
            if !budget_left || opt.converged() || self.stop.load(Ordering::SeqCst) {
                return Ok(());
            }
            let points = opt.ask();
            if points.is_empty() {
                return Ok(());
            }
            self.generation += 1;
            let fresh = evaluate(self.study, self.evaluator, &points, self.generation, phase)?;
            let fitness: Vec<Fitness> = fresh.iter().map(|e| e.fitness.clone()).collect();
            opt.tell(&fitness);
            self.record(fresh, phase)?;
        }
    }

    /// Appends a generation to the files and the progress history.
    fn record(
        &mut self,
        mut fresh: Vec<Evaluated>,
        phase: &'static str,
    ) -> Result<(), SearchError> {
        let study = self.study;
        let offset = self.all.len();
        for (k, e) in fresh.iter_mut().enumerate() {
            e.index = offset + k;
            self.writers.evaluation(study, e)?;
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
        self.writers.progress(&p)?;
        self.writers.flush()?;
        (self.on_generation)(&p);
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
