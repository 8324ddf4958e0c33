//! The commands' results as JSON (`--json`): one object per command.

use serde_json::{json, Value};

use crate::identification::diagnosis::Diagnosis;
use crate::identification::identifiability::RobotIdentifiability;
use crate::identification::Identification;
use crate::robot::Model;

/// `kinecal model --json`.
pub fn model_json(model: &Model, a: &RobotIdentifiability) -> Value {
    let id = &a.identifiability;
    let names: Vec<&str> = id
        .irreducible
        .iter()
        .map(|&i| model.parameters[i].name.as_str())
        .collect();
    let per: serde_json::Map<String, Value> = a
        .per_limb
        .iter()
        .map(|(l, c)| (l.clone(), json!(c)))
        .collect();
    json!({
        "robot": model.name,
        "parameters": model.n_parameters(),
        "structurally_zero": id.zero.len(),
        "irreducible": id.rank,
        "irreducible_names": names,
        "per_limb": per,
        "singular_values": id.singular_values,
        "rank_gap": finite_or_null(id.gap),
        "poses": a.poses,
        "fd_max_rel_dev": a.fd_max_rel_dev.0,
    })
}

/// `kinecal diagnose --json`: κ_J, the threshold, and per limb its
/// parameters, condition indices, relationships, collinear groups and
/// variance-decomposition proportions.
pub fn diagnosis_json(model: &Model, d: &Diagnosis) -> Value {
    let name = |i: &usize| model.parameters[*i].name.as_str();
    let limbs: Vec<Value> = d
        .limbs
        .iter()
        .map(|l| {
            let groups: Vec<Value> = l
                .groups
                .iter()
                .map(|g| json!({"condition_index": g.condition_index, "parameters": g.parameters.iter().map(name).collect::<Vec<_>>()}))
                .collect();
            json!({"limb": l.limb, "parameters": l.civdp.columns.iter().map(name).collect::<Vec<_>>(),
                "condition_indices": l.civdp.condition_indices, "relationships": l.relationships,
                "groups": groups, "proportions": l.civdp.proportions})
        })
        .collect();
    json!({"scaling": d.scaling, "kappa_j": d.kappa_j, "threshold": d.threshold, "limbs": limbs})
}

/// `kinecal identify --json`: the method and the fit.
pub fn identification_json(method: &str, poses: usize, est: &Identification) -> Value {
    json!({
        "method": method,
        "poses": poses,
        "irreducible": est.identifiability.rank,
        "estimated": est.estimated.len(),
        "residual_rms_mm": est.residual_rms.0,
        "residual_rms_deg": est.residual_rms.1.to_degrees(),
        "convergence": est.convergence,
    })
}

/// JSON has no infinity: a full-rank gap is written as null.
fn finite_or_null(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// The practically unidentifiable directions: name, members, weights, and
/// the ratio of the data's sigma to the prior's along each.
pub fn flat_json(model: &Model, flat: &[crate::identification::practical::FlatDirection]) -> Value {
    flat.iter()
        .map(|f| {
            json!({
                "name": f.name(model),
                "parameters": f.parameters.iter().map(|&i| model.parameters[i].name.as_str()).collect::<Vec<_>>(),
                "weights": f.weights,
                "data_over_prior_sigma": f.ratio,
            })
        })
        .collect::<Vec<_>>()
        .into()
}
