//! Global sensitivity: the estimators on functions with known indices
//! (Ishigami, Sobol's g-function, a linear function for Morris), on the
//! samplers' own points; and end to end, a Saltelli sweep's
//! sensitivity.csv byte for byte the same after shards are merged or a
//! killed run is resumed, failed designs dropped and counted, too many of
//! them refused.

use std::f64::consts::PI;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use pamsnake::sweep::sampler::{mix, morris_delta, morris_path, Sampler};
use pamsnake::sweep::sensitivity::estimators::{morris, sobol, Trajectory};

fn saltelli(base: u64, dims: usize, second_order: bool) -> Sampler {
    Sampler::Saltelli {
        base,
        dims,
        seed: 11,
        second_order,
    }
}

fn values(s: &Sampler, dims: usize, f: impl Fn(&[f64]) -> f64) -> Vec<f64> {
    (0..s.count()).map(|i| f(&s.point(i, dims))).collect()
}

fn ishigami(u: &[f64]) -> f64 {
    let x: Vec<f64> = u.iter().map(|v| -PI + 2.0 * PI * v).collect();
    let (a, b) = (7.0, 0.1);
    x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin()
}

/// The Ishigami function's indices in closed form (a = 7, b = 0.1).
fn ishigami_truth() -> ([f64; 3], [f64; 3], f64) {
    let (a, b) = (7.0f64, 0.1f64);
    let v1 = 0.5 * (1.0 + b * PI.powi(4) / 5.0).powi(2);
    let v2 = a * a / 8.0;
    let v13 = b * b * PI.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
    let v = v1 + v2 + v13;
    (
        [v1 / v, v2 / v, 0.0],
        [(v1 + v13) / v, v2 / v, v13 / v],
        v13 / v,
    )
}

fn within(name: &str, est: f64, conf: f64, truth: f64) {
    assert!(
        conf > 0.0 && conf < 0.08,
        "{name}: the interval ±{conf} is not a useful one"
    );
    assert!(
        (est - truth).abs() <= conf,
        "{name}: {est} ± {conf} misses the truth {truth}"
    );
}

#[test]
fn ishigami_indices_lie_within_their_bootstrap_intervals() {
    let (s1, st, s13) = ishigami_truth();
    for second in [false, true] {
        let s = saltelli(4096, 3, second);
        let y = values(&s, 3, ishigami);
        let r = sobol(&y, 3, second, 500, 5).unwrap();
        for j in 0..3 {
            within(&format!("S1[{j}]"), r.s1[j], r.s1_conf[j], s1[j]);
            within(&format!("ST[{j}]"), r.st[j], r.st_conf[j], st[j]);
        }
        if second {
            let (m, conf) = r.s2.unwrap();
            for (j, k, truth) in [(0, 1, 0.0), (0, 2, s13), (1, 2, 0.0)] {
                within(&format!("S2[{j}{k}]"), m[j][k], conf[j][k], truth);
            }
        } else {
            assert!(r.s2.is_none());
        }
    }
}

fn g_function(a: &[f64]) -> impl Fn(&[f64]) -> f64 + '_ {
    move |u: &[f64]| {
        u.iter()
            .zip(a)
            .map(|(x, a)| ((4.0 * x - 2.0).abs() + a) / (1.0 + a))
            .product()
    }
}

#[test]
fn g_function_indices_lie_within_their_bootstrap_intervals() {
    let a = [0.0, 1.0, 4.5, 9.0, 99.0, 99.0];
    let vj: Vec<f64> = a
        .iter()
        .map(|a| 1.0 / (3.0 * (1.0 + a) * (1.0 + a)))
        .collect();
    let v = vj.iter().map(|v| 1.0 + v).product::<f64>() - 1.0;
    let s = saltelli(8192, a.len(), false);
    let y = values(&s, a.len(), g_function(&a));
    let r = sobol(&y, a.len(), false, 500, 9).unwrap();
    for j in 0..a.len() {
        let others: f64 = (0..a.len())
            .filter(|&k| k != j)
            .map(|k| 1.0 + vj[k])
            .product();
        within(&format!("S1[{j}]"), r.s1[j], r.s1_conf[j], vj[j] / v);
        within(
            &format!("ST[{j}]"),
            r.st[j],
            r.st_conf[j],
            vj[j] * others / v,
        );
    }
}

