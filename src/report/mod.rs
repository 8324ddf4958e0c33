//! Reports: the paper's tables as text, and the self-contained HTML report.
//! Formatting only; no numerics are computed here.

use std::fmt::Write as _;

use crate::diagnosis::Diagnosis;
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
