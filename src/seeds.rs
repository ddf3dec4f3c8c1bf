//! Where every seed comes from. A run has one seed (`--seed`); everything random in it draws
//! from a generator seeded by [`derive`]`(seed, stream, index)`: the stream names what the
//! numbers are for (episode resets, exploration noise, a planner's candidates, DAgger's
//! mixing, a network's initialization …) and the index which one (episode, iteration, step).
//! Distinct (stream, index) pairs give unrelated generators, and a number depends only on
//! what it is for — never on the thread that draws it or on what was drawn before — so runs
//! give the same numbers on any thread count and a resumed run continues exactly.
//!
//! Where a generator per draw would cost too much (benchmark controls, one number per
//! rollout, step and component), [`uniform`] hashes the indices directly: counter-based noise
//! with the same property.
//!
//! The hash is SplitMix64's finalizer over the mixed triple. [`episode`] keeps the formula the
//! episode resets have used since the first measurements (the ADROIT expert's figures were
//! taken with it).

/// What a derived seed is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    /// The condition drawn by [`crate::env::Env::reset`].
    Condition,
    /// A stochastic policy's action noise in an episode (index: the episode).
    Exploration,
    /// DAgger's choice between expert and learner at each step (index: the episode).
    Mixture,
    /// A network's initialization.
    Init,
    /// The minibatch order of training iteration `index`.
    Training,
    /// Evaluation episodes (index: unused, 0).
    Evaluation,
    /// A planner's sampled candidates (index: the replan).
    Planner,
    /// MPC disturbances: pushes and sensor noise (index: 0 pushes, 1 noise).
    Disturbance,
    /// Parameter perturbations of a black-box estimator (finite differences, PoWER; index:
    /// the rollouts used before the batch).
    Perturbation,
    /// The run seed of a policy-gradient iteration's sampled episodes (index: the iteration);
    /// episode i of it is then seeded as every episode is ([`episode`]).
    Sampling,
}

impl Stream {
    fn tag(self) -> u64 {
        match self {
            Stream::Condition => 1,
            Stream::Exploration => 2,
            Stream::Mixture => 3,
            Stream::Init => 4,
            Stream::Training => 5,
            Stream::Evaluation => 6,
            Stream::Planner => 7,
            Stream::Disturbance => 8,
            Stream::Perturbation => 9,
            Stream::Sampling => 10,
        }
    }
}

/// SplitMix64's finalizer.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of `stream`'s generator number `index` in a run seeded `seed`.
pub fn derive(seed: u64, stream: Stream, index: u64) -> u64 {
    mix(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ mix(stream.tag().wrapping_mul(0xD134_2543_DE82_EF95) ^ index))
}

/// The reset seed of episode `index` of a run seeded `seed` (distinct, well-mixed seeds for
/// consecutive episodes).
pub fn episode(seed: u64, index: usize) -> u64 {
    mix(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(
        (index as u64)
            .wrapping_add(1)
            .wrapping_mul(0xBF58_476D_1CE4_E5B9),
    ))
}

/// A deterministic pseudo-random number in [-1, 1) from a seed and three indices (say rollout,
/// step, component): counter-based noise that depends only on its arguments, so rollouts are
/// reproducible whatever thread runs them. 52 bits of resolution.
pub fn uniform(seed: u64, a: u64, b: u64, c: u64) -> f64 {
    let z = mix(seed
        ^ a.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ b.wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ c.wrapping_mul(0x1656_67B1_9E37_79F9));
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// A ChaCha8 generator seeded by [`derive`].
pub fn rng(seed: u64, stream: Stream, index: u64) -> rand_chacha::ChaCha8Rng {
    rand::SeedableRng::seed_from_u64(derive(seed, stream, index))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_and_indices_give_distinct_seeds() {
        let mut seen = std::collections::HashSet::new();
        for stream in [Stream::Condition, Stream::Exploration, Stream::Mixture] {
            for index in 0..100 {
                assert!(seen.insert(derive(7, stream, index)));
            }
        }
        assert_ne!(derive(0, Stream::Init, 0), derive(1, Stream::Init, 0));
        assert_ne!(episode(0, 0), episode(0, 1));
    }

    #[test]
    fn uniform_is_in_range_and_centred() {
        let n = 20_000;
        let mut sum = 0.0;
        for i in 0..n {
            let u = uniform(3, i, 1, 2);
            assert!((-1.0..1.0).contains(&u));
            sum += u;
        }
        // Mean of U(-1, 1) over 20 000 draws: standard error 0.0041.
        assert!((sum / n as f64).abs() < 0.02);
        assert_eq!(uniform(3, 5, 1, 2), uniform(3, 5, 1, 2));
        assert_ne!(uniform(3, 0, 1, 2), uniform(3, 0, 2, 1));
        assert_ne!(uniform(3, 5, 1, 2), uniform(4, 5, 1, 2));
    }
}
