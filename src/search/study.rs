//! Study files: a scenario plus a `[search]` section (algorithm,
//! objectives, budget, seed, variables with bounds, constraints). With no
//! file, the embedded paper study (`sweeps/paper-table1.toml`).

use std::path::Path;

use toml_edit::{Item, Table, Value as TomlValue};

use crate::metrics::Sense;
use crate::scenario::section::{Section, EQUALITY_DEFAULT};
use crate::scenario::{
    did_you_mean, number, pair, ConfigError, Quote, Scenario, Setting, Source, KEYS,
};
use crate::space::{DesignSpace, MetricBound, Variable};

/// The paper's study (§IV, Table I), built in.
pub const PAPER_STUDY: &str = include_str!("../../sweeps/paper-table1.toml");

/// Which optimiser runs the global phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    Cmaes,
    De,
    Nsga2,
    Pattern,
}

/// One objective: a metric and its sense.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Objective {
    /// A metric name of [`METRICS`](crate::metrics::METRICS), e.g. `mean_vt`.
    pub metric: &'static str,
    /// Its column (with unit), e.g. `mean_vt_mm_s`.
    pub column: &'static str,
    pub maximize: bool,
}

impl Objective {
    /// The value to minimise, in file units.
    pub fn minimised(&self, metrics: &crate::metrics::Metrics) -> f64 {
        let v = metrics.in_file_units(self.metric).expect("a known metric");
        if self.maximize {
            -v
        } else {
            v
        }
    }
}

/// A resolved study.
#[derive(Clone, Debug)]
pub struct Study {
    /// Where it came from (a path or `<built-in paper study>`).
    pub origin: String,
    /// The scenario settings of the file and of `--set`.
    pub base: Vec<Setting>,
    /// The base scenario itself (validated).
    pub scenario: Scenario,
    pub space: DesignSpace,
    pub algorithm: Algorithm,
    pub objectives: Vec<Objective>,
    /// Population per generation (None: the algorithm's default).
    pub population: Option<usize>,
    pub generations: Option<u32>,
    pub evaluations: Option<usize>,
    pub seed: u64,
    /// Follow a single-objective global search by the pattern-search polish.
    pub polish: bool,
    pub polish_generations: u32,
    /// Hypervolume reference in objective file units (mean_vt_mm_s, …).
    pub hv_reference: Option<[f64; 2]>,
    /// The `[search]` section as written, for `run.json`.
    pub search_text: String,
    /// Non-fatal findings about the base scenario, for stderr.
    pub warnings: Vec<String>,
}

const SEARCH_KEYS: [&str; 13] = [
    "algorithm",
    "objectives",
    "population",
    "generations",
    "evaluations",
    "seed",
    "polish",
    "polish_generations",
    "slip_tolerance_mm_s",
    "equality",
    "hv_reference",
    "constraints",
    "variables",
];