#[test]
fn saltelli_blocks_are_saltellis_matrices() {
    // Row r's block: A, AB_j (A with B's column j), BA_j, B.
    let d = 4;
    let s = saltelli(8, d, true);
    assert_eq!(s.count(), 8 * (2 * d as u64 + 2));
    for r in 0..8u64 {
        let p = |k: u64| s.point(r * s.block() + k, d);
        let (a, b) = (p(0), p(2 * d as u64 + 1));
        assert!(a.iter().zip(&b).all(|(x, y)| x != y));
        for j in 0..d {
            let ab = p(1 + j as u64);
            let ba = p(1 + (d + j) as u64);
            for k in 0..d {
                assert_eq!(ab[k], if k == j { b[k] } else { a[k] });
                assert_eq!(ba[k], if k == j { a[k] } else { b[k] });
            }
        }
    }
}

/// A trajectory's values and moves, owned.
struct Path1 {
    y: Vec<f64>,
    at: Vec<usize>,
    delta: Vec<f64>,
}

impl Path1 {
    fn view(&self) -> Trajectory<'_> {
        Trajectory {
            y: &self.y,
            moved_at: self.at.clone(),
            delta: self.delta.clone(),
        }
    }
}

/// The Morris trajectories of a sampler, with each point's value of `f`.
fn paths(r: u64, d: usize, levels: u64, f: impl Fn(&[f64]) -> f64) -> Vec<Path1> {
    let s = Sampler::Morris {
        trajectories: r,
        dims: d,
        levels,
        seed: 4,
    };
    let delta = morris_delta(levels);
    let mut out = Vec::new();
    for t in 0..r {
        let pts: Vec<Vec<f64>> = (0..=d as u64)
            .map(|k| s.point(t * s.block() + k, d))
            .collect();
        let (_, order, up) = morris_path(d, levels, mix(4, t));
        let mut at = vec![0; d];
        for (step, &j) in order.iter().enumerate() {
            at[j] = step;
            // Exactly one coordinate moves, by ±Δ, and stays in [0, 1].
            let (p, q) = (&pts[step], &pts[step + 1]);
            for k in 0..d {
                if k == j {
                    let want = if up[j] { delta } else { -delta };
                    assert!((q[k] - p[k] - want).abs() < 1e-12);
                } else {
                    assert_eq!(p[k], q[k]);
                }
            }
            assert!(q.iter().all(|x| (0.0..=1.0).contains(x)));
        }
        out.push(Path1 {
            y: pts.iter().map(|p| f(p)).collect(),
            at,
            delta: up.iter().map(|&u| if u { delta } else { -delta }).collect(),
        });
    }
    out
}

#[test]
fn morris_effects_of_a_linear_function_are_its_slopes() {
    let c = [3.0, -1.5, 0.0, 0.25];
    let owned = paths(20, 4, 4, |x| x.iter().zip(&c).map(|(x, c)| x * c).sum());
    let t: Vec<Trajectory> = owned.iter().map(Path1::view).collect();
    let m = morris(&t, 4, 200, 1).unwrap();
    for (j, c) in c.iter().enumerate() {
        assert!((m.mu[j] - c).abs() < 1e-12, "μ[{j}] = {}", m.mu[j]);
        assert!((m.mu_star[j] - c.abs()).abs() < 1e-12);
        assert!(m.sigma[j] < 1e-12);
    }
}

#[test]
fn morris_ranks_the_g_functions_variables_by_importance() {
    let a = [0.0, 1.0, 4.5, 9.0, 99.0];
    let owned = paths(40, a.len(), 4, g_function(&a));
    let t: Vec<Trajectory> = owned.iter().map(Path1::view).collect();
    let m = morris(&t, a.len(), 200, 1).unwrap();
    for j in 1..a.len() {
        assert!(
            m.mu_star[j - 1] > m.mu_star[j],
            "μ* {:?} not in the order of the g-function's a",
            m.mu_star
        );
    }
    assert!(m.mu_star_conf.iter().all(|c| c.is_finite() && *c > 0.0));
}

