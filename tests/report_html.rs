//! report.html in a real browser: headless Chromium (Debian's `chromium`)
//! opens the page of a `simulate --out`, a Saltelli `sweep` and an
//! `optimize` run folder; no console message, every image loaded, a
//! screenshot taken. The page is self-contained (no network address, every
//! image a data URI). Without Chromium the test says so and passes, unless
//! PAMSNAKE_REQUIRE_CHROMIUM is set (CI sets it): then it fails.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pamsnake"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn chromium() -> Option<PathBuf> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

/// What the browser saw: the `data-images` mark ("loaded/all"), the
/// console lines, and whether the screenshot was written.
struct Seen {
    images: String,
    console: Vec<String>,
    screenshot: bool,
}

fn open(browser: &Path, page: &Path, work: &Path) -> Seen {
    let flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=5000",
    ];
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let profile = tempfile::tempdir_in(work).unwrap();
    let o = Command::new(browser)
        .args(flags)
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(["--dump-dom", &url])
        .output()
        .unwrap();
    assert!(o.status.success(), "chromium: {}", text(&o.stderr));
    let dom = text(&o.stdout);
    let images = dom
        .split("data-images=\"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .unwrap_or("")
        .to_string();
    let console = text(&o.stderr)
        .lines()
        .filter(|l| l.contains(":CONSOLE"))
        .map(String::from)
        .collect();
    let shot = work.join(format!(
        "{}.png",
        page.parent()
            .unwrap()
            .file_name()
            .unwrap()
            .to_string_lossy()
    ));
    let profile = tempfile::tempdir_in(work).unwrap();
    let o = Command::new(browser)
        .args(&flags[..8])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args([
            "--window-size=1200,1600",
            &format!("--screenshot={}", shot.display()),
            &url,
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "chromium: {}", text(&o.stderr));
    Seen {
        images,
        console,
        screenshot: std::fs::metadata(&shot).is_ok_and(|m| m.len() > 10_000),
    }
}

fn loaded(seen: &Seen, at_least: usize) {
    let (ok, all) = seen.images.split_once('/').unwrap_or_else(|| {
        panic!(
            "the page did not mark its images: {:?} (did its script run?)",
            seen.images
        )
    });
    assert_eq!(ok, all, "images: {}", seen.images);
    assert!(all.parse::<usize>().unwrap() >= at_least, "{}", seen.images);
    assert!(seen.console.is_empty(), "console: {:?}", seen.console);
    assert!(seen.screenshot, "no screenshot");
}

fn self_contained(page: &Path) {
    let html = std::fs::read_to_string(page).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    for bad in ["http://", "https://", "src=\"file", "src=\"/"] {
        assert!(!html.contains(bad), "{} contains {bad}", page.display());
    }
    assert_eq!(
        html.matches("<img ").count(),
        html.matches("src=\"data:image/").count(),
        "every image embedded"
    );
}

#[test]
fn run_reports_render_in_headless_chromium() {
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    // Three kinds of run folder.
    let sim = w.join("sim");
    let o = bin()
        .args([
            "simulate",
            "--set",
            "robot.links=3",
            "--set",
            "sim.duration_s=1",
        ])
        .args(["--set", "sim.settle_s=0.5", "--out", sim.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let sa = w.join("sa.toml");
    std::fs::write(
        &sa,
        "[robot]\nlinks = 2\n[sim]\nduration_s = 0.3\nsettle_s = 0.1\n\
         [sweep]\nsampler = \"saltelli\"\ncount = 16\n\
         [sweep.variables]\nmu_b = [0.05, 0.5]\nfrequency_hz = [0.5, 2.0]\n\
         [[sweep.heatmap]]\nx = \"mu_b\"\ny = \"frequency_hz\"\nbins = 4\n",
    )
    .unwrap();
    let sweep = w.join("sweep");
    let o = bin()
        .args([
            "sweep",
            sa.to_str().unwrap(),
            "--out",
            sweep.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let opt = w.join("opt");
    let o = bin()
        .args([
            "optimize",
            "--set",
            "sim.duration_s=0.5",
            "--set",
            "sim.settle_s=0.1",
        ])
        .args([
            "--set",
            "search.generations=2",
            "--set",
            "search.polish=false",
        ])
        .args(["--out", opt.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o.stderr));
    let pages = [
        (sim.join("report.html"), 2, "Metrics (status ok)"),
        (sweep.join("report.html"), 4, "Sensitivity"),
        (opt.join("report.html"), 2, "The best design"),
    ];
    for (page, _, heading) in &pages {
        self_contained(page);
        let html = std::fs::read_to_string(page).unwrap();
        assert!(html.contains(heading), "{}: no {heading}", page.display());
    }
    let Some(browser) = chromium() else {
        assert!(
            std::env::var_os("PAMSNAKE_REQUIRE_CHROMIUM").is_none(),
            "PAMSNAKE_REQUIRE_CHROMIUM is set and no chromium was found"
        );
        eprintln!("no chromium: the reports were checked as files only");
        return;
    };
    // The check itself can fail: a page with a broken image.
    let bad = w.join("bad");
    std::fs::create_dir(&bad).unwrap();
    let html = std::fs::read_to_string(&pages[0].0).unwrap();
    let broken = html.replacen("src=\"data:image/", "src=\"missing-", 1);
    std::fs::write(bad.join("report.html"), broken).unwrap();
    let seen = open(&browser, &bad.join("report.html"), w);
    let (ok, all) = seen.images.split_once('/').unwrap();
    assert!(ok != all, "a broken image went unnoticed: {}", seen.images);
    for (page, images, _) in &pages {
        let seen = open(&browser, page, w);
        loaded(&seen, *images);
    }
}
