//! Plain-text tables of the commands' results (what `kinecal` prints).

use std::fmt::Write as _;

use crate::identification::identifiability::RobotIdentifiability;
use crate::linalg::median;
use crate::robot::{JointKind, Model};
use crate::study::evaluation::{Evaluation, Stats};
use crate::study::experiment::{MethodRun, MonteCarloSummary, Spread};

/// `kinecal model`: the limbs and joints, the identification Jacobian, the
/// irreducible set per limb, the singular values around the rank cut and
/// the check of the analytic error model against finite differences.
pub fn model_text(model: &Model, a: &RobotIdentifiability) -> String {
    let id = &a.identifiability;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "robot {} — {} limbs, {} actuated joints, {} source errors",
        model.name,
        model.limbs.len(),
        model.n_commands(),
        model.n_parameters()
    );
    for (l, limb) in model.limbs.iter().enumerate() {
        let joints: Vec<String> = limb
            .joints
            .iter()
            .map(|j| {
                let kind = if j.kind == JointKind::Revolute {
                    "R"
                } else {
                    "P"
                };
                let act = if j.actuated { ", actuated" } else { "" };
                format!("{}({kind}{act})", j.name)
            })
            .collect();
        let role = if l == model.main {
            "main"
        } else if limb.closes_on_platform {
            "closes on platform"
        } else {
            ""
        };
        let _ = writeln!(s, "  {} [{role}]: {}", limb.name, joints.join(" "));
    }
    let _ = writeln!(
        s,
        "\nidentification Jacobian H: {} x {} at {} poses; {} structurally zero columns",
        a.jacobian_shape.0,
        a.jacobian_shape.1,
        a.poses,
        id.zero.len()
    );
    let _ = writeln!(
        s,
        "irreducible source errors: {} (singular-value gap {:.2e} after the {}th)",
        id.rank, id.gap, id.rank
    );
    for (l, (name, count)) in a.per_limb.iter().enumerate() {
        let members: Vec<String> = id
            .irreducible
            .iter()
            .filter(|&&i| model.parameters[i].limb() == l)
            .map(|&i| {
                format!(
                    "{} ({})",
                    model.parameters[i].name, model.parameters[i].paper
                )
            })
            .collect();
        let _ = writeln!(s, "  {name}: {count}\n    {}", members.join(", "));
    }
    if let Some(&s0) = id.singular_values.first() {
        let lo = id.rank.saturating_sub(8);
        let hi = (id.rank + 4).min(id.singular_values.len());
        let _ = writeln!(
            s,
            "\nsingular values of the unit-scaled live columns around the cut (σ/σ1):"
        );
        for k in lo..hi {
            let mark = if k + 1 == id.rank { "  <- rank" } else { "" };
            let _ = writeln!(
                s,
                "  σ{:<3} {:.3e}{mark}",
                k + 1,
                id.singular_values[k] / s0
            );
        }
    }
    let _ = writeln!(
        s,
        "\nanalytic B vs finite differences, max relative deviation: {:.2e} ({})",
        a.fd_max_rel_dev.0, a.fd_max_rel_dev.1
    );
    s
}

/// The layer keys of an evaluation in numeric order (they are z in mm).
fn layers_in_order(eval: &Evaluation) -> Vec<(&String, &Stats)> {
    let mut v: Vec<(&String, &Stats)> = eval.layers.iter().collect();
    v.sort_by(|a, b| {
        let z = |k: &str| k.parse::<f64>().unwrap_or(f64::NAN);
        z(a.0).total_cmp(&z(b.0))
    });
    v
}

