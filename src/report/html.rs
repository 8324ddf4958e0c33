//! The self-contained HTML report of an experiment: error maps over the
//! grid of each verification layer before and after calibration (the
//! paper's Figures 6-7), convergence over the loops, the diagnosis tables,
//! identified vs true source errors, the verification table and the settings
//! that reproduce the run. Figures are SVG drawn with plotters, inline.

use std::fmt::Write as _;
use std::sync::Once;

use plotters::prelude::*;

use crate::robot::Model;
use crate::study::evaluation::{layer_key, Evaluation};
use crate::study::experiment::ExperimentResult;

/// The font bundled for figure text (DejaVu Sans, see `assets/DejaVuSans-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static FONT_ONCE: Once = Once::new();

fn register_font() {
    FONT_ONCE.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_err() {
            panic!("the bundled font does not parse");
        }
    });
}

/// Which error a map shows.
#[derive(Clone, Copy)]
enum Quantity {
    Position,
    Orientation,
}

/// The grid coordinate whose cell centre is at `v` (ticks fall on integers).
fn label_at(coords: &[f64], v: f64) -> String {
    let k = v.round();
    if (v - k).abs() > 1e-6 || k < 0.0 {
        return String::new();
    }
    coords
        .get(k as usize)
        .map_or(String::new(), |x| format!("{x:.0}"))
}

/// A 6x6 (or n x n) map of one layer's errors, value in each cell.
fn error_map(eval: &Evaluation, layer: &str, q: Quantity, title: &str, vmax: f64) -> String {
    register_font();
    let cells: Vec<(f64, f64, f64)> = eval
        .poses
        .iter()
        .filter(|p| layer_key(&p.target) == layer)
        .map(|p| {
            let t = p.target.translation.vector;
            let v = match q {
                Quantity::Position => p.error.fixed_rows::<3>(0).norm(),
                Quantity::Orientation => p.error.fixed_rows::<3>(3).norm().to_degrees(),
            };
            (t.x, t.y, v)
        })
        .collect();
    let mut xs: Vec<f64> = cells.iter().map(|c| c.0).collect();
    let mut ys: Vec<f64> = cells.iter().map(|c| c.1).collect();
    for v in [&mut xs, &mut ys] {
        v.sort_by(f64::total_cmp);
        v.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    }
    let index = |v: &[f64], x: f64| v.iter().position(|a| (a - x).abs() < 1e-6).unwrap_or(0);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (360, 340)).into_drawing_area();
        root.fill(&WHITE).expect("svg");
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(40)
            .build_cartesian_2d(-0.5..xs.len() as f64 - 0.5, -0.5..ys.len() as f64 - 0.5)
            .expect("svg");
        let (xl, yl) = (xs.clone(), ys.clone());
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(xs.len())
            .y_labels(ys.len())
            .x_label_formatter(&|v| label_at(&xl, *v))
            .y_label_formatter(&|v| label_at(&yl, *v))
            .x_desc("x (mm)")
            .y_desc("y (mm)")
            .label_style(("sans-serif", 11))
            .draw()
            .expect("svg");
        for (x, y, v) in &cells {
            let (i, j) = (index(&xs, *x) as f64, index(&ys, *y) as f64);
            let t = (v / vmax.max(1e-300)).clamp(0.0, 1.0);
            let color = HSLColor(0.66 * (1.0 - t), 0.75, 0.55);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(i - 0.5, j - 0.5), (i + 0.5, j + 0.5)],
                    color.filled(),
                )))
                .expect("svg");
            let label = if *v >= 1.0 {
                format!("{v:.2}")
            } else {
                format!("{v:.3}")
            };
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (i - 0.38, j + 0.12),
                    ("sans-serif", 10).into_font().color(&BLACK),
                )))
                .expect("svg");
        }
        root.present().expect("svg");
    }
    svg
}

