//! Fuzzing the scenario, study and sweep parsers (issue 10): mutated example
//! files and random `--set` overrides must give a value or a `ConfigError`,
//! never a panic or an allocation abort. Bounded: `PAMSNAKE_FUZZ_CASES`
//! cases per target (default 3000, about a second or two); run with
//! e.g. 400000 for a long local campaign.

use std::path::Path;

use pamsnake::scenario::{Scenario, Source};
use pamsnake::search::study::Study;
use pamsnake::sweep::spec::SweepSpec;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

const SEEDS: [&str; 8] = [
    include_str!("../sweeps/friction-mub-mun.toml"),
    include_str!("../sweeps/gait-n4.toml"),
    include_str!("../sweeps/module-h1-w.toml"),
    include_str!("../sweeps/module-k-lm0.toml"),
    include_str!("../sweeps/nlink-codesign.toml"),
    include_str!("../sweeps/paper-module.toml"),
    include_str!("../sweeps/paper-table1.toml"),
    include_str!("../sweeps/pareto-speed-energy.toml"),
];

/// Keys and values that reach the interesting branches.
const KEYS: [&str; 24] = [
    "robot.links",
    "robot.h1_mm",
    "robot.h2_mm",
    "robot.m_kg",
    "gait.amplitude_deg",
    "gait.frequency_hz",
    "sim.dt_s",
    "sim.max_dt_s",
    "sim.duration_s",
    "sim.settle_s",
    "search.population",
    "search.generations",
    "search.evaluations",
    "search.seed",
    "search.algorithm",
    "search.objectives",
    "search.hv_reference",
    "search.polish_generations",
    "sweep.count",
    "sweep.points",
    "sweep.chunk",
    "sweep.sampler",
    "sweep.seed",
    "sweep.equality",
];
const VALUES: [&str; 26] = [
    "0",
    "1",
    "-1",
    "2",
    "4",
    "257",
    "1e300",
    "1e19",
    "-1e300",
    "5e-324",
    "nan",
    "inf",
    "-inf",
    "4294967297",
    "18446744073709551615",
    "9223372036854775807",
    "1000000000000",
    "\"auto\"",
    "\"lhs\"",
    "\"sobol\"",
    "\"grid\"",
    "true",
    "[1, 2]",
    "[\"mean_vt\", \"cost_of_transport\"]",
    "{ range = [1, 2], points = 3 }",
    "",
];

fn cases() -> u32 {
    std::env::var("PAMSNAKE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000)
}

/// A mutation of a seed file: lines dropped, duplicated or rewritten with a
/// hostile value, bytes flipped.
fn mutated() -> impl Strategy<Value = String> {
    (
        0..SEEDS.len(),
        proptest::collection::vec((any::<u16>(), 0u8..5, 0..VALUES.len(), any::<u8>()), 0..6),
    )
        .prop_map(|(seed, edits)| {
            let mut lines: Vec<String> = SEEDS[seed].lines().map(String::from).collect();
            for (at, kind, v, byte) in edits {
                if lines.is_empty() {
                    lines.push(String::new());
                }
                let i = at as usize % lines.len();
                match kind {
                    0 => {
                        lines.remove(i);
                    }
                    1 => {
                        let l = lines[i].clone();
                        lines.insert(i, l);
                    }
                    2 => {
                        // Keep the key, replace the value.
                        if let Some((k, _)) = lines[i].split_once('=') {
                            lines[i] = format!("{k}= {}", VALUES[v]);
                        }
                    }
                    3 => {
                        let k = KEYS[v % KEYS.len()].rsplit('.').next().unwrap();
                        lines.insert(i, format!("{k} = {}", VALUES[v]));
                    }
                    _ => {
                        let mut b = lines[i].clone().into_bytes();
                        if !b.is_empty() {
                            let j = byte as usize % b.len();
                            b[j] = byte;
                        }
                        lines[i] = String::from_utf8_lossy(&b).into_owned();
                    }
                }
            }
            lines.join("\n")
        })
}

fn overrides() -> impl Strategy<Value = Vec<String>> {
    proptest::collection::vec(
        (0..KEYS.len(), 0..VALUES.len()).prop_map(|(k, v)| format!("{}={}", KEYS[k], VALUES[v])),
        0..3,
    )
}

fn run(name: &str, check: impl Fn(&Path, &str, &[String])) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(format!("{name}.toml"));
    let mut runner = TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&(mutated(), overrides()), |(text, over)| {
            std::fs::write(&file, &text).unwrap();
            check(&file, &text, &over);
            Ok(())
        })
        .unwrap();
}

#[test]
fn the_scenario_parser_never_panics() {
    run("scenario", |_, text, over| {
        if let Ok(source) = Source::parse("fuzz.toml", text) {
            if let Ok(mut settings) = Scenario::settings(&source, &["search", "sweep"]) {
                for o in over {
                    if let Ok(s) = pamsnake::scenario::Setting::parse_override(o) {
                        settings.push(s);
                    }
                }
                if let Ok(l) = Scenario::build(&settings) {
                    assert!(l.scenario.model.robot.links <= pamsnake::limits::MAX_LINKS);
                }
            }
        }
    });
}

#[test]
fn the_study_parser_never_panics() {
    run("study", |file, _, over| {
        if let Ok(s) = Study::load(Some(file), over) {
            assert!(s.scenario.model.robot.links <= pamsnake::limits::MAX_LINKS);
        }
    });
}

#[test]
fn the_sweep_parser_never_panics() {
    run("sweep", |file, _, over| {
        if let Ok(s) = SweepSpec::load(file, over) {
            // Counting and sampling the first and last designs must work.
            let n = s.count();
            if n > 0 {
                let _ = s.design(0);
                let _ = s.design(n - 1);
            }
        }
    });
}
