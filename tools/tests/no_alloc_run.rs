//! Zero allocations over all control steps of a full 20 s paper run: a counting global
//! allocator watches the whole loop (sensor, control step, logging into a preallocated
//! log, plant integration).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts allocations of the current thread only, so tests beside it don't count.
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_full_paper_run_allocates_nothing_in_the_loop() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/scenarios/paper.toml");
    let mut s = controller::scenario::Scenario::load(&path).unwrap();
    s.scenario.plant.mismatch.noise_q_std = 1e-4; // exercise the sensor's noise path too
    s.scenario.plant.mismatch.delay_ticks = 1;
    let chain = s.chain::<7>().unwrap();
    let mut controller =
        controller::step::Controller::new(chain.clone(), s.settings(&chain).unwrap());
    let mut arm = plant::arm::SimulatedArm::<7>::from_scenario(&s).unwrap();
    let period = s.control_period();
    let ticks = (s.duration() / period).round() as usize + 1;
    let mut log = tools::closed_loop::RunLog {
        joints: s.chain.joint_names.clone(),
        limits: chain.limits().to_vec(),
        period,
        samples: Vec::with_capacity(ticks),
        fault: None,
    };
    assert!(
        ALLOCATIONS.with(Cell::get) > 0,
        "the counter sees the set-up's allocations"
    );
    let before = ALLOCATIONS.with(Cell::get);
    tools::closed_loop::closed_loop(&mut controller, &mut arm, period, ticks, &mut log).unwrap();
    let during = ALLOCATIONS.with(Cell::get) - before;
    assert_eq!(log.samples.len(), 4001);
    assert!(log.fault.is_none());
    assert_eq!(
        during,
        0,
        "allocations during {} control steps",
        log.samples.len()
    );
}