// ---- End to end --------------------------------------------------------

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A small Saltelli sweep: 3 variables, 16 base rows, 0.3-s simulations.
fn study(dir: &Path, extra: &str) -> String {
    let p = dir.join("sa.toml");
    std::fs::write(
        &p,
        format!(
            "[robot]\nlinks = 2\n[sim]\nduration_s = 0.3\nsettle_s = 0.1\n\
             [sweep]\nsampler = \"saltelli\"\ncount = 16\nseed = 5\nchunk = 8\n{extra}\n\
             [sweep.variables]\nk_n_per_mm = [0.2, 0.8]\nmu_b = [0.05, 0.5]\nfrequency_hz = [0.5, 2.0]\n"
        ),
    )
    .unwrap();
    p.to_str().unwrap().to_string()
}

fn sweep(study: &str, out: &Path, extra: &[&str]) -> Output {
    bin()
        .args([
            "sweep",
            study,
            "--out",
            out.to_str().unwrap(),
            "--backend",
            "cpu",
        ])
        .args(extra)
        .output()
        .unwrap()
}

fn file(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name))
        .unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()))
}

#[test]
fn sensitivity_csv_is_the_same_after_merging_shards_or_resuming() {
    let work = tempfile::tempdir().unwrap();
    let st = study(work.path(), "");
    let whole = work.path().join("whole");
    let o = sweep(&st, &whole, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("ranked by ST"),
        "{}",
        text(&o.stdout)
    );
    let reference = file(&whole, "sensitivity.csv");
    assert_eq!(reference.lines().count(), 1 + 3 * 10, "{reference}");
    assert!(whole.join("sensitivity-mean_vt.png").exists());

    // Shards, merged.
    let mut shards = Vec::new();
    for i in 0..3 {
        let d = work.path().join(format!("shard{i}"));
        let o = sweep(&st, &d, &["--shard", &format!("{i}/3")]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(
            !d.join("sensitivity.csv").exists(),
            "a shard alone has no indices"
        );
        shards.push(d);
    }
    let merged = work.path().join("merged");
    let o = bin()
        .arg("merge")
        .args(&shards)
        .args(["--out", merged.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(file(&merged, "sensitivity.csv"), reference, "merged");

    // Killed mid-run, resumed.
    let killed = work.path().join("killed");
    let mut child = bin()
        .args([
            "sweep",
            &st,
            "--out",
            killed.to_str().unwrap(),
            "--backend",
            "cpu",
            "--threads",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let rows = || {
        std::fs::read_to_string(killed.join("results.csv"))
            .map(|t| t.lines().count())
            .unwrap_or(0)
    };
    while rows() < 20 && child.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(1));
    }
    let _ = child.kill();
    child.wait().unwrap();
    assert!(
        rows() < 1 + 80,
        "the kill landed after the run had finished"
    );
    let o = sweep(&st, &killed, &["--resume"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(file(&killed, "sensitivity.csv"), reference, "resumed");

    // The command on the finished folder gives the same file again.
    let o = bin()
        .args(["sensitivity", whole.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(file(&whole, "sensitivity.csv"), reference, "rerun");
}

#[test]
fn failed_designs_drop_their_rows_counted_and_too_many_are_refused() {
    // h1 down to 2·h2 and below: designs with h2 > h1/2 are skipped, not
    // simulated; their base rows must not enter the indices.
    let work = tempfile::tempdir().unwrap();
    let p = work.path().join("skip.toml");
    std::fs::write(
        &p,
        "[robot]\nlinks = 2\n[sim]\nduration_s = 0.3\nsettle_s = 0.1\n\
         [sweep]\nsampler = \"saltelli\"\ncount = 32\nseed = 2\n\
         [sweep.variables]\nh1_mm = [70.0, 150.0]\nlm0_mm = [60.0, 80.0]\nmu_b = [0.05, 0.5]\n",
    )
    .unwrap();
    let out = work.path().join("run");
    let st = p.to_str().unwrap();
    let o = sweep(st, &out, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // Count the base rows (blocks of d + 2 = 5 designs) holding a skipped design.
    let mut r = csv::Reader::from_path(out.join("results.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let (ci, cs) = (
        h.iter().position(|c| c == "index").unwrap(),
        h.iter().position(|c| c == "status").unwrap(),
    );
    let mut bad = [false; 32];
    let mut skipped = 0;
    for rec in r.records() {
        let rec = rec.unwrap();
        if &rec[cs] != "ok" {
            skipped += 1;
            bad[rec[ci].parse::<usize>().unwrap() / 5] = true;
        }
    }
    let dropped = bad.iter().filter(|b| **b).count();
    assert!(
        skipped > 0 && dropped > 0 && dropped < 32,
        "{skipped} skipped, {dropped} rows"
    );
    // Over 5% of the rows: refused, with the count and the reason.
    let sens = file(&out, "sensitivity.csv");
    let line = sens
        .lines()
        .find(|l| l.starts_with("mean_vt,h1_mm,"))
        .unwrap();
    assert!(
        line.contains(&format!("{dropped} of 32 base rows")),
        "{line}"
    );
    assert!(
        line.starts_with("mean_vt,h1_mm,,,,,"),
        "refused without numbers: {line}"
    );
    // Allowed: computed from the other rows, the count written.
    let o = bin()
        .args([
            "sensitivity",
            out.to_str().unwrap(),
            "--max-failed",
            "0.9",
            "--metrics",
            "mean_vt",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains(&format!("({dropped} of 32 dropped")),
        "{}",
        text(&o.stdout)
    );
    let sens = file(&out, "sensitivity.csv");
    let line = sens
        .lines()
        .find(|l| l.starts_with("mean_vt,h1_mm,"))
        .unwrap();
    let cells: Vec<&str> = line.split(',').collect();
    assert!(cells[2].parse::<f64>().is_ok(), "{line}");
    assert_eq!(cells[6], (32 - dropped).to_string());
    assert_eq!(cells[7], dropped.to_string());
}

#[test]
fn bad_sensitivity_inputs_are_clear_errors() {
    let work = tempfile::tempdir().unwrap();
    let refused = |args: &[&str], want: &str| {
        let o = bin().args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains(want),
            "{args:?}: {}",
            text(&o.stderr)
        );
    };
    // Keys of one sampler on another.
    let st = study(work.path(), "levels = 4");
    refused(&["sweep", &st], "`sweep.levels` is for the morris sampler");
    let st = study(work.path(), "trajectories = 4");
    refused(
        &["sweep", &st],
        "`sweep.trajectories` is for the morris sampler",
    );
    let st = study(work.path(), "");
    let text_of = std::fs::read_to_string(&st).unwrap();
    std::fs::write(
        &st,
        text_of.replace(
            "sampler = \"saltelli\"\ncount = 16",
            "sampler = \"morris\"\ntrajectories = 4\nlevels = 3",
        ),
    )
    .unwrap();
    refused(&["sweep", &st], "must be even");
    // Not a sensitivity sweep; an unfinished one.
    let grid = work.path().join("grid");
    let o = bin()
        .args([
            "sweep",
            "sweeps/module-h1-w.toml",
            "--out",
            grid.to_str().unwrap(),
            "--set",
            "sim.duration_s=0.2",
            "--set",
            "sim.settle_s=0.1",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    refused(
        &["sensitivity", grid.to_str().unwrap()],
        "not a sensitivity sweep",
    );
    let st = study(work.path(), "");
    let part = work.path().join("part");
    let o = sweep(&st, &part, &["--shard", "0/2"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    refused(&["sensitivity", part.to_str().unwrap()], "finish the run");
    refused(
        &["sensitivity", part.to_str().unwrap(), "--metrics", "speed"],
        "unknown metric `speed`",
    );
    refused(
        &["sensitivity", part.to_str().unwrap(), "--max-failed", "2"],
        "--max-failed must be",
    );
}

#[test]
fn a_morris_sweep_ranks_its_variables() {
    let work = tempfile::tempdir().unwrap();
    let st = study(work.path(), "");
    let t = std::fs::read_to_string(&st).unwrap();
    std::fs::write(
        &st,
        t.replace(
            "sampler = \"saltelli\"\ncount = 16",
            "sampler = \"morris\"\ntrajectories = 6",
        ),
    )
    .unwrap();
    let out = work.path().join("m");
    let o = sweep(&st, &out, &[]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("ranked by μ*"),
        "{}",
        text(&o.stdout)
    );
    let s = file(&out, "sensitivity.csv");
    assert!(
        s.starts_with("metric,variable,mu,mu_star,mu_star_conf,sigma,trajectories,dropped,note\n")
    );
    // 6 trajectories of d + 1 = 4 designs.
    assert_eq!(file(&out, "results.csv").lines().count(), 1 + 24);
    let line = s.lines().find(|l| l.starts_with("mean_vt,mu_b,")).unwrap();
    let mu_star: f64 = line.split(',').nth(3).unwrap().parse().unwrap();
    assert!(mu_star > 0.0, "{line}");
}
