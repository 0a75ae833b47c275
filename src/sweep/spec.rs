//! Sweep files: a scenario plus a `[sweep]` section (variables with
//! ranges, sampler, count, seed, constraint handling) and any number of
//! `[[sweep.heatmap]]` tables.

use std::path::Path;

use toml_edit::{Item, Table, Value as TomlValue};

use super::sampler::Sampler;
use crate::metrics::METRICS;
use crate::scenario::section::{Section, EQUALITY_DEFAULT};
use crate::scenario::{did_you_mean, pair, ConfigError, Quote, Scenario, Setting, Source, KEYS};
use crate::space::Variable;

/// How a heatmap reduces the other swept variables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Reduction {
    Max,
    Min,
    Mean,
}

/// One `[[sweep.heatmap]]`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct HeatmapSpec {
    /// Swept variables on the axes (key names, e.g. `h1_mm`).
    pub x: String,
    pub y: String,
    /// A metric name (`mean_vt`, …).
    pub metric: &'static str,
    pub reduction: Reduction,
    /// Bins per axis for samplers other than the grid (default 20).
    pub bins: usize,
}

/// A resolved sweep.
#[derive(Clone, Debug)]
pub struct SweepSpec {
    pub origin: String,
    pub base: Vec<Setting>,
    pub scenario: Scenario,
    pub variables: Vec<Variable>,
    pub sampler: Sampler,
    /// Derive h2 = (lm0 + ls0)/2 for every design.
    pub derive_h2: bool,
    /// Skip (and count) designs with h2 > h1/2 instead of simulating them.
    pub skip_infeasible: bool,
    /// Designs per chunk: the unit of work, of writing and of checkpoints.
    pub chunk: usize,
    pub heatmaps: Vec<HeatmapSpec>,
    /// A canonical text of everything that defines the rows, for the
    /// resume and merge checks.
    pub canonical: String,
    /// Non-fatal findings about the base scenario and the ranges' corners.
    pub warnings: Vec<String>,
}

/// One design of the sweep.
#[derive(Clone, Debug)]
pub struct SweepDesign {
    pub values: Vec<f64>,
    pub h2_mm: f64,
    pub scenario: Scenario,
    /// Whether h2 ≤ h1/2 holds.
    pub geometric_ok: bool,
}

/// Most cells a heatmap may have (its matrix is held in memory).
const MAX_HEATMAP_CELLS: u64 = 4_000_000;

const SWEEP_KEYS: [&str; 12] = [
    "sampler",
    "points",
    "count",
    "seed",
    "chunk",
    "second_order",
    "trajectories",
    "levels",
    "constraints",
    "equality",
    "variables",
    "heatmap",
];

