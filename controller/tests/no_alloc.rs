//! The hot path allocates nothing: a counting global allocator watches 10 000
//! evaluations of the per-tick model (FK, J, J̇q̇, H, C·q̇, G) and of the plant's ABA.

mod common;
use common::{baxter, vector};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts the allocations of the current thread, so tests running beside it don't count.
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

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

#[test]
fn the_per_tick_model_and_aba_allocate_nothing() {
    let chain = baxter();
    let aba = plant::aba::ArticulatedBodies::new(&chain);
    let mut seed = 7;
    let states: Vec<_> = (0..64)
        .map(|_| {
            (
                vector::<7>(&mut seed, 1.5),
                vector::<7>(&mut seed, 1.0),
                vector::<7>(&mut seed, 5.0),
            )
        })
        .collect();
    // The counter must see allocations at all, or the test proves nothing.
    assert!(allocations_during(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);

    let mut sink = 0.0;
    let n = allocations_during(|| {
        for k in 0..10_000 {
            let (q, qd, tau) = &states[k % states.len()];
            let terms = chain.terms(q, qd);
            let kin = &terms.kinematics;
            sink += chain.forward_kinematics(q).as_ref().real.w
                + terms.jacobian[(0, 0)]
                + terms.jdot_qd.lin.x
                + terms.mass_matrix[(0, 0)]
                + terms.coriolis[0]
                + terms.gravity[1]
                + kin.point_jacobian()[(3, 0)]
                + kin.point_jdot_qd(qd).lin.y
                + chain.dynamics(kin).inverse_dynamics(qd, tau)[0];
            sink += aba.forward_dynamics(q, qd, tau).unwrap()[0];
        }
    });
    std::hint::black_box(sink);
    assert_eq!(n, 0, "allocations in 10 000 model evaluations");
}
