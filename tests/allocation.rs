//! The hot path allocates nothing (issue 11): a counting global allocator
//! watches `Compensator::compensate_one` along a toolpath and
//! `forward_kinematics_into` on a warm state, both run on the calling
//! thread. It counts the allocations of the thread that makes them: the
//! test harness's own threads allocate at any moment (a global count
//! failed now and then in a full `cargo test`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use kinecal::compensation::{CompensationMethod, Compensator};
use kinecal::kinematics::{forward_kinematics, forward_kinematics_into, Geometry};
use kinecal::robot::builtin::load_robot;
use kinecal::study::simulation::{draw_truth, TruthSigmas};

struct Counting;

thread_local! {
    // const-initialised, no destructor: readable from the allocator at any time
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The allocations made so far on this thread.
fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn compensation_and_the_closure_allocate_nothing_per_pose() {
    let m = load_robot("paper").unwrap();
    let estimate = draw_truth(&m, &TruthSigmas::default(), 3);
    let comp = Compensator::new(&m, &estimate, CompensationMethod::Iterated).unwrap();
    // a raster toolpath of 0.5 mm steps, tool tilted 5°
    let path: Vec<kinecal::se3::Pose> =
        kinecal::plan::raster_toolpath(&m, 4, 100, 0.5, 10.0, 5.0, 5f64.to_radians())
            .into_iter()
            .map(|t| t.pose)
            .collect();
    let start = allocations();
    let mut work = comp.workspace();
    let mut out = vec![0.0; 6];
    assert!(
        allocations() > start,
        "the counter sees the workspace being made"
    );
    // the first poses size the workspace
    for p in &path[..3] {
        comp.compensate_one(p, "warm-up", &mut work, &mut out)
            .unwrap();
    }
    let before = allocations();
    for p in &path[3..] {
        comp.compensate_one(p, "toolpath", &mut work, &mut out)
            .unwrap();
    }
    let during = allocations() - before;
    assert_eq!(
        during,
        0,
        "{during} allocations over {} poses",
        path.len() - 3
    );
    // and the commands reach the target on the identified model (an
    // independent check: the allocating forward kinematics from home)
    let geom = Geometry::new(&m, &estimate).unwrap();
    let s = forward_kinematics(&geom, &out, None).unwrap();
    let e = kinecal::kinematics::pose_error(&s.measurement, path.last().unwrap());
    assert!(
        e.fixed_rows::<3>(0).norm() < 1e-6 && e.fixed_rows::<3>(3).norm() < 1e-9,
        "{e}"
    );

    // the closure in place on a warm state
    let mut state = s.clone();
    let mut c = out.clone();
    let before = allocations();
    for k in 0..100 {
        c[0] += 1e-3 * (k as f64).sin();
        forward_kinematics_into(&geom, &c, &mut state).unwrap();
    }
    assert_eq!(allocations() - before, 0);
}
