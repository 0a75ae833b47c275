//! The README's command lines are accepted as written: every `pamsnake …`
//! it shows (in code blocks and in backticks, the command table's synopses
//! included) parses with clap, placeholders filled in, and every file it
//! names exists; what it says about which command takes which option holds.

use std::process::Command;

fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap()
}

/// The `pamsnake …` command lines: shell lines of code blocks (with their
/// `\` continuations, `cargo run --release --` read as `pamsnake`) and
/// inline code spans.
fn command_lines(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut prose = String::new();
    let mut in_code = false;
    let mut pending = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if !in_code {
            prose.push_str(line);
            prose.push('\n');
            continue;
        }
        let l = line.trim();
        let l = l
            .strip_prefix("cargo run --release -- ")
            .map_or(l.to_string(), |r| format!("pamsnake {r}"));
        if pending.is_empty() && !l.starts_with("pamsnake ") {
            continue;
        }
        pending.push_str(l.trim_end_matches('\\'));
        pending.push(' ');
        if !l.ends_with('\\') {
            out.push(words(&std::mem::take(&mut pending)));
        }
    }
    // Inline spans: odd pieces between backticks (spans may wrap lines).
    let flat = prose.replace('\n', " ");
    for (i, span) in flat.split('`').enumerate() {
        if i % 2 == 1 && span.starts_with("pamsnake ") {
            out.push(words(span));
        }
    }
    out
}

fn words(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// A synopsis as arguments: optional brackets and repeats dropped, the first
/// of alternatives taken, placeholders given values, shell variables set.
fn arguments(line: &str, dir: &str) -> Vec<String> {
    let line = line
        .replace("\\|", "|")
        .replace(['[', ']'], "")
        .replace('…', "")
        .replace("${SLURM_ARRAY_TASK_ID}", "3");
    line.split_whitespace()
        .skip(1)
        .map(|t| {
            let t = t.split('|').next().unwrap();
            match t {
                "K=V" => "sim.duration_s=1".to_string(),
                "SCENARIO" | "STUDY" | "FILE" => "sweeps/module-h1-w.toml".to_string(),
                "DIR" => dir.to_string(),
                "F.csv" => format!("{dir}/t.csv"),
                "F.png" => format!("{dir}/f.png"),
                "F.gif" => format!("{dir}/a.gif"),
                "N" | "T" | "S" | "K" | "R" | "X" => "2".to_string(),
                "F" => "0.1".to_string(),
                "M," => "mean_vt".to_string(),
                "I/N" => "0/2".to_string(),
                t => t.to_string(),
            }
        })
        .collect()
}

fn help(args: &[String]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .arg("--help")
        .output()
        .unwrap()
}

#[test]
fn every_readme_command_line_is_accepted() {
    let lines = command_lines(&readme());
    assert!(
        lines.len() >= 15,
        "only {} command lines found: {lines:?}",
        lines.len()
    );
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path().to_str().unwrap();
    let mut bad = Vec::new();
    for line in &lines {
        let args = arguments(line, dir);
        for a in args.iter().filter(|a| a.ends_with(".toml")) {
            if !std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join(a)
                .exists()
            {
                bad.push(format!("{line}: no file {a}"));
            }
        }
        let o = help(&args);
        if !o.status.success() {
            bad.push(format!(
                "{line}: {}",
                String::from_utf8_lossy(&o.stderr).trim()
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "README lines not accepted:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_parser_of_readme_lines_can_fail() {
    // A flag no command has is refused, so the test above means something.
    let o = help(&arguments("pamsnake bench --backend cpu", "/tmp"));
    assert!(!o.status.success());
    let lines = command_lines(
        "x `pamsnake check\n--designs 4` y\n```sh\npamsnake sweep a.toml \\\n  --shard 0/2\n```\n",
    );
    assert_eq!(
        lines,
        [
            "pamsnake sweep a.toml --shard 0/2",
            "pamsnake check --designs 4"
        ]
    );
}

#[test]
fn which_command_takes_which_option_is_as_the_readme_says() {
    let text = readme();
    let takes = |cmd: &str, flag: &str| {
        let o = help(&[cmd.to_string()]);
        String::from_utf8_lossy(&o.stdout).contains(&format!("{flag} "))
    };
    assert!(text.contains("`optimize`, `sweep` and `check` take `--backend auto|gpu|cpu`,\n`--precision f32|f64` and `--threads N`"));
    for cmd in ["optimize", "sweep", "check"] {
        for flag in ["--backend", "--precision", "--threads"] {
            assert!(takes(cmd, flag), "{cmd} lacks {flag}");
        }
    }
    assert!(text.contains("`simulate` takes `--backend` (default\n`cpu`) and `--precision`"));
    assert!(takes("simulate", "--backend") && takes("simulate", "--precision"));
    assert!(!takes("simulate", "--threads"));
    assert!(text.contains("`bench` measures every backend it finds"));
    assert!(!takes("bench", "--backend"));
}