/// Max and mean errors over the loops (loop 0 = before calibration), log scale.
fn convergence_chart(r: &ExperimentResult) -> String {
    register_font();
    let mut series: Vec<(&str, Vec<f64>, RGBColor)> = vec![
        (
            "position max (mm)",
            vec![r.before.all.pos_max_mm],
            RGBColor(200, 30, 30),
        ),
        (
            "position mean (mm)",
            vec![r.before.all.pos_mean_mm],
            RGBColor(240, 140, 140),
        ),
        (
            "orientation max (deg)",
            vec![r.before.all.ori_max_deg],
            RGBColor(30, 60, 200),
        ),
        (
            "orientation mean (deg)",
            vec![r.before.all.ori_mean_deg],
            RGBColor(130, 160, 240),
        ),
    ];
    for l in &r.loops {
        let a = &l.verification.all;
        for (s, v) in
            series
                .iter_mut()
                .zip([a.pos_max_mm, a.pos_mean_mm, a.ori_max_deg, a.ori_mean_deg])
        {
            s.1.push(v);
        }
    }
    let all: Vec<f64> = series
        .iter()
        .flat_map(|s| s.1.iter().copied())
        .filter(|v| *v > 0.0)
        .collect();
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min) / 2.0;
    let hi = all.iter().copied().fold(0.0, f64::max) * 2.0;
    let series: Vec<Series> = series
        .iter()
        .map(|(name, vals, c)| {
            let pts = vals
                .iter()
                .enumerate()
                .map(|(k, v)| (k as f64, *v))
                .collect();
            (*name, pts, *c)
        })
        .collect();
    log_line_chart(
        "Verification error over the loops",
        r.loops.len() as f64,
        Some(r.loops.len() + 1),
        "loop (0 = before calibration)",
        &series,
        (lo.max(1e-6), hi),
        lo,
    )
}

/// Verification error (the verification plan) against the number of D-optimal poses.
fn pose_study_chart(r: &ExperimentResult) -> String {
    register_font();
    let pts = &r.pose_study;
    let series: [Series; 2] = [
        (
            "position max (mm)",
            pts.iter().map(|(n, s)| (*n as f64, s.pos_max_mm)).collect(),
            RGBColor(200, 30, 30),
        ),
        (
            "orientation max (deg)",
            pts.iter()
                .map(|(n, s)| (*n as f64, s.ori_max_deg))
                .collect(),
            RGBColor(30, 60, 200),
        ),
    ];
    let all: Vec<f64> = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.1))
        .filter(|v| *v > 0.0)
        .collect();
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min).max(1e-6) / 2.0;
    let hi = all.iter().copied().fold(0.0, f64::max).max(lo * 4.0) * 2.0;
    let nmax = pts.iter().map(|p| p.0).max().unwrap_or(1) as f64;
    log_line_chart(
        "Verification error against the number of poses",
        nmax * 1.05,
        None,
        "identification poses (greedy D-optimal, one loop, map)",
        &series,
        (lo, hi),
        lo,
    )
}

/// One line of a chart: its legend, its points, its colour.
type Series<'a> = (&'a str, Vec<(f64, f64)>, RGBColor);

/// A line chart on a log-scale y axis (`y_range`), x from 0 to `x_max`
/// (`x_labels` integer ticks when given), values below `floor` drawn at it,
/// with a legend: the convergence and pose-study figures of the report.
fn log_line_chart(
    caption: &str,
    x_max: f64,
    x_labels: Option<usize>,
    x_desc: &str,
    series: &[Series],
    y_range: (f64, f64),
    floor: f64,
) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (560, 340)).into_drawing_area();
        root.fill(&WHITE).expect("svg");
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 15))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_max, (y_range.0..y_range.1).log_scale())
            .expect("svg");
        let mut mesh = chart.configure_mesh();
        if let Some(n) = x_labels {
            mesh.x_labels(n).x_label_formatter(&|v| format!("{v:.0}"));
        }
        mesh.x_desc(x_desc)
            .y_desc("error (mm, deg)")
            .label_style(("sans-serif", 11))
            .draw()
            .expect("svg");
        for (name, vals, color) in series {
            let c = *color;
            chart
                .draw_series(LineSeries::new(
                    vals.iter().map(|(x, v)| (*x, v.max(floor))),
                    c.stroke_width(2),
                ))
                .expect("svg")
                .label(*name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.9))
            .label_font(("sans-serif", 11))
            .draw()
            .expect("svg");
        root.present().expect("svg");
    }
    svg
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn stats_row(s: &mut String, name: &str, st: &crate::study::evaluation::Stats) {
    writeln!(
        s,
        "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td></tr>",
        esc(name),
        st.poses,
        st.pos_max_mm,
        st.pos_mean_mm,
        st.ori_max_deg,
        st.ori_mean_deg
    )
    .unwrap();
}

