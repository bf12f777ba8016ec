//! The mismatch draws: each draw's values come from a generator seeded by (seed, draw
//! index) alone, so a draw is the same whatever else runs, on whichever thread, and every
//! law and gain point faces the identical draws.

use crate::sweep::config::{MismatchDistributions, Spread, WholeSpread};
use rand_pcg::Pcg64Mcg;
use rand_pcg::rand_core::{Rng, SeedableRng};
use scenario::MismatchConfig;

/// SplitMix64's finaliser: spreads (seed, index) over the generator's seed space.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform number in [0, 1).
fn unit(rng: &mut Pcg64Mcg) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

fn sample(rng: &mut Pcg64Mcg, spread: Option<Spread>, off: f64) -> f64 {
    // Every key takes one number from the generator, drawn or not, so that changing one
    // key's spread leaves the others' values alone.
    let u = unit(rng);
    match spread {
        None => off,
        Some(Spread::Fixed(v)) => v,
        Some(Spread::Uniform([low, high])) => low + u * (high - low),
    }
}

/// Draw `index` of the distributions `d` under `seed`: the `[plant.mismatch]` it runs.
#[must_use]
pub fn draw(d: &MismatchDistributions, seed: u64, index: usize) -> MismatchConfig {
    let mut rng = Pcg64Mcg::seed_from_u64(mix(seed ^ mix(index as u64)));
    let off = MismatchConfig::default();
    let joint_losses = unit(&mut rng) < d.joint_losses;
    let mass_scale = sample(&mut rng, d.mass_scale, off.mass_scale);
    let inertia_scale = sample(&mut rng, d.inertia_scale, off.inertia_scale);
    let payload_mass = sample(&mut rng, d.payload_mass, off.payload_mass);
    let noise_q_std = sample(&mut rng, d.noise_q_std, off.noise_q_std);
    let noise_qd_std = sample(&mut rng, d.noise_qd_std, off.noise_qd_std);
    let u = unit(&mut rng);
    let delay_ticks = match d.delay_ticks {
        None => off.delay_ticks,
        Some(WholeSpread::Fixed(v)) => v,
        Some(WholeSpread::Uniform([low, high])) => {
            let n = (high - low + 1) as f64;
            low + ((u * n) as usize).min(high - low)
        }
    };
    MismatchConfig {
        joint_losses,
        mass_scale,
        inertia_scale,
        payload_mass,
        payload_com: d.payload_com,
        noise_q_std,
        noise_qd_std,
        noise_seed: rng.next_u64(),
        delay_ticks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn declared() -> MismatchDistributions {
        MismatchDistributions {
            joint_losses: 0.5,
            mass_scale: Some(Spread::Uniform([0.9, 1.1])),
            inertia_scale: None,
            payload_mass: Some(Spread::Fixed(0.5)),
            payload_com: [0.0, 0.0, 0.05],
            noise_q_std: None,
            noise_qd_std: None,
            delay_ticks: Some(WholeSpread::Uniform([0, 2])),
        }
    }

    #[test]
    fn draws_are_seeded_by_seed_and_index_and_stay_in_their_ranges() {
        let d = declared();
        assert_eq!(draw(&d, 7, 3), draw(&d, 7, 3));
        assert_ne!(draw(&d, 7, 3), draw(&d, 7, 4));
        assert_ne!(draw(&d, 7, 3), draw(&d, 8, 3));
        let all: Vec<_> = (0..200).map(|i| draw(&d, 1, i)).collect();
        assert!(all.iter().all(|m| (0.9..=1.1).contains(&m.mass_scale)));
        assert!(
            all.iter()
                .all(|m| m.inertia_scale == 1.0 && m.payload_mass == 0.5)
        );
        for delay in 0..=2 {
            assert!(all.iter().any(|m| m.delay_ticks == delay));
        }
        assert!(all.iter().all(|m| m.delay_ticks <= 2));
        assert!(all.iter().any(|m| m.joint_losses) && all.iter().any(|m| !m.joint_losses));
    }
}
