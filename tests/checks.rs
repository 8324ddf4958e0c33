//! The default experiment against issue 9's figures, on its default truth
//! seed (the median over seeds 1..8 is in the README, `compare-methods --loops 3`).

use kinecal::report::experiment_json;
use kinecal::robot::builtin::load_robot;
use kinecal::study::compare::experiment_run;
use kinecal::study::experiment::{run_experiment, ExperimentSettings};

#[test]
fn the_default_calibration_holds_on_every_check_set_with_plausible_values() {
    let m = load_robot("paper").unwrap();
    let r = run_experiment(&m, &ExperimentSettings::default()).unwrap();
    assert_eq!(r.settings.method.name(), "map");
    let j = experiment_json(&m, &r);
    let checks = &j["checks"];
    let get = |set: &str, key: &str| checks[set][key].as_f64().unwrap();
    assert!(get("paper", "pos_max_mm") <= 0.006, "{checks}");
    assert!(get("paper", "ori_max_deg") <= 0.003, "{checks}");
    for set in ["tilt10", "tilt30", "wide", "high", "random"] {
        assert!(get(set, "pos_max_mm") <= 0.02, "{set}: {checks}");
        assert!(get(set, "ori_max_deg") <= 0.005, "{set}: {checks}");
        assert!(checks[set].get("unreachable").is_none(), "{set}");
    }
    // the JSON keys of Table 6 stay
    assert_eq!(j["after"]["pos_max_mm"], j["checks"]["paper"]["pos_max_mm"]);
    let run = experiment_run(&m, &r);
    assert!(
        run.value_ratio_mm <= 3.0 && run.value_ratio_deg <= 3.0,
        "{run:?}"
    );
    // the pose study falls with the number of poses
    let ps = &r.pose_study;
    assert!(ps.len() >= 4);
    assert!(ps.last().unwrap().1.pos_max_mm < ps[0].1.pos_max_mm);
}
