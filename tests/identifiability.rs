//! Counts of identifiable source errors against known theory.

use kinecal::error_model::PoseCommand;
use kinecal::identifiability::{analyse_poses, per_limb};
use kinecal::kinematics::{forward_kinematics, inverse_kinematics, Geometry};
use kinecal::plan::{identification_plan, PlanPose};
use kinecal::robot::{builtin::load_robot, Model};

fn commands(model: &Model, plan: &[PlanPose]) -> Vec<PoseCommand> {
    let g = Geometry::nominal(model);
    plan.iter()
        .map(|p| PoseCommand { commands: inverse_kinematics(&g, &p.pose, None, &p.id).unwrap().0, reference: p.pose })
        .collect()
}

#[test]
fn six_r_arm_with_full_pose_has_4r_2p_6_identifiable_parameters() {
    // 40 random configurations within ±40° of home (a fixed-orientation grid
    // would not move the wrist enough to tell its parameters apart)
    let m = load_robot("6r").unwrap();
    let g = Geometry::nominal(&m);
    let mut rng = kinecal::rng::Rng::new(5);
    let poses: Vec<PoseCommand> = (0..40)
        .map(|_| {
            let c: Vec<f64> = m.home_commands().iter().map(|h| h + 0.7 * (2.0 * rng.uniform() - 1.0)).collect();
            let reference = forward_kinematics(&g, &c, None).unwrap().measurement;
            PoseCommand { commands: c, reference }
        })
        .collect();
    let (_, id) = analyse_poses(&m, &poses).unwrap();
    eprintln!("6r sv tail {:?} gap {:.2e}", &id.singular_values[25..], id.gap);
    assert_eq!(id.rank, 4 * 6 + 2 * 0 + 6);
}

#[test]
fn paper_robot_rank_and_irreducible_set() {
    let m = load_robot("paper").unwrap();
    let (_, id) = analyse_poses(&m, &commands(&m, &identification_plan(&m))).unwrap();
    let s0 = id.singular_values[0];
    let rel: Vec<String> = id.singular_values.iter().map(|s| format!("{:.2e}", s / s0)).collect();
    eprintln!("zero {} live {} rank {} gap {:.2e}\n{}", id.zero.len(), id.live.len(), id.rank, id.gap, rel.join(" "));
    eprintln!("{:?}", per_limb(&m, &id));
    assert_eq!(id.zero.len(), 84);
    assert_eq!(id.rank, 49);
    // the six offsets are irreducible and come first
    let mut head = id.irreducible[..6].to_vec();
    head.sort();
    assert_eq!(head, (0..6).collect::<Vec<_>>());
}