impl SweepSpec {
    /// Loads a sweep file; `--set` overrides apply to the scenario.
    /// `--set sweep.KEY=VALUE` sets a top-level key of `[sweep]` (count,
    /// seed, points, chunk, sampler, …); other overrides go to the scenario.
    pub fn load(path: &Path, overrides: &[String]) -> Result<SweepSpec, ConfigError> {
        let origin = path.display().to_string();
        let text = crate::limits::read_input(path)
            .map_err(|e| ConfigError::at(&origin, None, format!("cannot read the file: {e}")))?;
        let source = Source::parse(&origin, &text)?;
        let mut base = Scenario::settings(&source, &["sweep"])?;
        for o in overrides.iter().filter(|o| !o.starts_with("sweep.")) {
            base.push(Setting::parse_override(o)?);
        }
        let loaded = Scenario::build(&base)?;
        let sweep = match source.root().get("sweep") {
            Some(Item::Table(t)) => t,
            _ => {
                return Err(ConfigError::at(
                    &source.origin,
                    None,
                    "a sweep file needs a [sweep] section",
                ))
            }
        };
        let section = Section::new(
            &source,
            "sweep",
            sweep,
            &SWEEP_KEYS,
            &SWEEP_KEYS[..SWEEP_KEYS.len() - 2],
            overrides,
        )?;
        let err = |key: &str, msg: String| section.error_at(key, msg);
        let whole = |k: &str, default: u64, min: u64| -> Result<u64, ConfigError> {
            Ok(section.whole(k, min)?.unwrap_or(default))
        };
        let derive_h2 = section.boolean("equality", EQUALITY_DEFAULT)?;
        let mut loaded_warnings: Vec<String> = Vec::new();
        let skip_infeasible =
            section.choice("constraints", &["skip", "evaluate"], "skip")? == "skip";
        let default_points = whole("points", 11, 1)?;
        let seed = whole("seed", 1, 0)?;
        let chunk = whole("chunk", 256, 1)?;
        crate::limits::check_batch_memory(
            "`sweep.chunk`",
            chunk,
            loaded.scenario.model.robot.links,
        )
        .map_err(|m| err("chunk", m))?;
        let chunk = chunk as usize;

        let vars = sweep
            .get("variables")
            .and_then(Item::as_table)
            .ok_or_else(|| err("variables", "[sweep.variables] is missing: name = [lower, upper], or { range = [lower, upper], points = N }".into()))?;
        let mut variables = Vec::new();
        let mut points = Vec::new();
        // A variable with its own `points` (only a grid has points).
        let mut own_points: Option<String> = None;
        for (name, item) in vars.iter() {
            let verr = |m: String| source.error(vars, name, m);
            let key = crate::scenario::key_by_name(name).ok_or_else(|| {
                let names: Vec<&str> = KEYS.iter().map(|k| k.name).collect();
                let hint = did_you_mean(name, names.iter().copied(), Quote::Key);
                verr(format!("unknown variable `{name}`{hint}; any scenario key can be swept (h1_mm, links, mu_b, dt_s, …)"))
            })?;
            if matches!(key.kind, crate::scenario::Kind::Name(_)) {
                return Err(verr(format!("`{name}` takes a name, not a number, so it cannot be swept: set it in the scenario or with --set")));
            }
            let (range, p) = match item.as_value() {
                Some(TomlValue::Array(a)) => (a.clone(), default_points),
                Some(TomlValue::InlineTable(t)) => {
                    for (k, _) in t.iter() {
                        if k != "range" && k != "points" {
                            return Err(verr(format!("unknown key `{k}` for `{name}`: use range = [lower, upper] and points = N")));
                        }
                    }
                    let range = t
                        .get("range")
                        .and_then(|v| v.as_array())
                        .cloned()
                        .ok_or_else(|| verr(format!("`{name}` needs range = [lower, upper]")))?;
                    if t.get("points").is_some() {
                        own_points.get_or_insert_with(|| name.to_string());
                    }
                    let p = match t.get("points") {
                        None => default_points,
                        Some(TomlValue::Integer(i)) if *i.value() >= 1 => *i.value() as u64,
                        Some(v) => {
                            return Err(verr(format!(
                                "points of `{name}` must be a whole number ≥ 1, not {v}"
                            )))
                        }
                    };
                    (range, p)
                }
                _ => {
                    return Err(verr(format!(
                    "`{name}` must be [lower, upper] or {{ range = [lower, upper], points = N }}"
                )))
                }
            };
            let [lo, hi] = pair(&TomlValue::Array(range))
                .ok_or_else(|| verr(format!("`{name}` needs two finite bounds")))?;
            if !(lo <= hi) {
                return Err(verr(format!("`{name}` has inverted bounds [{lo}, {hi}]")));
            }
            if let Some(why) = Variable::range_error(key, lo, hi, &loaded.scenario) {
                return Err(verr(why));
            }
            if key.kind == crate::scenario::Kind::RealOrAuto && lo <= 0.0 {
                return Err(verr(format!("`{name}` must stay positive")));
            }
            if derive_h2 && key.name == "h2_mm" {
                return Err(verr("h2_mm is derived from lm0 and ls0 when `equality = true`; sweep lm0_mm and ls0_mm instead".into()));
            }
            if variables
                .iter()
                .any(|v: &Variable| std::ptr::eq(v.key, key))
            {
                return Err(verr(format!(
                    "`{}` is swept twice (as `{name}` and under another spelling): each variable once",
                    key.path()
                )));
            }
            variables.push(Variable { key, lo, hi });
            points.push(p);
        }
        if let Some(e) = crate::space::overridden(&base, &variables, derive_h2, true) {
            return Err(e);
        }
        if variables.is_empty() {
            return Err(err("variables", "[sweep.variables] is empty".into()));
        }
        let count = |name: &str| match whole("count", 0, 1)? {
            0 => Err(err("count", format!("the {name} sampler needs `count`"))),
            c => Ok(c),
        };
        let sampler_name = section.choice(
            "sampler",
            &["grid", "lhs", "sobol", "saltelli", "morris"],
            "grid",
        )?;
        for (key, owner) in [
            ("second_order", "saltelli"),
            ("trajectories", "morris"),
            ("levels", "morris"),
        ] {
            if section.has(key) && sampler_name != owner {
                return Err(err(
                    key,
                    format!("`sweep.{key}` is for the {owner} sampler, not {sampler_name}: it would be ignored"),
                ));
            }
        }
        let sampler = match sampler_name {
            "grid" => {
                if section.has("seed") {
                    return Err(err(
                        "seed",
                        "`sweep.seed` draws the lhs, sobol, saltelli and morris samplers; a grid has no randomness: it would be ignored".into(),
                    ));
                }
                if section.has("count") {
                    return Err(err(
                        "count",
                        "`sweep.count` is for the lhs, sobol and saltelli samplers; a grid has `points` per variable (its count is their product)".into(),
                    ));
                }
                if points
                    .iter()
                    .try_fold(1u64, |acc, &p| acc.checked_mul(p))
                    .is_none()
                {
                    return Err(err(
                        "points",
                        format!(
                            "the grid has more than 2^64 designs ({} points per variable); use fewer points, or the lhs or sobol sampler",
                            points.iter().map(u64::to_string).collect::<Vec<_>>().join(" × ")
                        ),
                    ));
                }
                Sampler::Grid { points }
            }
            name @ ("lhs" | "sobol" | "saltelli" | "morris")
                if section.has("points") || own_points.is_some() =>
            {
                let whose = own_points.map_or("`sweep.points`".to_string(), |v| {
                    format!("`points` of `{v}`")
                });
                return Err(err(
                    if section.has("points") {
                        "points"
                    } else {
                        "variables"
                    },
                    format!(
                        "{whose} is for the grid sampler; the {name} sampler takes {}",
                        if name == "morris" {
                            "`trajectories`"
                        } else {
                            "`count` designs"
                        }
                    ),
                ));
            }
            "lhs" => Sampler::Lhs {
                count: count("lhs")?,
                seed,
            },
            "sobol" => {
                if variables.len() > 256 {
                    return Err(err(
                        "variables",
                        "the sobol sampler supports at most 256 variables".into(),
                    ));
                }
                Sampler::Sobol {
                    count: count("sobol")?,
                    seed,
                }
            }
            "saltelli" => {
                if variables.len() > 128 {
                    return Err(err(
                        "variables",
                        "the saltelli sampler supports at most 128 variables (its Sobol points have 2 per variable, at most 256)".into(),
                    ));
                }
                let base = count("saltelli")?;
                let second_order = section.boolean("second_order", false)?;
                if second_order && variables.len() < 2 {
                    return Err(err(
                        "second_order",
                        "second-order indices need at least two swept variables".into(),
                    ));
                }
                let s = Sampler::Saltelli {
                    base,
                    dims: variables.len(),
                    seed,
                    second_order,
                };
                if base.checked_mul(s.block()).is_none() {
                    return Err(err(
                        "count",
                        format!(
                            "{base} base rows × {} designs each is more than 2^64 designs",
                            s.block()
                        ),
                    ));
                }
                s
            }
            _ => {
                if section.has("count") {
                    return Err(err(
                        "count",
                        "the morris sampler takes `trajectories` (each of d + 1 designs), not `count`".into(),
                    ));
                }
                let trajectories =
                    match section.whole("trajectories", 2)? {
                        Some(r) => r,
                        None => return Err(err(
                            "trajectories",
                            "the morris sampler needs `trajectories` (r ≥ 2; 10 to 50 is usual)"
                                .into(),
                        )),
                    };
                let levels = section.whole("levels", 2)?.unwrap_or(4);
                if levels % 2 == 1 {
                    return Err(err(
                        "levels",
                        format!("`sweep.levels` must be even (each level needs a partner Δ = p/(2(p−1)) away), not {levels}"),
                    ));
                }
                let s = Sampler::Morris {
                    trajectories,
                    dims: variables.len(),
                    levels,
                    seed,
                };
                if trajectories.checked_mul(s.block()).is_none() {
                    return Err(err("trajectories", format!("{trajectories} trajectories × {} designs each is more than 2^64 designs", s.block())));
                }
                s
            }
        };
        if let Sampler::Saltelli { base, .. } = sampler {
            if !base.is_power_of_two() {
                let up = base.next_power_of_two();
                loaded_warnings.push(format!(
                    "`sweep.count` = {base} base rows: the Sobol points' balance holds for powers of two; {} or {up} gives better-converged indices",
                    up / 2
                ));
            }
        }
        let mut heatmaps = Vec::new();
        if let Some(item) = sweep.get("heatmap") {
            let tables = item
                .as_array_of_tables()
                .ok_or_else(|| err("heatmap", "heatmaps are [[sweep.heatmap]] tables".into()))?;
            for t in tables.iter() {
                let h = heatmap(&source, t, &variables)?;
                if let (Sampler::Grid { .. }, Some(_)) = (&sampler, t.get("bins")) {
                    return Err(source.error(
                        t,
                        "bins",
                        "`bins` is for the lhs, sobol, saltelli and morris samplers; a grid heatmap has a cell per grid point (its `points`)",
                    ));
                }
                if let Sampler::Grid { points } = &sampler {
                    let at = |name: &str| {
                        variables
                            .iter()
                            .position(|v| v.key.name == name)
                            .map_or(1, |j| points[j])
                    };
                    let cells = at(&h.x).saturating_mul(at(&h.y));
                    if cells > MAX_HEATMAP_CELLS {
                        return Err(err(
                            "heatmap",
                            format!("the heatmap of {} × {} would have {cells} cells, more than {MAX_HEATMAP_CELLS}; use fewer points", h.x, h.y),
                        ));
                    }
                }
                heatmaps.push(h);
            }
        }
        let mut warnings = loaded.warnings.clone();
        warnings.extend(loaded_warnings);
        let spec = SweepSpec {
            origin: source.origin.clone(),
            canonical: String::new(),
            warnings,
            base,
            scenario: loaded.scenario,
            variables,
            sampler,
            derive_h2,
            skip_infeasible,
            chunk,
            heatmaps,
        };
        // Catch bounds that make invalid scenarios now, not at 3 a.m.
        let mut spec = spec;
        for corner in [0.0, 1.0] {
            let d = spec.design_at(&vec![corner; spec.variables.len()]);
            if let Err((path, message)) = d.scenario.validate() {
                if path != "robot.h2_mm" {
                    return Err(err(
                        "variables",
                        format!("the ranges allow invalid designs: {message}"),
                    ));
                }
            }
            for raw in d.scenario.plausibility() {
                let w = format!("some designs of the sweep: {raw}");
                if !spec.warnings.contains(&w) && !spec.warnings.contains(&raw) {
                    spec.warnings.push(w);
                }
            }
        }
        let canonical = spec.canonical_toml();
        Ok(SweepSpec { canonical, ..spec })
    }