impl Study {
    /// Loads a study file (or the built-in paper study), then applies
    /// `--set` overrides: `search.KEY=VALUE` to the search, others to the
    /// scenario.
    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Study, ConfigError> {
        let source = match path {
            Some(p) => Source::read(p)?,
            None => Source::parse("<built-in paper study>", PAPER_STUDY)?,
        };
        let mut base = Scenario::settings(&source, &["search"])?;
        for o in overrides.iter().filter(|o| !o.starts_with("search.")) {
            base.push(Setting::parse_override(o)?);
        }
        let loaded = Scenario::build(&base)?;
        let empty = Table::new();
        let search = match source.root().get("search") {
            Some(Item::Table(t)) => t,
            Some(_) => {
                return Err(source.error(source.root(), "search", "[search] must be a table"))
            }
            None => &empty,
        };
        let section = Section::new(
            &source,
            "search",
            search,
            &SEARCH_KEYS,
            &SEARCH_KEYS[..SEARCH_KEYS.len() - 2],
            overrides,
        )?;
        let value = |key: &str| section.value(key);
        let fail =
            |key: &str, origin: &Option<String>, msg: String| section.error(key, origin, msg);
        let err = |key: &str, msg: String| section.error_at(key, msg);
        let integer = |key: &str, min: u64| section.whole(key, min);
        let boolean = |key: &str, default: bool| section.boolean(key, default);

        let algorithm =
            match section.choice("algorithm", &["cmaes", "de", "nsga2", "pattern"], "cmaes")? {
                "de" => Algorithm::De,
                "nsga2" => Algorithm::Nsga2,
                "pattern" => Algorithm::Pattern,
                _ => Algorithm::Cmaes,
            };
        let objectives: Vec<Objective> = match value("objectives") {
            None => vec![objective("mean_vt").expect("mean_vt")],
            Some((TomlValue::Array(a), o)) if !a.is_empty() => {
                let mut out = Vec::new();
                for item in a.iter() {
                    let name = item.as_str().unwrap_or("");
                    out.push(objective(name).ok_or_else(|| {
                        let names = crate::metrics::names();
                        let hint = did_you_mean(name, names.iter().copied(), Quote::Text);
                        fail(
                            "objectives",
                            &o,
                            format!(
                                "unknown objective {item}{hint}; objectives are metric names: {}",
                                names.join(", ")
                            ),
                        )
                    })?);
                }
                out
            }
            Some((v, o)) => {
                return Err(fail(
                    "objectives",
                    &o,
                    format!(
                        "`search.objectives` must be a non-empty list of metric names, not {v}"
                    ),
                ))
            }
        };
        if objectives.len() == 2 && objectives[0].metric == objectives[1].metric {
            return Err(err(
                "objectives",
                format!(
                    "`search.objectives` names {} twice: a Pareto front needs two different metrics",
                    objectives[0].metric
                ),
            ));
        }
        if objectives.len() > 2 {
            return Err(err(
                "objectives",
                "at most two objectives are supported".into(),
            ));
        }
        if objectives.len() == 2 && algorithm != Algorithm::Nsga2 {
            return Err(err(
                "algorithm",
                "two objectives need `algorithm = \"nsga2\"`".into(),
            ));
        }
        if objectives.len() == 1 && algorithm == Algorithm::Nsga2 {
            return Err(err(
                "objectives",
                "nsga2 needs two objectives, e.g. [\"mean_vt\", \"cost_of_transport\"]".into(),
            ));
        }
        let slip_tolerance = match value("slip_tolerance_mm_s") {
            None => None,
            Some((v, o)) => match number(&v) {
                Some(x) if x >= 0.0 => Some(x),
                _ => {
                    return Err(fail(
                        "slip_tolerance_mm_s",
                        &o,
                        format!(
                            "`search.slip_tolerance_mm_s` must be a non-negative number, not {v}"
                        ),
                    ))
                }
            },
        };
        let hv_reference = match value("hv_reference") {
            None => None,
            Some((v, o)) => match pair(&v) {
                Some(p) => Some(p),
                None => {
                    return Err(fail(
                        "hv_reference",
                        &o,
                        "`search.hv_reference` must be two numbers, in the objectives' units"
                            .into(),
                    ))
                }
            },
        };

        // Variables.
        let mut variables = Vec::new();
        let mut h2_bounds = (15.0, 75.0);
        let derive_h2 = boolean("equality", EQUALITY_DEFAULT)?;
        if let Some(item) = search.get("variables") {
            let table = item.as_table().ok_or_else(|| {
                err(
                    "variables",
                    "[search.variables] must be a table of name = [lower, upper]".into(),
                )
            })?;
            for (name, item) in table.iter() {
                let verr = |m: String| source.error(table, name, m);
                let key = crate::scenario::key_by_name(name).ok_or_else(|| {
                    let names: Vec<&str> = KEYS.iter().map(|k| k.name).collect();
                    let hint = did_you_mean(name, names.iter().copied(), Quote::Key);
                    verr(format!("unknown variable `{name}`{hint}; variables are scenario keys such as h1_mm, w_mm, k_n_per_mm, amplitude_deg, kp_nm_per_rad"))
                })?;
                let Some([lo, hi]) = item.as_value().and_then(pair) else {
                    return Err(verr(format!(
                        "variable `{name}` must be [lower, upper], two finite numbers"
                    )));
                };
                if !(lo < hi) {
                    return Err(verr(format!("variable `{name}` has inverted or empty bounds [{lo}, {hi}]: the lower bound must be below the upper")));
                }
                if let Some(why) = Variable::range_error(key, lo, hi, &loaded.scenario) {
                    return Err(verr(why));
                }
                if key.section == "sim" || key.name == "links" {
                    return Err(verr(format!("`{name}` cannot be a design variable (the link count and the simulation settings are fixed per study)")));
                }
                if derive_h2 && key.name == "h2_mm" {
                    h2_bounds = (lo, hi);
                    continue;
                }
                if variables
                    .iter()
                    .any(|v: &Variable| std::ptr::eq(v.key, key))
                {
                    return Err(verr(format!("variable `{name}` is listed twice")));
                }
                variables.push(Variable { key, lo, hi });
            }
        }
        if variables.is_empty() {
            return Err(err(
                "variables",
                "a study needs at least one variable in [search.variables]".into(),
            ));
        }
        let bounds = metric_bounds(search, &source, &loaded.scenario)?;
        let space = DesignSpace {
            variables,
            derive_h2,
            h2_bounds,
            slip_tolerance,
            bounds,
        };
        if let Some(why) = impossible(&space, &loaded.scenario) {
            return Err(err(
                "variables",
                format!("no design can satisfy the constraints: {why}"),
            ));
        }
        // The box's centre must be a valid scenario apart from the search's
        // own constraints, so that bounds that can never be simulated
        // (a negative mass, say) are caught now, not at 3 a.m.
        for corner in [0.0, 0.5, 1.0] {
            let c = space.candidate(&base, &vec![corner; space.dims()]);
            if let Err((path, message)) = c.scenario.validate() {
                if path != "robot.h2_mm" {
                    return Err(err(
                        "variables",
                        format!("the bounds allow invalid designs: {message}"),
                    ));
                }
            }
        }
        // Counts are checked against their type, never wrapped (2^32 + 1
        // generations must not become 1).
        let bounded = |key: &str, min: u64, max: u64| -> Result<Option<u64>, ConfigError> {
            match integer(key, min)? {
                Some(v) if v > max => {
                    let o = value(key).and_then(|(_, o)| o);
                    Err(fail(
                        key,
                        &o,
                        format!("`search.{key}` = {v} is more than the maximum {max}"),
                    ))
                }
                v => Ok(v),
            }
        };
        let seed = bounded("seed", 0, u64::MAX)?.unwrap_or(1);
        let population = bounded("population", 4, u32::MAX as u64)?.map(|p| p as usize);
        let generations = bounded("generations", 1, u32::MAX as u64)?.map(|g| g as u32);
        let evaluations = bounded("evaluations", 1, u32::MAX as u64)?.map(|e| e as usize);
        if let Some(p) = population {
            let links = loaded.scenario.model.robot.links;
            crate::limits::check_batch_memory("`search.population`", p as u64, links).map_err(
                |m| {
                    let o = value("population").and_then(|(_, o)| o);
                    fail("population", &o, m)
                },
            )?;
        }
        if generations.is_none() && evaluations.is_none() {
            return Err(err(
                "generations",
                "a study needs a budget: `generations` or `evaluations` in [search]".into(),
            ));
        }
        let polish = boolean("polish", objectives.len() == 1)?;
        if polish && objectives.len() > 1 {
            return Err(err(
                "polish",
                "the pattern-search polish is for single-objective studies".into(),
            ));
        }
        let polish_generations =
            bounded("polish_generations", 1, u32::MAX as u64)?.unwrap_or(40) as u32;
        // Keys the chosen algorithm or polish would not read: refused,
        // unless the file gives them for the mode a --set switched away from.
        let unread = [
            (
                "hv_reference",
                "algorithm",
                algorithm != Algorithm::Nsga2,
                "is the reference point of nsga2's hypervolume, and this study's algorithm is not nsga2",
            ),
            (
                "polish_generations",
                "polish",
                !polish,
                "sets the pattern-search polish's length, and `polish` is false",
            ),
            (
                "population",
                "algorithm",
                algorithm == Algorithm::Pattern,
                "sizes a population, and a pattern search has none",
            ),
        ];
        let typed = |key: &str| value(key).is_some_and(|(_, origin)| origin.is_some());
        for (key, decider, idle, why) in unread {
            let switched = typed(decider) && !typed(key);
            if idle && section.has(key) && !switched {
                return Err(err(
                    key,
                    format!("`search.{key}` {why}: it would be ignored"),
                ));
            }
        }
        if let Some(e) = crate::space::overridden(&base, &space.variables, space.derive_h2, false) {
            return Err(e);
        }
        let search_text = search.to_string();
        Ok(Study {
            origin: source.origin.clone(),
            base,
            scenario: loaded.scenario,
            space,
            algorithm,
            objectives,
            population,
            generations,
            evaluations,
            seed,
            polish,
            polish_generations,
            hv_reference,
            search_text,
            warnings: loaded.warnings.clone(),
        })
    }

