//! `report.html`: one self-contained page per run folder (no network: the
//! figures are embedded as data URIs, the styles inline). What was run (the
//! command, the study, the version, the machine), the run's tables (table.md,
//! summary.txt, the sensitivity ranking, the metrics), the animation of its
//! best design and every figure in the folder. A small inline script marks
//! the page with how many images loaded, which the browser test reads.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use base64::Engine as _;

/// A section of the page: a heading and its HTML.
pub struct Section {
    pub heading: String,
    pub html: String,
}

/// Text escaped for HTML.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A `<pre>` block of text.
pub fn pre(text: &str) -> String {
    format!("<pre>{}</pre>", escape(text))
}

/// A Markdown pipe table (as table.md writes it) as an HTML table; `**b**`
/// becomes bold. Other lines become paragraphs.
pub fn markdown_table(md: &str) -> String {
    let mut out = String::new();
    let mut in_table = false;
    let mut header = true;
    let cell = |c: &str| {
        let c = escape(c.trim());
        match c.strip_prefix("**").and_then(|c| c.strip_suffix("**")) {
            Some(b) => format!("<b>{b}</b>"),
            None => c,
        }
    };
    for line in md.lines() {
        let l = line.trim();
        if l.starts_with('|') {
            if !in_table {
                out.push_str("<table>");
                in_table = true;
                header = true;
            }
            let cells: Vec<&str> = l.trim_matches('|').split('|').collect();
            if cells
                .iter()
                .all(|c| c.trim().chars().all(|ch| ch == '-' || ch == ':'))
            {
                continue;
            }
            let tag = if header { "th" } else { "td" };
            out.push_str("<tr>");
            for c in cells {
                let _ = write!(out, "<{tag}>{}</{tag}>", cell(c));
            }
            out.push_str("</tr>");
            header = false;
        } else {
            if in_table {
                out.push_str("</table>");
                in_table = false;
            }
            if !l.is_empty() {
                let _ = write!(out, "<p>{}</p>", escape(l));
            }
        }
    }
    if in_table {
        out.push_str("</table>");
    }
    out
}

/// A table from a header and rows of cells (already text).
pub fn table(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut out = String::from("<table><tr>");
    for h in head {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr>");
    for r in rows {
        out.push_str("<tr>");
        for c in r {
            let _ = write!(out, "<td>{}</td>", escape(c));
        }
        out.push_str("</tr>");
    }
    out.push_str("</table>");
    out
}

/// This machine in a few words: the CPU model and its cores.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cpu}, {cores} cores, {}", std::env::consts::OS)
}

/// The current time as UTC `YYYY-MM-DD HH:MM:SS`.
fn now_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rest) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil from days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rest / 3600,
        rest / 60 % 60,
        rest % 60
    )
}

/// The command line that is running, words quoted for a shell where needed.
fn command_line() -> String {
    std::env::args()
        .enumerate()
        .map(|(i, a)| {
            if i == 0 {
                "pamsnake".to_string()
            } else {
                crate::console::shell_quote(&a)
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}\
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ddd;padding-bottom:.2em;margin-top:1.6em}\
table{border-collapse:collapse;margin:.6em 0;font-size:.92em}th,td{border:1px solid #ccc;padding:.25em .6em;text-align:right}\
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}pre{background:#f7f7f7;padding:.8em;overflow-x:auto;font-size:.85em}\
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #eee}figcaption{font-size:.85em;color:#555}\
dl{display:grid;grid-template-columns:max-content auto;gap:.2em 1em}dt{font-weight:bold}dd{margin:0;font-family:monospace}\
#images.broken{color:#b00;font-weight:bold}";

/// Loads every image, then writes how many loaded into the page (the
/// browser test reads `data-images`); a broken one is named in red.
const SCRIPT: &str = "window.addEventListener('load',function(){var im=document.images,ok=0,bad=[];\
for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0){ok++}else{bad.push(im[i].alt)}}\
var s=document.getElementById('images');s.textContent=ok+' of '+im.length+' images loaded'+(bad.length?': broken '+bad.join(', '):'');\
if(bad.length){s.className='broken'}document.body.setAttribute('data-images',ok+'/'+im.length)});";

/// The figures of `dir`: its GIFs (animations) first, then its PNGs, by name.
fn figures(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|r| {
            r.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| {
                    p.is_file()
                        && matches!(p.extension().and_then(|e| e.to_str()), Some("png" | "gif"))
                })
                .collect()
        })
        .unwrap_or_default();
    out.sort_by_key(|p| {
        (
            p.extension().is_some_and(|e| e == "png"),
            p.file_name().map(|n| n.to_os_string()),
        )
    });
    out
}

/// Writes `dir/report.html`: the title, what was run, `sections`, the
/// study files found in the folder, and every figure; returns its path.
pub fn write(dir: &Path, title: &str, sections: &[Section]) -> Result<PathBuf, String> {
    let mut body = String::new();
    let _ = write!(
        body,
        "<h1>{}</h1><dl><dt>command</dt><dd>{}</dd><dt>folder</dt><dd>{}</dd><dt>pamsnake</dt><dd>{}</dd><dt>machine</dt><dd>{}</dd><dt>written</dt><dd>{}</dd></dl><p id=\"images\"></p>",
        escape(title),
        escape(&command_line()),
        escape(&dir.display().to_string()),
        env!("CARGO_PKG_VERSION"),
        escape(&machine()),
        now_utc()
    );
    for s in sections {
        let _ = write!(body, "<h2>{}</h2>{}", escape(&s.heading), s.html);
    }
    let figs = figures(dir);
    if !figs.is_empty() {
        body.push_str("<h2>Figures</h2>");
    }
    for f in &figs {
        let bytes = std::fs::read(f).map_err(|e| format!("cannot read {}: {e}", f.display()))?;
        let mime = if f.extension().is_some_and(|e| e == "gif") {
            "image/gif"
        } else {
            "image/png"
        };
        let name = f
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned());
        let _ = write!(
            body,
            "<figure><img alt=\"{n}\" src=\"data:{mime};base64,{}\"><figcaption>{n}</figcaption></figure>",
            base64::engine::general_purpose::STANDARD.encode(&bytes),
            n = escape(&name)
        );
    }
    let mut files = String::new();
    for name in ["source.toml", "study.toml", "overrides.txt", "fitted.toml"] {
        if let Ok(text) = crate::limits::read_capped(&dir.join(name)) {
            if !text.trim().is_empty() {
                let _ = write!(
                    files,
                    "<details><summary>{name}</summary>{}</details>",
                    pre(&text)
                );
            }
        }
    }
    if !files.is_empty() {
        let _ = write!(body, "<h2>Study files</h2>{files}");
    }
    let page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width,initial-scale=1\"><title>{}</title><style>{STYLE}</style><script>{SCRIPT}</script></head><body>{body}</body></html>\n",
        escape(title)
    );
    crate::store::write_atomic(dir, "report.html", page.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", dir.join("report.html").display()))?;
    Ok(dir.join("report.html"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_tables_become_html_tables() {
        let t = markdown_table("| a | b |\n|---|---|\n| x<y | **1** |\n\nnote\n");
        assert_eq!(
            t,
            "<table><tr><th>a</th><th>b</th></tr><tr><td>x&lt;y</td><td><b>1</b></td></tr></table><p>note</p>"
        );
    }

    #[test]
    fn the_date_is_civil() {
        let d = now_utc();
        assert_eq!(d.len(), 23, "{d}");
        assert!(d.starts_with("20"), "{d}");
    }
}