    /// Number of designs in the whole sweep.
    pub fn count(&self) -> u64 {
        self.sampler.count()
    }

    /// The design at `index`.
    pub fn design(&self, index: u64) -> SweepDesign {
        self.design_at(&self.sampler.point(index, self.variables.len()))
    }

    fn design_at(&self, unit: &[f64]) -> SweepDesign {
        let (values, scenario) =
            crate::space::scenario_for(&self.base, &self.variables, unit, self.derive_h2);
        let r = &scenario.model.robot;
        SweepDesign {
            values,
            h2_mm: r.h2 * 1000.0,
            geometric_ok: r.h2 <= r.h1 / 2.0,
            scenario,
        }
    }

    /// Everything that defines the rows as a sweep file (study.toml): the
    /// whole scenario and a `[sweep]` section with every setting written
    /// out, numbers exact, so it loads back as the same sweep.
    fn canonical_toml(&self) -> String {
        let mut t = self.scenario.to_toml();
        t.push_str("[sweep]\n");
        match &self.sampler {
            Sampler::Grid { .. } => t.push_str("sampler = \"grid\"\n"),
            Sampler::Lhs { count, seed } => t.push_str(&format!(
                "sampler = \"lhs\"\ncount = {count}\nseed = {seed}\n"
            )),
            Sampler::Sobol { count, seed } => t.push_str(&format!(
                "sampler = \"sobol\"\ncount = {count}\nseed = {seed}\n"
            )),
            Sampler::Saltelli {
                base,
                seed,
                second_order,
                ..
            } => t.push_str(&format!(
                "sampler = \"saltelli\"\ncount = {base}\nseed = {seed}\nsecond_order = {second_order}\n"
            )),
            Sampler::Morris {
                trajectories,
                levels,
                seed,
                ..
            } => t.push_str(&format!(
                "sampler = \"morris\"\ntrajectories = {trajectories}\nlevels = {levels}\nseed = {seed}\n"
            )),
        }
        t.push_str(&format!("equality = {}\n", self.derive_h2));
        let constraints = if self.skip_infeasible {
            "skip"
        } else {
            "evaluate"
        };
        t.push_str(&format!(
            "constraints = \"{constraints}\"\n\n[sweep.variables]\n"
        ));
        for (j, v) in self.variables.iter().enumerate() {
            let range = format!("[{:?}, {:?}]", v.lo, v.hi);
            match &self.sampler {
                Sampler::Grid { points } => t.push_str(&format!(
                    "{} = {{ range = {range}, points = {} }}\n",
                    v.key.name, points[j]
                )),
                _ => t.push_str(&format!("{} = {range}\n", v.key.name)),
            }
        }
        t
    }

