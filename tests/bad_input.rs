//! Every bad input class is refused with an error that names the file, line
//! and column (or the field), never a panic and never a silent guess.

use kinecal::io::{parse_commands, parse_measurements, parse_parameters, parse_poses, write_new};
use kinecal::robot::{builtin::load_robot, Description};

const POSES_HEADER: &str = "pose,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg\n";

fn poses_err(body: &str) -> String {
    let m = load_robot("paper").unwrap();
    parse_poses(
        &format!("{POSES_HEADER}{body}"),
        "p.csv",
        &m.reference_pose(),
    )
    .unwrap_err()
    .to_string()
}

#[test]
fn poses_file_reads_with_comments_blank_lines_and_any_column_order() {
    let m = load_robot("paper").unwrap();
    let text = "# plan\n\nz_mm,pose,x_mm,y_mm,rx_deg,ry_deg,rz_deg\n10,a,100,-20,0,0,0\n";
    let p = parse_poses(text, "p.csv", &m.reference_pose()).unwrap();
    assert_eq!(
        p[0].pose.translation.vector,
        nalgebra::Vector3::new(100.0, -20.0, 10.0)
    );
}

#[test]
fn unknown_column() {
    let m = load_robot("paper").unwrap();
    let e = parse_poses(
        "pose,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg,w\n",
        "p.csv",
        &m.reference_pose(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("p.csv:1") && e.contains("'w'") && e.contains("unknown column"),
        "{e}"
    );
}

#[test]
fn missing_column() {
    let m = load_robot("paper").unwrap();
    let e = parse_poses(
        "pose,x_mm,y_mm,rx_deg,ry_deg,rz_deg\na,1,2,0,0,0\n",
        "p.csv",
        &m.reference_pose(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("p.csv:1") && e.contains("'z_mm'") && e.contains("missing"),
        "{e}"
    );
}

#[test]
fn text_in_a_number() {
    let e = poses_err("a,100,abc,0,0,0,0\n");
    assert!(
        e.contains("p.csv:2") && e.contains("'y_mm'") && e.contains("not a number"),
        "{e}"
    );
}

#[test]
fn nan_and_infinity() {
    for v in ["NaN", "inf", "-infinity"] {
        let e = poses_err(&format!("a,100,{v},0,0,0,0\n"));
        assert!(
            e.contains("p.csv:2") && e.contains("'y_mm'") && e.contains("not finite"),
            "{v}: {e}"
        );
    }
}

#[test]
fn truncated_last_line() {
    let e = poses_err("a,100,20,0,0,0,0\nb,100,2");
    assert!(e.contains("p.csv:3") && e.contains("truncated"), "{e}");
}

#[test]
fn duplicate_pose_and_duplicate_pose_rep() {
    let e = poses_err("a,100,20,0,0,0,0\na,100,20,0,0,0,0\n");
    assert!(e.contains("p.csv:3") && e.contains("duplicate"), "{e}");
    let m = load_robot("paper").unwrap();
    let row = "a,1,828,828,828,0,0,0,80,0,0,0,-60,0,0,60,0\n";
    let text = format!(
        "{}\n{row}{row}",
        kinecal::io::measurement_columns(&m).join(",")
    );
    let e = parse_measurements(&m, &text, "m.csv")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("m.csv:3") && e.contains("duplicate (pose, rep)"),
        "{e}"
    );
}

#[test]
fn empty_file_and_header_only() {
    let m = load_robot("paper").unwrap();
    let e = parse_poses("", "p.csv", &m.reference_pose())
        .unwrap_err()
        .to_string();
    assert!(e.contains("p.csv") && e.contains("empty"), "{e}");
    let e = parse_poses("# only a comment\n", "p.csv", &m.reference_pose())
        .unwrap_err()
        .to_string();
    assert!(e.contains("empty"), "{e}");
    let e = parse_poses(POSES_HEADER, "p.csv", &m.reference_pose())
        .unwrap_err()
        .to_string();
    assert!(e.contains("no data rows"), "{e}");
}

#[test]
fn metres_where_millimetres_are_expected() {
    let e = poses_err("a,0.1,0.2,0.05,0,0,0\nb,-0.25,0.25,-0.06,0,0,0\n");
    assert!(e.contains("metres"), "{e}");
    let m = load_robot("paper").unwrap();
    let e = parse_commands(
        &m,
        "pose,l1_mm,l2_mm,l3_mm,th4_deg,th5_deg,th6_deg\na,0.83,0.83,0.83,0,0,0\n",
        "c.csv",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("c.csv") && e.contains("metres") && e.contains("l1_mm"),
        "{e}"
    );
}

#[test]
fn lost_reflector_drops_the_pose_with_a_warning() {
    let m = load_robot("paper").unwrap();
    let good = "a,1,828,828,828,0,0,0,80,0,0,0,-60,0,0,60,0\n";
    let lost = "b,1,828,828,828,0,0,0,80,0,0,,,,0,60,0\n";
    let text = format!(
        "{}\n{good}{lost}",
        kinecal::io::measurement_columns(&m).join(",")
    );
    let data = parse_measurements(&m, &text, "m.csv").unwrap();
    assert_eq!(data.rows.len(), 1);
    assert_eq!(data.rows[0].id, "a");
    assert!(
        data.warnings[0].contains("'b'")
            && data.warnings[0].contains("m2")
            && data.warnings[0].contains("m.csv:3"),
        "{:?}",
        data.warnings
    );
    // a partly empty point is an error, not a lost reflector
    let partial = "c,1,828,828,828,0,0,0,80,0,0,0,,0,0,60,0\n";
    let text = format!(
        "{}\n{good}{partial}",
        kinecal::io::measurement_columns(&m).join(",")
    );
    let e = parse_measurements(&m, &text, "m.csv")
        .unwrap_err()
        .to_string();
    assert!(e.contains("m.csv:3") && e.contains("m2y_mm"), "{e}");
}

#[test]
fn bad_parameter_files() {
    let m = load_robot("paper").unwrap();
    let e = parse_parameters(
        &m,
        "robot = \"paper\"\n[values]\n\"L9.off\" = 1.0\n",
        "t.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("t.toml") && e.contains("L9.off"), "{e}");
    let e = parse_parameters(
        &m,
        "robot = \"paper\"\n[values]\n\"L1.off_l1\" = 1.0\n",
        "t.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("lacks") && e.contains("L2.off_l2"), "{e}");
    let e = parse_parameters(&m, "robot = \"6r\"\n[values]\n", "t.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("'6r'"), "{e}");
    let e = parse_parameters(
        &m,
        "robot = \"paper\"\n[values]\n\"L1.off_l1\" = nan\n",
        "t.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("not finite"), "{e}");
}

#[test]
fn output_is_never_overwritten_without_force() {
    let dir = std::env::temp_dir().join(format!("kinecal-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("out.csv");
    std::fs::write(&path, "precious").unwrap();
    let e = write_new(&path, "new", false).unwrap_err().to_string();
    assert!(e.contains("exists") && e.contains("kept"), "{e}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "precious");
    write_new(&path, "new", true).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn paper_description() -> Description {
    kinecal::robot::builtin::builtin_description("paper").unwrap()
}

#[test]
fn description_missing_field_is_named() {
    let text = kinecal::robot::builtin::BUILTINS[0]
        .1
        .replacen("kind = \"revolute\"\n", "", 1);
    let e = Description::from_toml(&text, "r.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("r.toml") && e.contains("kind"), "{e}");
}

#[test]
fn description_non_orthonormal_rotation_is_named() {
    let mut d = paper_description();
    d.limbs[1].joints[2].frame.x = [1.0, 0.1, 0.0];
    let e = d.build().unwrap_err().to_string();
    assert!(
        e.contains("limbs[1] (L2).joints[2] (l2).frame.x") && e.contains("unit"),
        "{e}"
    );
    let mut d = paper_description();
    d.limbs[0].joints[0].frame.z = d.limbs[0].joints[0].frame.x;
    let e = d.build().unwrap_err().to_string();
    assert!(
        e.contains("joints[0] (u1a).frame") && e.contains("orthogonal"),
        "{e}"
    );
}

#[test]
fn description_zero_joint_axis_is_named() {
    let mut d = paper_description();
    d.limbs[3].joints[4].frame.z = [0.0, 0.0, 0.0];
    let e = d.build().unwrap_err().to_string();
    assert!(e.contains("(th5).frame.z"), "{e}");
}

#[test]
fn parallel_mechanism_whose_limbs_do_not_fix_the_platform() {
    // drop one UPS limb: five wrenches cannot fix the platform
    let mut d = paper_description();
    d.limbs.remove(2);
    let e = d.build().unwrap_err().to_string();
    assert!(e.contains("limbs") && e.contains("5 wrenches"), "{e}");
    // make a UPS leg passive: no actuation wrench would remain... and no actuator to command
    let mut d = paper_description();
    d.limbs[0].joints[2].actuated = false;
    let e = d.build().unwrap_err().to_string();
    assert!(e.contains("limbs") && e.contains("wrenches"), "{e}");
}

#[test]
fn unknown_robot_name_is_refused() {
    let e = load_robot("puma").unwrap_err().to_string();
    assert!(e.contains("robot") && e.contains("paper"), "{e}");
}

#[test]
fn names_that_would_break_files_are_refused() {
    let mut d = paper_description();
    d.limbs[1].joints[2].name = "l1".into(); // two actuated joints named l1: two l1_mm columns
    let e = d.build().unwrap_err().to_string();
    assert!(
        e.contains("(l1).name") && e.contains("unique across the robot"),
        "{e}"
    );
    let mut d = paper_description();
    d.limbs[3].joints[3].name = "th\"4".into();
    let e = d.build().unwrap_err().to_string();
    assert!(e.contains("names are"), "{e}");
}

#[test]
fn a_byte_order_mark_is_not_part_of_the_header() {
    let m = load_robot("paper").unwrap();
    let text = format!("\u{feff}{POSES_HEADER}a,10,20,30,0,0,0\n");
    let p = parse_poses(&text, "p.csv", &m.reference_pose()).unwrap();
    assert_eq!(p[0].id, "a");
}
