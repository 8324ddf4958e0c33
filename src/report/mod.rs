//! Reports: the paper's tables as text, and the self-contained HTML report.
//! Formatting only; no numerics are computed here.

pub mod html;
pub mod json;
pub mod text;

use std::fmt::Write as _;

use crate::identification::diagnosis::Diagnosis;
use crate::robot::Model;

/// The diagnosis as the paper's Tables 3 and 4: the largest condition
/// indices of every limb, the count of relationships above `30 κ_J`, and for
/// each of them the variance-decomposition proportions of the limb's columns.
pub fn diagnosis_text(model: &Model, d: &Diagnosis) -> String {
    let mut s = String::new();
    writeln!(s, "multicollinearity diagnosis ({:?} scaling)", d.scaling).unwrap();
    writeln!(
        s,
        "κ_J (offset columns) = {:.3e}; threshold 30 κ_J = {:.3e}\n",
        d.kappa_j, d.threshold
    )
    .unwrap();
    writeln!(s, "Table 3: the six largest condition indices of G'_i").unwrap();
    for l in &d.limbs {
        let mut ci = l.civdp.condition_indices.clone();
        ci.sort_by(|a, b| b.total_cmp(a));
        let shown: Vec<String> = ci.iter().take(6).map(|c| format!("{c:.3e}")).collect();
        writeln!(
            s,
            "  {:<4} ({:>2} columns, {} above threshold): {}",
            l.limb,
            l.civdp.columns.len(),
            l.relationships,
            shown.join("  ")
        )
        .unwrap();
    }
    writeln!(
        s,
        "\nTable 4: collinear groups (variance-decomposition proportion > 0.5)"
    )
    .unwrap();
    for l in &d.limbs {
        for g in &l.groups {
            let names: Vec<String> = g
                .parameters
                .iter()
                .map(|&i| {
                    format!(
                        "{} ({})",
                        model.parameters[i].name, model.parameters[i].paper
                    )
                })
                .collect();
            writeln!(
                s,
                "  {} CI {:.3e}: {}",
                l.limb,
                g.condition_index,
                if names.is_empty() {
                    "(spread, none > 0.5)".into()
                } else {
                    names.join(", ")
                }
            )
            .unwrap();
        }
    }
    for l in d.limbs.iter().filter(|l| l.relationships > 0) {
        writeln!(
            s,
            "\n  proportions of {} (rows: condition indices above threshold)",
            l.limb
        )
        .unwrap();
        let header: Vec<String> = l
            .civdp
            .columns
            .iter()
            .map(|&i| format!("{:>9}", short(&model.parameters[i].name)))
            .collect();
        writeln!(s, "  {:>10} {}", "CI", header.join("")).unwrap();
        for (j, ci) in l
            .civdp
            .condition_indices
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > d.threshold)
        {
            let row: Vec<String> = l.civdp.proportions[j]
                .iter()
                .map(|p| format!("{p:>9.2}"))
                .collect();
            writeln!(s, "  {ci:>10.3e} {}", row.join("")).unwrap();
        }
    }
    s
}

/// `L4.T23.dx` → `T23.dx` (the limb is in the row heading).
fn short(name: &str) -> &str {
    name.split_once('.').map_or(name, |(_, r)| r)
}

/// A value in file units: mm, or deg for a rad parameter.
fn file_value(model: &Model, i: usize, v: f64) -> f64 {
    if model.parameters[i].unit == crate::robot::Unit::Rad {
        v.to_degrees()
    } else {
        v
    }
}

fn stats_line(s: &mut String, name: &str, st: &crate::study::evaluation::Stats) {
    writeln!(
        s,
        "  {name:<22} {:>5} {:>10.4} {:>10.4} {:>10.4} {:>10.4}",
        st.poses, st.pos_max_mm, st.pos_mean_mm, st.ori_max_deg, st.ori_mean_deg
    )
    .unwrap();
}

