//! Counts of identifiable source errors against known theory.

use kinecal::identification::identifiability::{analyse_poses, per_limb};
use kinecal::plan::excitation_poses;
use kinecal::robot::builtin::load_robot;

#[test]
fn six_r_arm_with_full_pose_has_4r_2p_6_identifiable_parameters() {
    // a serial arm's excitation: 108 random configurations around home
    let m = load_robot("6r").unwrap();
    let (_, id) = analyse_poses(&m, &excitation_poses(&m).unwrap()).unwrap();
    let (revolute, prismatic) = (6, 0);
    assert_eq!(id.rank, 4 * revolute + 2 * prismatic + 6);
    assert!(id.gap > 1e6, "gap {:.2e}", id.gap);
}

#[test]
fn eq_27_paper_robot_rank_and_irreducible_set_regression_values() {
    let m = load_robot("paper").unwrap();
    let (_, id) = analyse_poses(&m, &excitation_poses(&m).unwrap()).unwrap();
    eprintln!(
        "zero {} rank {} gap {:.2e} {:?}",
        id.zero.len(),
        id.rank,
        id.gap,
        per_limb(&m, &id)
    );
    assert_eq!(id.zero.len(), 84);
    assert_eq!(id.rank, 49);
    // the six offsets are irreducible and come first
    let mut head = id.irreducible[..6].to_vec();
    head.sort();
    assert_eq!(head, (0..6).collect::<Vec<_>>());
    // per-limb counts add up to the rank
    assert_eq!(per_limb(&m, &id).iter().map(|(_, c)| c).sum::<usize>(), 49);
}

#[test]
fn the_irreducible_columns_are_independent_not_rounding_noise() {
    // every pivot of the irreducible set carries a genuine direction: a
    // column whose remaining norm is rounding noise must not be pivoted
    // before a weak but real one (checked independently by the singular
    // values of the chosen columns alone)
    let m = load_robot("paper").unwrap();
    let (h, id) = analyse_poses(&m, &excitation_poses(&m).unwrap()).unwrap();
    let weakest = id.pivot_strength[..id.rank]
        .iter()
        .fold(f64::INFINITY, |a, &b| a.min(b));
    assert!(weakest > 1e-8, "weakest pivot {weakest:.2e}");
    let hi = nalgebra::DMatrix::from_fn(h.nrows(), id.rank, |i, c| h[(i, id.irreducible[c])]);
    let (scaled, _) = kinecal::linalg::unit_columns(&hi);
    let sv = kinecal::linalg::singular_values(&scaled);
    let (mx, mn) = (sv[0], sv[sv.len() - 1]);
    assert!(
        mn > 1e-8 * mx,
        "σmin/σmax of the irreducible columns {:.2e}",
        mn / mx
    );
}

#[test]
fn ideal_u_and_s_joints_leave_rank_43() {
    // docs/paper-robot.md: with UPS errors only in T01 and T67 the rank is 43.
    let m = load_robot("paper").unwrap();
    let (h, _) = analyse_poses(&m, &excitation_poses(&m).unwrap()).unwrap();
    let keep: Vec<usize> = (0..m.n_parameters())
        .filter(|&j| {
            let p = &m.parameters[j];
            p.limb() == 3 || p.is_offset() || p.name.contains(".T01.") || p.name.contains(".T67.")
        })
        .collect();
    let hk = nalgebra::DMatrix::from_fn(h.nrows(), keep.len(), |i, c| h[(i, keep[c])]);
    let (scaled, _) = kinecal::linalg::unit_columns(&hk);
    let live: Vec<usize> = (0..hk.ncols())
        .filter(|&c| hk.column(c).norm() > 1e-9)
        .collect();
    let hl = nalgebra::DMatrix::from_fn(h.nrows(), live.len(), |i, c| scaled[(i, live[c])]);
    let sv = kinecal::linalg::singular_values(&hl);
    let (rank, _) = kinecal::identification::identifiability::rank_by_gap(&sv, h.nrows());
    assert_eq!(rank, 43);
}
