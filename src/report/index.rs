//! `index.html`, the report page of a study output folder (ARCHITECTURE.md,
//! *output contract*): built only from what is on disk under `out/`, so the
//! same function serves `demo`, `run` and a snapshot of either.
//!
//! The page is self-contained: inline CSS, no script, no font or image from
//! the network; figures are `<img>` elements with relative paths to files in
//! `figures/` (SVG when present, else PNG) and every other link is a relative
//! path to a file that exists when the page is written. Sections:
//!
//! 1. *Study* — from `run.json`: study name, command, version, seed, threads,
//!    parameters, per-stage timings; subject and group counts from
//!    `tables/subjects.csv`.
//! 2. *Subjects* — `tables/subjects.csv` as a table (status and reason of
//!    each subject), then warnings: subjects not `ok`, `run.json`'s
//!    `warnings` (when a run records them) and `tables/shape_exclusions.csv`.
//! 3. *Figures by stage* — every `figures/*.svg|png`, grouped by the stage
//!    that writes it (average, CSA, shape), with a caption (an SVG larger
//!    than [`MAX_INLINE_SVG_BYTES`] is shown as its PNG); the feature
//!    matching summary and table (`tables/feature_matching_summary.csv`,
//!    `tables/feature_matching.csv`) beside its histogram. A figure this
//!    module does not know is still shown, under *Other figures*.
//! 4. *Cross-sections* — the average's sections beside the frequency atlas
//!    (`figures/average_atlas`), the average and template contact sheets.
//! 5. *Files* — links to `run.json`, every table (CSV and Parquet), every
//!    file under `meshes/` and `stacks/`, with sizes.

use crate::io::{FileError, FileResult, Problem, atomic};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Stage a figure belongs to, its file stem and caption, in page order.
const KNOWN_FIGURES: &[(&str, &str, &str)] = &[
    (
        "average",
        "overlap",
        "Overlap of the warped subjects along the airway (y, mm, normalised frame) for each stiffness λ of the overlap study, and for rigid (per-slice rotation + translation) and no (alignment only) registration: Jaccard = pixels covered by all / by any subject, Dice = pooled pairwise Dice (paper Fig. 16).",
    ),
    (
        "average",
        "features_matched",
        "Histogram of the number of anatomical features (of 8) per subject that the registered template matches in the subject's own passages (paper Table 1, Fig. 17); the tables below give them per region, side and feature.",
    ),
    (
        "csa",
        "csa_passages",
        "Cross-sectional area (mm², true size) per passage and side along the airway (y, mm, normalised frame): population median and p10–p90 band, and the average geometry (paper Figs. 18–19).",
    ),
    (
        "csa",
        "csa_total",
        "Total cross-sectional area (mm², true size) along the airway: population band (p10–p90), median and the average geometry.",
    ),
    (
        "csa",
        "csa_asymmetry",
        "Left–right asymmetry (right − left) / (right + left) of the total cross-sectional area along the airway (dimensionless; positive = right side larger): individual subjects, population band and the average.",
    ),
    (
        "csa",
        "hydraulic_diameter_total",
        "Hydraulic diameter 4·A/P (mm, true size) of the whole cross-section along the airway: population band and the average.",
    ),
    (
        "csa",
        "hydraulic_diameter_passages",
        "Hydraulic diameter (mm, true size) per passage and side along the airway: population band and the average.",
    ),
    (
        "shape",
        "pca_scatter",
        "Principal component scores of the Procrustes shape coordinates (registered control points), PC1 against PC2, by group, with 95 % ellipses.",
    ),
    (
        "shape",
        "scree",
        "Scree plot: share of the Procrustes shape variance per principal component and cumulative.",
    ),
    (
        "shape",
        "mean_shape_pc1",
        "Mean shape with the displacement of each point from −2 SD to +2 SD along PC1 (±2 SD shapes; the stacks of ±2 SD along PC1–PC3 are under Files).",
    ),
    (
        "shape",
        "tps_grid",
        "Thin-plate-spline deformation grid between two mean shapes (named in the figure's title, e.g. group A mean → group B mean), first two principal axes of the 3-D configurations, Procrustes units.",
    ),
    (
        "shape",
        "model_quality",
        "Statistical shape model quality against the number of modes: compactness, generalisation and specificity.",
    ),
    (
        "sections",
        "average_atlas",
        "Every 5th cross-section of the average geometry (median mask) beside the frequency atlas at the same position: the fraction of warped subjects covering each pixel.",
    ),
    (
        "sections",
        "average_sheet",
        "Contact sheet of the average geometry, coloured by class (right, left, nasopharynx).",
    ),
    (
        "sections",
        "template_sheet",
        "Contact sheet of the template (symmetric medoid subject) every registration starts from.",
    ),
];