/// The experiment as the paper's tables, text.
pub fn experiment_text(model: &Model, r: &crate::study::experiment::ExperimentResult) -> String {
    let mut s = String::new();
    let st = &r.settings;
    writeln!(
        s,
        "kinecal experiment — robot {}, truth seed {}, noise seed {}, {} loops, method {}\n",
        model.name,
        st.truth_seed,
        st.seed,
        st.loops,
        st.method.name()
    )
    .unwrap();
    writeln!(
        s,
        "Table 2: the {} irreducible source errors",
        r.identifiability.rank
    )
    .unwrap();
    for (l, limb) in model.limbs.iter().enumerate() {
        let names: Vec<String> = r
            .identifiability
            .irreducible
            .iter()
            .filter(|&&i| model.parameters[i].limb() == l)
            .map(|&i| model.parameters[i].paper.clone())
            .collect();
        writeln!(s, "  {} ({}): {}", limb.name, names.len(), names.join(" ")).unwrap();
    }
    writeln!(s).unwrap();
    s.push_str(&diagnosis_text(model, &r.diagnosis));
    writeln!(
        s,
        "\nTable 5: identified source errors next to the truth (mm, deg)"
    )
    .unwrap();
    let est = &r
        .loops
        .last()
        .map_or(vec![0.0; model.n_parameters()], |l| l.estimate.clone());
    for &i in &r.identifiability.irreducible {
        let p = &model.parameters[i];
        writeln!(
            s,
            "  {:<14} {:<14} {:>10.4} {:>10.4}",
            p.name,
            p.paper,
            file_value(model, i, est[i]),
            file_value(model, i, r.truth[i])
        )
        .unwrap();
    }
    writeln!(s, "  (identified values absorb the non-irreducible truth errors; they predict, they do not equal)").unwrap();
    writeln!(
        s,
        "\nTable 6: verification poses (noise-free), before and after calibration"
    )
    .unwrap();
    writeln!(
        s,
        "  {:<22} {:>5} {:>10} {:>10} {:>10} {:>10}",
        "", "poses", "pos max", "pos mean", "ori max", "ori mean"
    )
    .unwrap();
    writeln!(
        s,
        "  {:<22} {:>5} {:>10} {:>10} {:>10} {:>10}",
        "", "", "mm", "mm", "deg", "deg"
    )
    .unwrap();
    for (k, v) in &r.before.layers {
        stats_line(&mut s, &format!("before, z = {k}"), v);
    }
    stats_line(&mut s, "before, all", &r.before.all);
    for (k, v) in &r.after().layers {
        stats_line(&mut s, &format!("after, z = {k}"), v);
    }
    stats_line(&mut s, "after, all", &r.after().all);
    writeln!(s, "\nper loop").unwrap();
    writeln!(
        s,
        "  {:>4} {:>14} {:>14} {:>12} {:>13} {:>12} {:>12}",
        "loop", "seen max mm", "seen max deg", "resid mm", "resid deg", "verif mm", "verif deg"
    )
    .unwrap();
    writeln!(
        s,
        "  {:>4} {:>14.4} {:>14.4} {:>12} {:>13} {:>12.4} {:>12.4}",
        0,
        r.identification_before.all.pos_max_mm,
        r.identification_before.all.ori_max_deg,
        "",
        "",
        r.before.all.pos_max_mm,
        r.before.all.ori_max_deg
    )
    .unwrap();
    for (k, l) in r.loops.iter().enumerate() {
        writeln!(
            s,
            "  {:>4} {:>14.4} {:>14.4} {:>12.4} {:>13.5} {:>12.4} {:>12.4}",
            k + 1,
            l.measured.all.pos_max_mm,
            l.measured.all.ori_max_deg,
            l.residual_rms.0,
            l.residual_rms.1.to_degrees(),
            l.verification.all.pos_max_mm,
            l.verification.all.ori_max_deg
        )
        .unwrap();
    }
    if !r.checks.is_empty() {
        writeln!(
            s,
            "\ncheck sets after the last loop (compensated, noise-free; identification plan: {})",
            r.settings.id_plan_text()
        )
        .unwrap();
        writeln!(
            s,
            "  {:>8} {:>6} {:>11} {:>12} {:>12} {:>13}",
            "set", "poses", "pos max mm", "pos mean mm", "ori max deg", "ori mean deg"
        )
        .unwrap();
        for (name, e, lost) in &r.checks {
            writeln!(
                s,
                "  {name:>8} {:>6} {:>11.4} {:>12.4} {:>12.4} {:>13.4}{}",
                e.all.poses,
                e.all.pos_max_mm,
                e.all.pos_mean_mm,
                e.all.ori_max_deg,
                e.all.ori_mean_deg,
                if *lost > 0 {
                    format!("  ({lost} unreachable)")
                } else {
                    String::new()
                }
            )
            .unwrap();
        }
    }
    for n in &r.identification_notes {
        writeln!(s, "{n}").unwrap();
    }
    s
}