    /// The canonical text of pamsnake before study.toml was TOML (Rust
    /// `Debug` text), whose hash old checkpoints hold.
    fn legacy_canonical(&self) -> String {
        format!(
            "{}\n[sweep]\nsampler = {:?}\nequality = {}\nskip = {}\nvariables = {:?}\n",
            self.scenario.to_toml(),
            self.sampler,
            self.derive_h2,
            self.skip_infeasible,
            self.variables
                .iter()
                .map(|v| (v.key.path(), v.lo, v.hi))
                .collect::<Vec<_>>()
        )
    }

    /// A 64-bit FNV-1a hash of the canonical text.
    pub fn hash(&self) -> String {
        let mut h = crate::store::Fnv::default();
        h.update(self.canonical.as_bytes());
        h.hex()
    }

    /// Whether a checkpoint's `study_hash` is this sweep's: today's hash, or
    /// the one of the same sweep under the older canonical text, so that
    /// runs started before it changed still resume and merge.
    pub fn is_hash(&self, hash: &str) -> bool {
        let mut old = crate::store::Fnv::default();
        old.update(self.legacy_canonical().as_bytes());
        hash == self.hash() || hash == old.hex()
    }
}

fn heatmap(source: &Source, t: &Table, variables: &[Variable]) -> Result<HeatmapSpec, ConfigError> {
    let e = |k: &str, m: String| source.error(t, k, m);
    for (k, _) in t.iter() {
        if !["x", "y", "metric", "reduction", "bins"].contains(&k) {
            return Err(e(k, format!("unknown key `{k}` in [[sweep.heatmap]]; valid keys: x, y, metric, reduction, bins")));
        }
    }
    let axis = |k: &str| -> Result<String, ConfigError> {
        let name = t.get(k).and_then(Item::as_str).ok_or_else(|| {
            e(
                k,
                format!("[[sweep.heatmap]] needs `{k}`, a swept variable"),
            )
        })?;
        variables
            .iter()
            .find(|v| v.key.name == name || v.key.path() == name)
            .map(|v| v.key.name.to_string())
            .ok_or_else(|| {
                e(
                    k,
                    format!(
                        "`{name}` is not a swept variable; swept: {}",
                        variables
                            .iter()
                            .map(|v| v.key.name)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
    };
    let (x, y) = (axis("x")?, axis("y")?);
    if x == y {
        return Err(e("y", "a heatmap needs two different variables".into()));
    }
    let m = t.get("metric").and_then(Item::as_str).unwrap_or("mean_vt");
    let metric = METRICS
        .iter()
        .find(|c| c.name == m || c.column == m)
        .map(|c| c.name)
        .ok_or_else(|| {
            e(
                "metric",
                format!(
                    "unknown metric `{m}`; metrics: {}",
                    crate::metrics::names().join(", ")
                ),
            )
        })?;
    let reduction = match t.get("reduction").and_then(Item::as_str).unwrap_or("max") {
        "max" => Reduction::Max,
        "min" => Reduction::Min,
        "mean" => Reduction::Mean,
        other => {
            return Err(e(
                "reduction",
                format!("`reduction` must be max, min or mean, not {other}"),
            ))
        }
    };
    let bins = match t.get("bins").map(|b| (b.as_integer(), b)) {
        None => 20,
        Some((Some(b), _)) if (1..=1000).contains(&b) => b as usize,
        Some((_, b)) => {
            let shown = b
                .as_value()
                .map_or("a table".to_string(), |v| v.to_string());
            return Err(e(
                "bins",
                format!(
                    "`bins` must be a whole number from 1 to 1000, not {}",
                    shown.trim()
                ),
            ));
        }
    };
    Ok(HeatmapSpec {
        x,
        y,
        metric,
        reduction,
        bins,
    })
}