/// The whole report, one self-contained HTML file. `command` is the command
/// line that reproduces the run.
pub fn experiment_html(model: &Model, r: &ExperimentResult, command: &str) -> String {
    let after = r.after();
    let mut figs = String::new();
    let layers: Vec<String> = r.before.layers.keys().cloned().collect();
    for (q, unit, label) in [
        (Quantity::Position, "mm", "position"),
        (Quantity::Orientation, "deg", "orientation"),
    ] {
        let vmax = |e: &Evaluation| match q {
            Quantity::Position => e.all.pos_max_mm,
            Quantity::Orientation => e.all.ori_max_deg,
        };
        for (when, eval) in [("before", &r.before), ("after", after)] {
            writeln!(figs, "<div class=\"row\">").unwrap();
            for layer in layers.iter().rev() {
                let title = format!("{label} error ({unit}), z = {layer} mm, {when}");
                writeln!(
                    figs,
                    "<figure>{}<figcaption>{}</figcaption></figure>",
                    error_map(eval, layer, q, &title, vmax(eval)),
                    esc(&title)
                )
                .unwrap();
            }
            writeln!(figs, "</div>").unwrap();
        }
    }
    // the tilted check sets after calibration, layer by layer (the grids of the paper's layers)
    for (name, eval, _) in r.checks.iter().filter(|c| c.0.starts_with("tilt")) {
        writeln!(figs, "<div class=\"row\">").unwrap();
        for (q, unit, label, vmax) in [
            (Quantity::Position, "mm", "position", eval.all.pos_max_mm),
            (
                Quantity::Orientation,
                "deg",
                "orientation",
                eval.all.ori_max_deg,
            ),
        ] {
            let mut keys: Vec<&String> = eval.layers.keys().collect();
            keys.reverse();
            for layer in keys {
                let title = format!("{label} error ({unit}), {name}, z = {layer} mm, after");
                writeln!(
                    figs,
                    "<figure>{}<figcaption>{}</figcaption></figure>",
                    error_map(eval, layer, q, &title, vmax),
                    esc(&title)
                )
                .unwrap();
            }
        }
        writeln!(figs, "</div>").unwrap();
    }
    if let Some(u) = &r.uncertainty {
        writeln!(figs, "<div class=\"row\">").unwrap();
        for (q, unit, label, vmax) in [
            (Quantity::Position, "mm", "position", u.all.pos_max_mm),
            (
                Quantity::Orientation,
                "deg",
                "orientation",
                u.all.ori_max_deg,
            ),
        ] {
            for layer in layers.iter().rev() {
                let title =
                    format!("predicted 1σ {label} uncertainty ({unit}), z = {layer} mm, after");
                writeln!(
                    figs,
                    "<figure>{}<figcaption>{}</figcaption></figure>",
                    error_map(u, layer, q, &title, vmax),
                    esc(&title)
                )
                .unwrap();
            }
        }
        writeln!(figs, "</div>").unwrap();
    }
    let mut checks = String::from("<table><tr><th>check set</th><th>poses</th><th>pos max before (mm)</th><th>pos max after (mm)</th><th>pos mean after (mm)</th><th>ori max before (deg)</th><th>ori max after (deg)</th><th>ori mean after (deg)</th></tr>\n");
    for (name, eval, lost) in &r.checks {
        let before = r
            .checks_before
            .iter()
            .find(|b| &b.0 == name)
            .map(|b| &b.1.all);
        let unreachable = if *lost > 0 {
            format!(" ({lost} unreachable)")
        } else {
            String::new()
        };
        writeln!(
            checks,
            "<tr><td>{}{}</td><td>{}</td><td>{:.3}</td><td>{:.4}</td><td>{:.4}</td><td>{:.3}</td><td>{:.4}</td><td>{:.4}</td></tr>",
            esc(name),
            unreachable,
            eval.all.poses,
            before.map_or(f64::NAN, |b| b.pos_max_mm),
            eval.all.pos_max_mm,
            eval.all.pos_mean_mm,
            before.map_or(f64::NAN, |b| b.ori_max_deg),
            eval.all.ori_max_deg,
            eval.all.ori_mean_deg
        )
        .unwrap();
    }
    checks.push_str("</table>");
    let pose_study = if r.pose_study.is_empty() {
        String::new()
    } else {
        let mut t =
            String::from("<h2>Verification error against the number of poses</h2>\n<figure>");
        t.push_str(&pose_study_chart(r));
        t.push_str("<figcaption>the first N poses of the greedy D-optimal order over tilted candidates (20°), one map identification each, compensated verification on the verification poses</figcaption></figure>\n<table><tr><th>poses</th><th>pos max (mm)</th><th>ori max (deg)</th></tr>\n");
        for (n, st) in &r.pose_study {
            writeln!(
                t,
                "<tr><td>{n}</td><td>{:.4}</td><td>{:.4}</td></tr>",
                st.pos_max_mm, st.ori_max_deg
            )
            .unwrap();
        }
        t.push_str("</table>");
        t
    };
    let notes = if r.identification_notes.is_empty() {
        String::new()
    } else {
        format!(
            "<h3>Last identification</h3><pre>{}</pre>",
            esc(&r.identification_notes.join("\n"))
        )
    };
    let mut t6 = String::from("<table><tr><th></th><th>poses</th><th>pos max (mm)</th><th>pos mean (mm)</th><th>ori max (deg)</th><th>ori mean (deg)</th></tr>\n");
    for (k, v) in &r.before.layers {
        stats_row(&mut t6, &format!("before, z = {k}"), v);
    }
    stats_row(&mut t6, "before, all", &r.before.all);
    for (k, v) in &after.layers {
        stats_row(&mut t6, &format!("after, z = {k}"), v);
    }
    stats_row(&mut t6, "after, all", &after.all);
    t6.push_str("</table>");
    let mut t5 = String::from("<table><tr><th>parameter</th><th>paper</th><th>identified</th><th>truth</th><th>unit</th></tr>\n");
    let est = r
        .loops
        .last()
        .map_or(vec![0.0; model.n_parameters()], |l| l.estimate.clone());
    for &i in &r.identifiability.irreducible {
        let p = &model.parameters[i];
        let (k, unit) = if p.unit == crate::robot::Unit::Rad {
            (180.0 / std::f64::consts::PI, "deg")
        } else {
            (1.0, "mm")
        };
        writeln!(
            t5,
            "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{:.4}</td><td>{unit}</td></tr>",
            esc(&p.name),
            esc(&p.paper),
            est[i] * k,
            r.truth[i] * k
        )
        .unwrap();
    }
    t5.push_str("</table>");
    let mut loops = String::from("<table><tr><th>loop</th><th>seen max (mm)</th><th>seen max (deg)</th><th>residual RMS (mm)</th><th>verification max (mm)</th><th>verification max (deg)</th></tr>\n");
    for (k, l) in r.loops.iter().enumerate() {
        writeln!(
            loops,
            "<tr><td>{}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td></tr>",
            k + 1,
            l.measured.all.pos_max_mm,
            l.measured.all.ori_max_deg,
            l.residual_rms.0,
            l.verification.all.pos_max_mm,
            l.verification.all.ori_max_deg
        )
        .unwrap();
    }
    loops.push_str("</table>");
    let diagnosis = esc(&super::diagnosis_text(model, &r.diagnosis));
    let s = &r.settings;
    format!(
        r#"<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>kinecal experiment — {robot}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; color: #222; max-width: 1200px; }}
h1 {{ font-size: 1.5em; }} h2 {{ font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }}
.row {{ display: flex; flex-wrap: wrap; gap: 1em; }}
figure {{ margin: 0; }} figcaption {{ font-size: 0.8em; color: #555; text-align: center; }}
table {{ border-collapse: collapse; font-size: 0.85em; }} td, th {{ border: 1px solid #ddd; padding: 2px 8px; text-align: right; }}
pre {{ background: #f6f6f6; padding: 1em; overflow-x: auto; font-size: 0.8em; }}
.summary {{ font-size: 1.1em; background: #eef6ee; padding: 0.8em; }}
</style></head>
<body data-render-check="pending">
<h1>Kinematic calibration of the {robot} robot (virtual robot and tracker)</h1>
<p class="summary">Verification poses ({ver_what}, noise-free): maximum position error
<b>{bp:.3} mm → {ap:.4} mm</b>, maximum orientation error <b>{bo:.3}° → {ao:.4}°</b>
after {loops_n} measure-identify-compensate loops with the <b>{method}</b> estimator.</p>
<h2>Error maps (paper Figures 6-7)</h2>
{figs}
<h2>Convergence</h2>
<figure>{conv}<figcaption>maximum and mean verification errors after each loop</figcaption></figure>
{loops}
<h2>Verification (paper Table 6)</h2>
{t6}
<h2>Check sets: the workspace and tilted tools, compensated, noise-free</h2>
<p>paper: the layers z = ±30; tilt10 / tilt30: the same poses with the tool tilted; wide: the
largest reachable grid at z = 0; high: the layers z = ±100; random: random poses of the task
workspace tilted up to 30°; own: the verification poses of one's own, where given.
Identification plan: {id_what}.</p>
{checks}
{notes}
{pose_study}
<h2>Irreducible source errors and the diagnosis (paper Tables 2-4)</h2>
<p>{rank} irreducible source errors at the {n_id} identification poses.</p>
<pre>{diagnosis}</pre>
<h2>Identified source errors next to the truth (paper Table 5)</h2>
<p>The identified values absorb the truth's non-irreducible errors: they predict the robot, they do not equal its parameters.</p>
{t5}
<h2>Settings</h2>
<pre>{command}
truth seed {ts}, noise seed {ns}, {loops_n} loops, method {method}
tracker noise {sigma} mm per point and axis, {reps} repeats per pose, joint noise {pn} mm / {rn} rad</pre>
<script>
// self-check for automated rendering tests: every figure laid out with a non-zero size
(function () {{
  var figs = document.querySelectorAll('figure svg');
  var bad = 0;
  figs.forEach(function (f) {{ var r = f.getBoundingClientRect(); if (!(r.width > 0 && r.height > 0)) bad++; }});
  document.body.setAttribute('data-render-check', (bad === 0 ? 'ok ' : 'fail ') + figs.length + ' figures, ' + bad + ' empty');
}})();
</script>
</body></html>
"#,
        robot = esc(&model.name),
        bp = r.before.all.pos_max_mm,
        ap = after.all.pos_max_mm,
        bo = r.before.all.ori_max_deg,
        ao = after.all.ori_max_deg,
        loops_n = s.loops,
        method = s.method.name(),
        conv = convergence_chart(r),
        rank = r.identifiability.rank,
        command = esc(command),
        ts = s.truth_seed,
        ns = s.seed,
        sigma = s.tracker.tracker_sigma,
        reps = s.tracker.reps,
        pn = s.tracker.prismatic_noise,
        rn = s.tracker.revolute_noise,
        ver_what = esc(&s.ver_plan_text()),
        id_what = esc(&s.id_plan_text()),
        n_id = r.identification_before.poses.len(),
    )
}
