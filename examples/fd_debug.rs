use kinecal::error_model::pose_error_jacobian;
use kinecal::kinematics::{forward_kinematics, inverse_kinematics, pose_error, Geometry};
use kinecal::plan::identification_plan;
use kinecal::robot::builtin::load_robot;
use kinecal::simulation::{draw_truth, TruthSigmas};
fn main() {
    let m = load_robot("paper").unwrap();
    let scale: f64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let errors = draw_truth(&m, &TruthSigmas::default().scaled(scale), 11);
    let nominal = Geometry::nominal(&m);
    let geom = Geometry::new(&m, &errors).unwrap();
    for p in identification_plan(&m).iter() {
    let (cmd, _) = inverse_kinematics(&nominal, &p.pose, None, &p.id).unwrap();
    let s = forward_kinematics(&geom, &cmd, None).unwrap();
    let b = pose_error_jacobian(&geom, &s, &p.pose).unwrap();
    for j in 0..m.n_parameters() {
        let h: f64 = std::env::var("H").map(|s| s.parse().unwrap()).unwrap_or(1e-5);
        let mut e = errors.clone();
        e[j] += h;
        let sp = forward_kinematics(&Geometry::new(&m, &e).unwrap(), &cmd, Some(&s)).unwrap();
        e[j] -= 2.0 * h;
        let sm = forward_kinematics(&Geometry::new(&m, &e).unwrap(), &cmd, Some(&s)).unwrap();
        let d = (pose_error(&sp.measurement, &p.pose) - pose_error(&sm.measurement, &p.pose)) / (2.0 * h);
        let dev = (b.column(j) - d).amax();
        if dev > 1e-6 * b.column(j).norm() && b.column(j).norm() > 1e-5 {
            println!("{} {} dev {:.3e} norm {:.3e}\n an {:?}\n fd {:?}", p.id, m.parameters[j].name, dev, b.column(j).norm(), b.column(j).as_slice(), d.as_slice());
        }
    }
}}
