//! `simulate --animate`: an animated GIF with the frames its timing says,
//! a picture that moves, and clear refusals of what it cannot draw.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Every frame of a GIF as RGBA, with its delay in hundredths of a second.
fn frames(path: &std::path::Path) -> (u16, u16, Vec<(u16, Vec<u8>)>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width(), d.height());
    let mut out = Vec::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height), (w, h), "whole frames");
        out.push((f.delay, f.buffer.to_vec()));
    }
    (w, h, out)
}

#[test]
fn the_animation_has_its_timings_frames_and_moves() {
    let dir = tempfile::tempdir().unwrap();
    for (args, pneumatic) in [
        (vec!["--set", "robot.links=4"], false),
        (
            vec!["--set", "robot.links=3", "--set", "actuator.kind=pneumatic"],
            true,
        ),
    ] {
        let gif = dir.path().join(format!("a{pneumatic}.gif"));
        // 1 s at ×2 real time and 10 fps: a frame every 0.2 s of simulation, 0 … 1 s.
        let o = bin()
            .arg("simulate")
            .args(&args)
            .args(["--set", "sim.duration_s=1", "--set", "sim.settle_s=0.5"])
            .args([
                "--animate",
                gif.to_str().unwrap(),
                "--fps",
                "10",
                "--speedup",
                "2",
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains("6 frames at 10 fps, ×2.000 real time"),
            "{}",
            text(&o.stderr)
        );
        let (w, h, f) = frames(&gif);
        assert_eq!(w, 640);
        assert!((160..=560).contains(&h), "height {h}");
        assert_eq!(f.len(), 6);
        assert!(f.iter().all(|(delay, _)| *delay == 10));
        // The robot moves: the first and last frames differ in many pixels.
        let differ = f[0]
            .1
            .chunks(4)
            .zip(f[5].1.chunks(4))
            .filter(|(a, b)| a != b)
            .count();
        assert!(differ > 500, "{differ} pixels changed");
    }
}

#[test]
fn what_the_animation_cannot_draw_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let refused = |args: &[&str], want: &str| {
        let o = bin().arg("simulate").args(args).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains(want),
            "{args:?}: {}",
            text(&o.stderr)
        );
    };
    let png = dir.path().join("a.png");
    refused(&["--animate", png.to_str().unwrap()], "name a .gif file");
    let gif = dir.path().join("a.gif");
    let g = gif.to_str().unwrap();
    refused(
        &["--animate", g, "--set", "sim.integrator=\"rk4\""],
        "--animate draws the stiff integrator's samples",
    );
    refused(
        &["--animate", g, "--lanes", "4"],
        "come from the scalar f64 reference",
    );
    refused(&["--animate", g, "--fps", "0"], "--fps");
    refused(&["--fps", "10"], "--fps and --speedup time the animation");
    refused(
        &["--animate", g, "--speedup", "-1"],
        "--speedup must be a finite number of seconds > 0",
    );
    // A file the run reads is never its output (a scenario named *.gif).
    std::fs::write(&gif, "[robot]\nlinks = 2\n").unwrap();
    let o = bin()
        .args(["simulate", g, "--animate", g])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("is an input of this run"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(&gif).unwrap(),
        "[robot]\nlinks = 2\n"
    );
}