/// An SVG figure larger than this is shown as its PNG (both stay linked).
pub const MAX_INLINE_SVG_BYTES: u64 = 2 << 20;

/// Stages in page order: key and heading.
const STAGES: &[(&str, &str)] = &[
    ("average", "Average: overlap and feature matching"),
    ("csa", "Cross-sectional area and hydraulic diameter"),
    ("shape", "Shape statistics"),
];

/// Options of [`write_index_with`].
#[derive(Debug, Clone, Default)]
pub struct IndexOptions {
    /// Page title; default `rhinomorph report: <study>`.
    pub title: Option<String>,
    /// A note printed under the title (e.g. that the page is a snapshot).
    pub note: Option<String>,
}

/// Writes `out/index.html` from the contents of `out` with default options;
/// returns its path.
pub fn write_index(out: &Path) -> FileResult<PathBuf> {
    write_index_with(out, &IndexOptions::default())
}

/// Writes `out/index.html` from the contents of `out` (atomically); returns its path.
pub fn write_index_with(out: &Path, options: &IndexOptions) -> FileResult<PathBuf> {
    let html = render(out, options)?;
    let path = out.join("index.html");
    atomic::write_bytes(&path, html.as_bytes())?;
    Ok(path)
}

/// A CSV table read for display.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CsvTable {
    /// Header row.
    pub header: Vec<String>,
    /// Data rows.
    pub rows: Vec<Vec<String>>,
}

impl CsvTable {
    /// Index of a column by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

/// Parses CSV text (RFC 4180: `"` quoting with `""` escapes, `\n` or
/// `\r\n` line ends); the first record is the header.
pub fn parse_csv(text: &str) -> CsvTable {
    let mut records: Vec<Vec<String>> = Vec::new();
    let mut rec = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = text.chars().peekable();
    let mut any = false;
    while let Some(c) = chars.next() {
        any = true;
        if quoted {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    field.push('"');
                    chars.next();
                } else {
                    quoted = false;
                }
            } else {
                field.push(c);
            }
            continue;
        }
        match c {
            '"' => quoted = true,
            ',' => rec.push(std::mem::take(&mut field)),
            '\r' => {}
            '\n' => {
                rec.push(std::mem::take(&mut field));
                records.push(std::mem::take(&mut rec));
                any = false;
            }
            _ => field.push(c),
        }
    }
    if any {
        rec.push(field);
        records.push(rec);
    }
    let mut it = records.into_iter();
    CsvTable {
        header: it.next().unwrap_or_default(),
        rows: it.collect(),
    }
}

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            _ => o.push(c),
        }
    }
    o
}

/// A relative path as a URL path: `/` separators, each segment percent-encoded
/// where needed.
fn href(rel: &Path) -> String {
    let mut s = String::new();
    for (i, part) in rel.components().enumerate() {
        if i > 0 {
            s.push('/');
        }
        for b in part.as_os_str().to_string_lossy().bytes() {
            if b.is_ascii_alphanumeric() || b"-_.~".contains(&b) {
                s.push(b as char);
            } else {
                let _ = write!(s, "%{b:02X}");
            }
        }
    }
    escape(&s)
}