/// `kinecal evaluate`: accuracy and repeatability per layer and over all
/// poses (Table 6, ISO 9283), layers in numeric order of z. A layer (or
/// the whole set) where no pose was visited twice has no repeatability:
/// its four repeatability columns read `n/a` (the figures, 0 there, stay
/// in `--json`).
pub fn evaluation_text(eval: &Evaluation) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:>8} {:>5} | {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} | {:>8} {:>8} {:>8} {:>8}",
        "layer",
        "poses",
        "pos max",
        "pos mean",
        "pos rms",
        "ori max",
        "ori mean",
        "ori rms",
        "RP mm",
        "RP deg",
        "l̄ mm",
        "l̄ deg"
    );
    let _ = writeln!(
        s,
        "{:>8} {:>5} | {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} |",
        "z mm", "", "mm", "mm", "mm", "deg", "deg", "deg"
    );
    // whether any pose of a layer (None: of the whole set) was measured twice
    let repeated = |layer: Option<&str>| {
        eval.poses.iter().any(|r| {
            r.spread.len() > 1
                && layer.is_none_or(|k| crate::study::evaluation::layer_key(&r.target) == k)
        })
    };
    let mut line = |name: &str, st: &Stats, repeats: bool| {
        let rp = if repeats {
            format!(
                "{:>8.4} {:>8.4} {:>8.4} {:>8.4}",
                st.rp_mm, st.rp_deg, st.lbar_mm, st.lbar_deg
            )
        } else {
            format!("{:>8} {:>8} {:>8} {:>8}", "n/a", "n/a", "n/a", "n/a")
        };
        let _ = writeln!(
            s,
            "{name:>8} {:>5} | {:>9.4} {:>9.4} {:>9.4} | {:>9.4} {:>9.4} {:>9.4} | {rp}",
            st.poses,
            st.pos_max_mm,
            st.pos_mean_mm,
            st.pos_rms_mm,
            st.ori_max_deg,
            st.ori_mean_deg,
            st.ori_rms_deg
        );
    };
    for (k, st) in layers_in_order(eval) {
        line(k, st, repeated(Some(k)));
    }
    line("all", &eval.all, repeated(None));
    s
}

/// `kinecal compare-methods`: the median over truth seeds of each method's
/// parameter error and held-out prediction error; `(n_id, n_ver)`: the
/// identification and verification pose counts.
pub fn compare_text(
    runs: &[MethodRun],
    methods: &[&str],
    seeds: &[u64],
    (n_id, n_ver): (usize, usize),
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "median over truth seeds {seeds:?} ({n_id} identification poses x 3 reps; prediction on the {n_ver} verification poses, noise-free)");
    let _ = writeln!(
        s,
        "{:>13} | {:>11} {:>12} | {:>12} {:>13} {:>12} {:>13}",
        "method",
        "|dx| mm max",
        "|dx| deg max",
        "pos max mm",
        "pos mean mm",
        "ori max deg",
        "ori mean deg"
    );
    for m in methods {
        let r: Vec<&MethodRun> = runs.iter().filter(|r| r.method == *m).collect();
        let med = |f: fn(&MethodRun) -> f64| median(&r.iter().map(|x| f(x)).collect::<Vec<_>>());
        let _ = writeln!(
            s,
            "{m:>13} | {:>11.4} {:>12.4} | {:>12.4} {:>13.4} {:>12.4} {:>13.4}",
            med(|x| x.param_err_mm),
            med(|x| x.param_err_deg),
            med(|x| x.pred_pos_max_mm),
            med(|x| x.pred_pos_mean_mm),
            med(|x| x.pred_ori_max_deg),
            med(|x| x.pred_ori_mean_deg)
        );
    }
    s
}

/// `kinecal experiment --monte-carlo N`: median, min and max of the
/// verification figures before and after, over the runs.
pub fn monte_carlo_text(m: &MonteCarloSummary) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} experiments (truth seeds {}..{}), method {}, {} loops; verification poses, noise-free",
        m.runs,
        m.truth_seed,
        m.truth_seed + m.runs - 1,
        m.method,
        m.loops
    );
    let _ = writeln!(
        s,
        "{:>7} {:>13} | {:>10} {:>10} {:>10}",
        "", "", "median", "min", "max"
    );
    for (when, st) in [("before", &m.before), ("after", &m.after)] {
        let rows: [(&str, &Spread); 4] = [
            ("pos_max_mm", &st.pos_max_mm),
            ("pos_mean_mm", &st.pos_mean_mm),
            ("ori_max_deg", &st.ori_max_deg),
            ("ori_mean_deg", &st.ori_mean_deg),
        ];
        for (key, v) in rows {
            let _ = writeln!(
                s,
                "{when:>7} {key:>13} | {:>10.4} {:>10.4} {:>10.4}",
                v.median, v.min, v.max
            );
        }
    }
    s
}
