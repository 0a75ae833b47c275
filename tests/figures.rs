//! Figures say what they show: heatmap titles match the grid (no "over the
//! other variables" where there are none), the simulate figure draws every
//! joint and an equal-axes path, and each PNG has an SVG beside it.

use std::process::Command;

use pamsnake::sweep::heatmap::title;
use pamsnake::sweep::spec::SweepSpec;

fn spec(dir: &std::path::Path, sampler: &str, vars: &str) -> SweepSpec {
    let f = dir.join("s.toml");
    std::fs::write(
        &f,
        format!("[sweep]\n{sampler}\nequality = false\n[sweep.variables]\n{vars}\n[[sweep.heatmap]]\nx = \"h1_mm\"\ny = \"w_mm\"\n"),
    )
    .unwrap();
    SweepSpec::load(&f, &[]).unwrap()
}

#[test]
fn heatmap_titles_name_a_reduction_only_where_there_is_one() {
    let d = tempfile::tempdir().unwrap();
    let two = "h1_mm = [75.0, 150.0]\nw_mm = [15.0, 30.0]";
    let s = spec(d.path(), "points = 3", two);
    assert_eq!(title(&s, &s.heatmaps[0]), "mean_vt over h1_mm × w_mm");
    let s = spec(
        d.path(),
        "points = 3",
        &format!("{two}\nk_n_per_mm = [100.0, 200.0]"),
    );
    assert_eq!(title(&s, &s.heatmaps[0]), "mean_vt, max over k_n_per_mm");
    let s = spec(d.path(), "sampler = \"lhs\"\ncount = 10", two);
    assert_eq!(title(&s, &s.heatmaps[0]), "mean_vt, max within each bin");
}

#[test]
fn the_simulate_figure_draws_every_joint_and_an_svg() {
    let d = tempfile::tempdir().unwrap();
    let png = d.path().join("f.png");
    let o = Command::new(env!("CARGO_BIN_EXE_pamsnake"))
        .args([
            "simulate",
            "--set",
            "robot.links=4",
            "--set",
            "sim.duration_s=1.5",
        ])
        .args(["--set", "sim.settle_s=0.5", "--plot", png.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(png.exists());
    let svg = std::fs::read_to_string(d.path().join("f.svg")).unwrap();
    for j in 1..=3 {
        assert!(
            svg.contains(&format!("Joint {j} angle")),
            "joint {j} missing"
        );
    }
    assert!(!svg.contains("Joint 4 angle"), "4 links have 3 joints");
    assert!(svg.contains("equal axes"));
}