fn read_text(path: &Path) -> FileResult<Option<String>> {
    match std::fs::read_to_string(path) {
        Ok(t) => Ok(Some(t)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(FileError::new(path, e)),
    }
}

fn read_csv(path: &Path) -> FileResult<Option<CsvTable>> {
    Ok(read_text(path)?.map(|t| parse_csv(&t)))
}

/// Files under `dir` (recursively), relative to `base`, sorted; hidden files
/// and temporaries (`.name.tmp`) left out.
fn files_under(base: &Path, dir: &Path) -> FileResult<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        let rd = match std::fs::read_dir(&d) {
            Ok(r) => r,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
            Err(e) => return Err(FileError::new(&d, e)),
        };
        for entry in rd {
            let entry = entry.map_err(|e| FileError::new(&d, e))?;
            let p = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') || name.ends_with(".tmp") {
                continue;
            }
            let ft = entry.file_type().map_err(|e| FileError::new(&p, e))?;
            if ft.is_dir() {
                todo.push(p);
            } else if ft.is_file() {
                out.push(p.strip_prefix(base).unwrap_or(&p).to_path_buf());
            }
        }
    }
    out.sort();
    Ok(out)
}

fn human_size(bytes: u64) -> String {
    if bytes >= 1 << 20 {
        format!("{:.1} MB", bytes as f64 / (1u64 << 20) as f64)
    } else if bytes >= 1 << 10 {
        format!("{:.0} kB", bytes as f64 / 1024.0)
    } else {
        format!("{bytes} B")
    }
}