    /// A 64-bit FNV-1a hash of everything that defines the evaluations, for
    /// the resume check.
    pub fn hash(&self) -> String {
        let mut canonical = format!(
            "{}\n{:?}\n{:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?}",
            self.scenario.to_toml(),
            self.space.variables,
            self.space.derive_h2,
            self.space.h2_bounds,
            self.space.slip_tolerance,
            self.algorithm,
            self.objectives,
            self.population,
            self.generations,
            self.evaluations,
            self.seed,
            self.polish,
            self.polish_generations,
            self.hv_reference,
        );
        // Only when there are any, so that studies without them keep their hash.
        if !self.space.bounds.is_empty() {
            canonical.push_str(&format!("\n{:?}", self.space.bounds));
        }
        let mut h = crate::store::Fnv::default();
        h.update(canonical.as_bytes());
        h.hex()
    }

    /// Overrides the seed (from `--seed`).
    pub fn with_seed(mut self, seed: Option<u64>) -> Self {
        if let Some(s) = seed {
            self.seed = s;
        }
        self
    }
}

/// `[search.constraints]`: `column = limit` bounds a metric from above
/// (`max_joint_deg = 60`), `column = { min = x }` from below, in the
/// metric's file unit. With the pneumatic actuator `max_joint_deg ≤ 60`
/// holds unless the table bounds max_joint_deg from above itself (the
/// chains' geometry and side rule hold to about 60°; nothing stops a joint).
fn metric_bounds(
    search: &Table,
    source: &Source,
    scenario: &Scenario,
) -> Result<Vec<MetricBound>, ConfigError> {
    let mut bounds: Vec<MetricBound> = Vec::new();
    if let Some(item) = search.get("constraints") {
        let table = item.as_table().ok_or_else(|| {
            source.error(
                search,
                "constraints",
                "[search.constraints] must be a table of metric = limit",
            )
        })?;
        let columns: Vec<&str> = crate::metrics::METRICS.iter().map(|m| m.column).collect();
        for (name, item) in table.iter() {
            let e = |m: String| source.error(table, name, m);
            let metric = crate::metrics::METRICS
                .iter()
                .find(|m| m.column == name || m.name == name)
                .ok_or_else(|| {
                    let hint = did_you_mean(name, columns.iter().copied(), Quote::Key);
                    e(format!(
                        "unknown metric `{name}`{hint}; constraints bound metrics by column in their unit: {}",
                        columns.join(", ")
                    ))
                })?;
            let shape = || {
                e(format!(
                    "`{name}` must be an upper bound (`{name} = 60`) or a lower one (`{name} = {{ min = 1.0 }}`), a finite number in {}",
                    if metric.unit.is_empty() { "the metric's own terms" } else { metric.unit }
                ))
            };
            let (lower, limit) = match item.as_value() {
                Some(TomlValue::InlineTable(t)) if t.len() == 1 => {
                    let (k, v) = t.iter().next().expect("one entry");
                    let lower = match k {
                        "min" => true,
                        "max" => false,
                        _ => return Err(shape()),
                    };
                    (lower, number(v).ok_or_else(shape)?)
                }
                Some(v) => (false, number(v).ok_or_else(shape)?),
                None => return Err(shape()),
            };
            if !limit.is_finite() {
                return Err(shape());
            }
            if bounds
                .iter()
                .any(|b| b.metric.name == metric.name && b.lower == lower)
            {
                return Err(e(format!("`{}` is bounded twice", metric.column)));
            }
            bounds.push(MetricBound {
                metric,
                lower,
                limit,
            });
        }
    }
    let joint_bounded = bounds
        .iter()
        .any(|b| b.metric.name == "max_joint" && !b.lower);
    if scenario.model.actuator == crate::model::Actuator::Pneumatic && !joint_bounded {
        bounds.push(MetricBound {
            metric: crate::metrics::metric("max_joint").expect("a metric"),
            lower: false,
            limit: 60.0,
        });
    }
    Ok(bounds)
}