/// The experiment's figures as one JSON object.
pub fn experiment_json(
    model: &Model,
    r: &crate::study::experiment::ExperimentResult,
) -> serde_json::Value {
    let est = r
        .loops
        .last()
        .map_or(vec![0.0; model.n_parameters()], |l| l.estimate.clone());
    let table5: Vec<serde_json::Value> = r
        .identifiability
        .irreducible
        .iter()
        .map(|&i| {
            serde_json::json!({"name": model.parameters[i].name, "paper": model.parameters[i].paper,
                "identified": file_value(model, i, est[i]), "truth": file_value(model, i, r.truth[i])})
        })
        .collect();
    let loops: Vec<serde_json::Value> = r
        .loops
        .iter()
        .map(|l| {
            serde_json::json!({"seen": l.measured.all, "residual_rms_mm": l.residual_rms.0,
                "residual_rms_deg": l.residual_rms.1.to_degrees(), "verification": l.verification.all})
        })
        .collect();
    serde_json::json!({
        "robot": model.name,
        "truth_seed": r.settings.truth_seed,
        "seed": r.settings.seed,
        "loops_run": r.settings.loops,
        "method": r.settings.method.name(),
        "irreducible": r.identifiability.rank,
        "before": r.before.all,
        "after": r.after().all,
        "before_layers": r.before.layers,
        "after_layers": r.after().layers,
        "identification_before": r.identification_before.all,
        "loops": loops,
        "identified": table5,
        "checks": checks_json(&r.checks),
        "checks_before": r.checks_before.iter().map(|(n, e)| (n.clone(), check_stats(&e.all))).collect::<serde_json::Map<_, _>>(),
        "identification_notes": r.identification_notes,
        "id_tilt_deg": r.settings.id_tilt_deg,
        "pose_study": r.pose_study.iter().map(|(n, st)| serde_json::json!({"poses": n, "pos_max_mm": st.pos_max_mm, "ori_max_deg": st.ori_max_deg})).collect::<Vec<_>>(),
    })
}

/// `{pos_max_mm, pos_mean_mm, ori_max_deg, ori_mean_deg}` of a check set.
pub fn check_stats(s: &crate::study::evaluation::Stats) -> serde_json::Value {
    serde_json::json!({"pos_max_mm": s.pos_max_mm, "pos_mean_mm": s.pos_mean_mm,
        "ori_max_deg": s.ori_max_deg, "ori_mean_deg": s.ori_mean_deg, "poses": s.poses})
}

/// The experiment's `"checks"` object: one entry per check set, with the
/// count of poses the compensation could not reach when there are any.
pub fn checks_json(
    checks: &[(String, crate::study::evaluation::Evaluation, usize)],
) -> serde_json::Value {
    checks
        .iter()
        .map(|(n, e, lost)| {
            let mut v = check_stats(&e.all);
            if *lost > 0 {
                v["unreachable"] = serde_json::json!(lost);
            }
            (n.clone(), v)
        })
        .collect::<serde_json::Map<_, _>>()
        .into()
}
