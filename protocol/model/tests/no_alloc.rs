//! The hot path allocates nothing: a counting global allocator watches 10 000
//! evaluations of the per-tick model (FK, J, J̇q̇, H, C·q̇, G, RNEA).

mod common;
use common::{baxter, vector};
#[global_allocator]
static GLOBAL: test_support::alloc::Counting = test_support::alloc::Counting;

#[test]
fn the_per_tick_model_allocates_nothing() {
    let chain = baxter();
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
    let mut sink = 0.0;
    let ((), n) = test_support::alloc::count(|| {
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
        }
    });
    std::hint::black_box(sink);
    assert_eq!(n, 0, "allocations in 10 000 model evaluations");
}