fn objective(name: &str) -> Option<Objective> {
    let m = crate::metrics::metric(name)?;
    Some(Objective {
        metric: m.name,
        column: m.column,
        maximize: m.sense == Sense::Maximize,
    })
}

/// Why no point of the box can meet the geometric constraints, if so.
fn impossible(space: &DesignSpace, scenario: &Scenario) -> Option<String> {
    let range = |name: &str, fixed: f64| {
        space
            .variables
            .iter()
            .find(|v| v.key.name == name)
            .map_or((fixed, fixed), |v| (v.lo, v.hi))
    };
    let r = &scenario.model.robot;
    let h1_hi = range("h1_mm", r.h1 * 1000.0).1;
    let h2_lo = if space.derive_h2 {
        let (a, b) = (
            range("lm0_mm", r.lm0 * 1000.0),
            range("ls0_mm", r.ls0 * 1000.0),
        );
        let derived = ((a.0 + b.0) / 2.0, (a.1 + b.1) / 2.0);
        let (lo, hi) = (
            derived.0.max(space.h2_bounds.0),
            derived.1.min(space.h2_bounds.1),
        );
        if lo > hi {
            return Some(format!(
                "h2 = (lm0 + ls0)/2 lies in [{}, {}] mm, which misses its bounds [{}, {}] mm",
                derived.0, derived.1, space.h2_bounds.0, space.h2_bounds.1
            ));
        }
        lo
    } else {
        range("h2_mm", r.h2 * 1000.0).0
    };
    (h2_lo > h1_hi / 2.0).then(|| {
        format!(
            "h2 ≥ {h2_lo} mm everywhere but h1/2 ≤ {} mm: h2 ≤ h1/2 cannot hold",
            h1_hi / 2.0
        )
    })
}