const CSS: &str = "
body{font-family:'DejaVu Sans',Verdana,Arial,sans-serif;margin:0 auto;max-width:1280px;padding:0 24px 48px;color:#222;line-height:1.45}
h1{margin:24px 0 4px;font-size:28px}h2{border-bottom:2px solid #0072b2;padding-bottom:4px;margin-top:40px}
h3{margin-top:28px}.note{color:#555}
nav a{margin-right:14px}
table{border-collapse:collapse;margin:8px 0 16px;font-size:13px}
th,td{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#eef4fa}td.num{text-align:right;font-variant-numeric:tabular-nums}
tr.failed td,tr.excluded td{background:#fde8e0}
.scroll{max-height:420px;overflow:auto;display:inline-block;border:1px solid #ddd}
figure{margin:16px 0 28px}figure img{max-width:100%;height:auto;border:1px solid #e3e3e3}
figcaption{font-size:14px;color:#333;max-width:1000px}
figcaption .links{color:#666;font-size:12px}
pre{background:#f6f6f6;padding:8px;overflow:auto;max-height:480px;font-size:12px}
.warn{color:#a33}
";

struct Page {
    out: PathBuf,
    html: String,
}

impl Page {
    fn exists(&self, rel: &str) -> bool {
        self.out.join(rel).is_file()
    }

    fn link(&self, rel: &Path, text: &str) -> String {
        format!("<a href=\"{}\">{}</a>", href(rel), escape(text))
    }

    fn table_html(&mut self, t: &CsvTable, status_col: Option<usize>, scroll: bool) {
        let h = &mut self.html;
        if scroll {
            h.push_str("<div class=\"scroll\">");
        }
        h.push_str("<table><thead><tr>");
        for c in &t.header {
            let _ = write!(h, "<th>{}</th>", escape(c));
        }
        h.push_str("</tr></thead><tbody>\n");
        for r in &t.rows {
            let class = status_col
                .and_then(|i| r.get(i))
                .filter(|s| s.as_str() != "ok")
                .map(|s| format!(" class=\"{}\"", escape(s)))
                .unwrap_or_default();
            let _ = write!(h, "<tr{class}>");
            for c in r {
                let num = !c.is_empty() && c.parse::<f64>().is_ok();
                let shown = match c.parse::<f64>() {
                    Ok(v) if c.contains('.') && c.len() > 8 => format!("{v:.4}"),
                    _ => c.clone(),
                };
                if num {
                    let _ = write!(h, "<td class=\"num\">{}</td>", escape(&shown));
                } else {
                    let _ = write!(h, "<td>{}</td>", escape(&shown));
                }
            }
            h.push_str("</tr>\n");
        }
        h.push_str("</tbody></table>");
        if scroll {
            h.push_str("</div>");
        }
        h.push('\n');
    }

    /// A figure (SVG shown when present, else PNG) with its caption and links.
    fn figure(&mut self, stem: &str, caption: &str) {
        let svg = format!("figures/{stem}.svg");
        let png = format!("figures/{stem}.png");
        // SVG unless it is huge (contact sheets drawn pixel by pixel) and a PNG exists.
        let svg_bytes = std::fs::metadata(self.out.join(&svg)).map_or(0, |m| m.len());
        let shown =
            if self.exists(&svg) && (svg_bytes <= MAX_INLINE_SVG_BYTES || !self.exists(&png)) {
                &svg
            } else {
                &png
            };
        let mut links = Vec::new();
        for f in [&svg, &png] {
            if self.exists(f) {
                let ext = Path::new(f.as_str())
                    .extension()
                    .map(|e| e.to_string_lossy().to_uppercase())
                    .unwrap_or_default();
                links.push(self.link(Path::new(f.as_str()), &ext));
            }
        }
        let _ = writeln!(
            self.html,
            "<figure id=\"fig-{id}\"><img src=\"{src}\" alt=\"{alt}\" loading=\"lazy\">\
             <figcaption><b>{stem}</b>. {cap} <span class=\"links\">[{links}]</span></figcaption></figure>",
            id = escape(stem),
            src = href(Path::new(shown.as_str())),
            alt = escape(stem),
            stem = escape(stem),
            cap = escape(caption),
            links = links.join(" · "),
        );
    }
}

/// Figure stems present in `figures/` (an SVG or a PNG).
fn figure_stems(out: &Path) -> FileResult<Vec<String>> {
    let mut stems: Vec<String> = files_under(out, &out.join("figures"))?
        .iter()
        .filter(|p| p.components().count() == 2)
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("svg") | Some("png")
            )
        })
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    stems.sort();
    stems.dedup();
    Ok(stems)
}

fn render(out: &Path, options: &IndexOptions) -> FileResult<String> {
    if !out.is_dir() {
        return Err(FileError::new(
            out,
            Problem::Content("not a folder (expected a study output folder)".into()),
        ));
    }
    let run: Option<serde_json::Value> =
        match read_text(&out.join("run.json"))? {
            Some(t) => Some(serde_json::from_str(&t).map_err(|e| {
                FileError::new(out.join("run.json"), Problem::Content(e.to_string()))
            })?),
            None => None,
        };
    let null = serde_json::Value::Null;
    let run_v = run.as_ref().unwrap_or(&null);
    let study = run_v
        .get("study")
        .and_then(|v| v.as_str())
        .or_else(|| run_v.pointer("/params/study").and_then(|v| v.as_str()))
        .or_else(|| run_v.pointer("/params/name").and_then(|v| v.as_str()))
        .map(str::to_string)
        .unwrap_or_else(|| {
            out.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "study".into())
        });
    let title = options
        .title
        .clone()
        .unwrap_or_else(|| format!("rhinomorph report: {study}"));
    let subjects = read_csv(&out.join("tables/subjects.csv"))?;
    let stems = figure_stems(out)?;

    let mut page = Page {
        out: out.to_path_buf(),
        html: String::new(),
    };
    let _ = write!(
        page.html,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{t}</title><style>{CSS}</style></head><body>\n<h1>{t}</h1>\n",
        t = escape(&title)
    );
    if let Some(n) = &options.note {
        let _ = writeln!(page.html, "<p class=\"note\">{}</p>", escape(n));
    }
    page.html.push_str(
        "<nav><a href=\"#study\">Study</a><a href=\"#subjects\">Subjects</a>\
         <a href=\"#figures\">Figures</a><a href=\"#sections\">Cross-sections</a>\
         <a href=\"#files\">Files</a></nav>\n",
    );

    // 1. Study.
    page.html
        .push_str("<section id=\"study\"><h2>Study</h2>\n<table><tbody>\n");
    let mut facts: Vec<(String, String)> = vec![("study".into(), study.clone())];
    for key in ["command", "tool", "version", "seed", "threads"] {
        if let Some(v) = run_v.get(key).filter(|v| !v.is_null()) {
            facts.push((
                key.into(),
                v.as_str()
                    .map(str::to_string)
                    .unwrap_or_else(|| v.to_string()),
            ));
        }
    }
    if let Some(s) = &subjects {
        let status = s.column("status");
        let count = |what: &str| {
            status.map_or(0, |i| {
                s.rows
                    .iter()
                    .filter(|r| r.get(i).map(String::as_str) == Some(what))
                    .count()
            })
        };
        facts.push((
            "subjects".into(),
            format!(
                "{} ({} ok, {} failed, {} excluded)",
                s.rows.len(),
                count("ok"),
                count("failed"),
                count("excluded")
            ),
        ));
        if let Some(g) = s.column("group") {
            let mut groups: BTreeMap<&str, usize> = BTreeMap::new();
            for r in &s.rows {
                *groups
                    .entry(r.get(g).map_or("", String::as_str))
                    .or_default() += 1;
            }
            facts.push((
                "groups".into(),
                groups
                    .iter()
                    .map(|(k, n)| format!("{k}: {n}"))
                    .collect::<Vec<_>>()
                    .join(", "),
            ));
        }
        let fixed = [
            "subject",
            "status",
            "reason",
            "ams_choana_mm",
            "scale_factor",
        ];
        let covariates: Vec<&str> = s
            .header
            .iter()
            .map(String::as_str)
            .filter(|h| !fixed.contains(h))
            .collect();
        if !covariates.is_empty() {
            facts.push(("covariates".into(), covariates.join(", ")));
        }
    }
    if let Some(inputs) = run_v.get("inputs").and_then(|v| v.as_array()) {
        if !inputs.is_empty() {
            facts.push(("input files (hashed)".into(), inputs.len().to_string()));
        }
    }
    for (k, v) in &facts {
        let _ = writeln!(
            page.html,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(k),
            escape(v)
        );
    }
    page.html.push_str("</tbody></table>\n");
    if let Some(t) = run_v.get("timings").and_then(|v| v.as_array()) {
        let mut tt = CsvTable {
            header: vec!["stage".into(), "seconds".into()],
            rows: Vec::new(),
        };
        let mut total = 0.0;
        for e in t {
            let s = e
                .get("seconds")
                .and_then(|v| v.as_f64())
                .unwrap_or(f64::NAN);
            total += if s.is_finite() { s } else { 0.0 };
            tt.rows.push(vec![
                e.get("stage")
                    .and_then(|v| v.as_str())
                    .unwrap_or("?")
                    .to_string(),
                format!("{s:.1}"),
            ]);
        }
        page.html
            .push_str("<h3>Timings (wall time per stage)</h3>\n");
        page.table_html(&tt, None, false);
        let _ = writeln!(
            page.html,
            "<p class=\"note\">Sum of the rows: {total:.1} s (nested sub-stages are counted in their stage too).</p>"
        );
    }
    if let Some(p) = run_v.get("params").filter(|v| !v.is_null()) {
        let pretty = serde_json::to_string_pretty(p).unwrap_or_default();
        let _ = writeln!(
            page.html,
            "<h3>Parameters</h3><details><summary>every stage's parameters (from run.json)</summary><pre>{}</pre></details>",
            escape(&pretty)
        );
    }
    if run.is_some() {
        let l = page.link(Path::new("run.json"), "run.json");
        let _ = writeln!(
            page.html,
            "<p>Full record: {l} (versions, parameters, seed, input hashes, timings, per-subject status).</p>"
        );
    } else {
        page.html
            .push_str("<p class=\"warn\">No run.json in this folder.</p>\n");
    }
    page.html.push_str("</section>\n");

    // 2. Subjects and warnings.
    page.html
        .push_str("<section id=\"subjects\"><h2>Subjects</h2>\n");
    let mut warnings: Vec<String> = Vec::new();
    match &subjects {
        Some(s) => {
            let status = s.column("status");
            let reason = s.column("reason");
            for r in &s.rows {
                let st = status.and_then(|i| r.get(i)).map_or("", String::as_str);
                if st != "ok" {
                    let why = reason.and_then(|i| r.get(i)).map_or("", String::as_str);
                    warnings.push(format!(
                        "{} {st}: {}",
                        r.first().map_or("", String::as_str),
                        if why.is_empty() {
                            "no reason given"
                        } else {
                            why
                        }
                    ));
                }
            }
            page.table_html(s, status, s.rows.len() > 30);
        }
        None => page
            .html
            .push_str("<p class=\"warn\">No tables/subjects.csv in this folder.</p>\n"),
    }
    if let Some(ws) = run_v.get("warnings").and_then(|v| v.as_array()) {
        for w in ws {
            warnings.push(
                w.as_str()
                    .map(str::to_string)
                    .unwrap_or_else(|| w.to_string()),
            );
        }
    }
    if let Some(x) = read_csv(&out.join("tables/shape_exclusions.csv"))? {
        for r in &x.rows {
            warnings.push(format!("shape statistics left out: {}", r.join(" ")));
        }
    }
    let _ = writeln!(page.html, "<h3>Warnings ({})</h3>", warnings.len());
    if warnings.is_empty() {
        page.html.push_str("<p>None.</p>\n");
    } else {
        page.html.push_str("<ul>\n");
        for w in &warnings {
            let _ = writeln!(page.html, "<li class=\"warn\">{}</li>", escape(w));
        }
        page.html.push_str("</ul>\n");
    }
    page.html.push_str("</section>\n");

    // 3. Figures by stage.
    page.html
        .push_str("<section id=\"figures\"><h2>Figures by stage</h2>\n");
    for (stage, heading) in STAGES {
        let here: Vec<_> = KNOWN_FIGURES
            .iter()
            .filter(|(s, stem, _)| s == stage && stems.iter().any(|x| x == stem))
            .collect();
        let has_features = stage == &"average"
            && (page.exists("tables/feature_matching.csv")
                || page.exists("tables/feature_matching_summary.csv"));
        if here.is_empty() && !has_features {
            continue;
        }
        let _ = writeln!(
            page.html,
            "<h3 id=\"stage-{}\">{}</h3>",
            escape(stage),
            escape(heading)
        );
        let mut tables_done = false;
        for (_, stem, cap) in &here {
            page.figure(stem, cap);
            if *stem == "features_matched" {
                feature_tables(&mut page)?;
                tables_done = true;
            }
        }
        if has_features && !tables_done {
            feature_tables(&mut page)?;
        }
    }
    let other: Vec<&String> = stems
        .iter()
        .filter(|s| !KNOWN_FIGURES.iter().any(|(_, k, _)| k == s))
        .collect();
    if !other.is_empty() {
        page.html
            .push_str("<h3 id=\"stage-other\">Other figures</h3>\n");
        for s in other {
            page.figure(
                s,
                "A figure of this study (no caption known to the report).",
            );
        }
    }
    page.html.push_str("</section>\n");

    // 4. Cross-sections.
    page.html.push_str(
        "<section id=\"sections\"><h2>Cross-sections of the average and the frequency atlas</h2>\n",
    );
    let mut any_section = false;
    for (stage, stem, cap) in KNOWN_FIGURES {
        if *stage == "sections" && stems.iter().any(|x| x == stem) {
            page.figure(stem, cap);
            any_section = true;
        }
    }
    if !any_section {
        page.html
            .push_str("<p class=\"warn\">No cross-section figures in this folder.</p>\n");
    }
    page.html.push_str("</section>\n");

    // 5. Files.
    page.html.push_str("<section id=\"files\"><h2>Files</h2>\n");
    for (dir, heading) in [
        ("tables", "Tables (CSV and Parquet, long format)"),
        ("meshes", "Meshes (true-size aligned frame of the average)"),
        ("stacks", "Stacks (NRRD cross-section stacks)"),
    ] {
        let files = files_under(out, &out.join(dir))?;
        if files.is_empty() {
            continue;
        }
        let _ = writeln!(page.html, "<h3>{}</h3>", escape(heading));
        if dir == "tables" {
            // One row per table: CSV and Parquet side by side.
            let mut by_stem: BTreeMap<String, Vec<&PathBuf>> = BTreeMap::new();
            for f in &files {
                let stem = f
                    .with_extension("")
                    .to_string_lossy()
                    .trim_start_matches("tables/")
                    .to_string();
                by_stem.entry(stem).or_default().push(f);
            }
            page.html.push_str(
                "<table><thead><tr><th>table</th><th>files</th><th>rows</th></tr></thead><tbody>\n",
            );
            for (stem, fs) in &by_stem {
                let links: Vec<String> = fs
                    .iter()
                    .map(|f| {
                        let ext = f
                            .extension()
                            .map_or(String::new(), |e| e.to_string_lossy().into_owned());
                        let size = std::fs::metadata(out.join(f)).map(|m| m.len()).unwrap_or(0);
                        format!("{} ({})", page.link(f, &ext), human_size(size))
                    })
                    .collect();
                let rows = fs
                    .iter()
                    .find(|f| f.extension().is_some_and(|e| e == "csv"))
                    .and_then(|f| std::fs::read_to_string(out.join(f)).ok())
                    .map(|t| parse_csv(&t).rows.len().to_string())
                    .unwrap_or_default();
                let _ = writeln!(
                    page.html,
                    "<tr><td>{}</td><td>{}</td><td class=\"num\">{}</td></tr>",
                    escape(stem),
                    links.join(" · "),
                    rows
                );
            }
            page.html.push_str("</tbody></table>\n");
        } else {
            page.html.push_str("<ul>\n");
            for f in &files {
                let size = std::fs::metadata(out.join(f)).map(|m| m.len()).unwrap_or(0);
                let _ = writeln!(
                    page.html,
                    "<li>{} ({})</li>",
                    page.link(f, &f.to_string_lossy()),
                    human_size(size)
                );
            }
            page.html.push_str("</ul>\n");
        }
    }
    let _ = writeln!(
        page.html,
        "</section>\n<footer><p class=\"note\">Written by rhinomorph {} from the files of this folder; \
         method: Nejati et al., BMC Medical Imaging 16:55 (2016).</p></footer>\n</body></html>",
        env!("CARGO_PKG_VERSION")
    );
    Ok(page.html)
}

/// The feature-matching summary (open) and per-subject table (folded).
fn feature_tables(page: &mut Page) -> FileResult<()> {
    let out = page.out.clone();
    if let Some(t) = read_csv(&out.join("tables/feature_matching_summary.csv"))? {
        page.html.push_str(
            "<p><b>Feature matching</b> (paper Table 1): per region, side and feature, how many subjects have it matched.</p>\n",
        );
        page.table_html(&t, None, t.rows.len() > 30);
    }
    if let Some(t) = read_csv(&out.join("tables/feature_matching.csv"))? {
        let _ = writeln!(
            page.html,
            "<details><summary>feature_matching.csv: {} rows (subject, side, feature, region, slices, matched fraction, matched)</summary>",
            t.rows.len()
        );
        page.table_html(&t, None, true);
        page.html.push_str("</details>\n");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_and_empty_cells() {
        let t = parse_csv("a,b,c\n1,\"x, \"\"y\"\"\",\n2,,z\r\n");
        assert_eq!(t.header, ["a", "b", "c"]);
        assert_eq!(t.rows[0], ["1", "x, \"y\"", ""]);
        assert_eq!(t.rows[1], ["2", "", "z"]);
        assert_eq!(t.rows.len(), 2);
    }

    #[test]
    fn escaping_and_hrefs() {
        assert_eq!(
            escape("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
        assert_eq!(href(Path::new("figures/a b.svg")), "figures/a%20b.svg");
    }
}
