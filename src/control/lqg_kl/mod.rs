//! The KL-constrained LQG step of guided policy search: under fitted linear-Gaussian dynamics
//! and a quadratic cost, the linear-Gaussian controller p that minimizes the expected cost
//! while staying within a KL divergence ε of a reference controller p̄ (the previous one, or
//! a policy's linearization).
//!
//! Levine & Abbeel, NIPS 2014, §3; the dual search and the surrogate as in cbfinn/gps's
//! `traj_opt_lqr_python` (facts: ../shared/specs/gps_plato.md §3).
//!
//! ```text
//! min_p E_p[Σ ℓ(x_t, u_t)]   s.t.  Σ_t E_p(x_t)[ KL(p(u_t|x_t) ‖ p̄(u_t|x_t)) ] ≤ ε
//! for a fixed η the Lagrangian is max-entropy LQG with the surrogate cost ℓ/η − log p̄(u|x):
//!   P̄ = Σ̄⁻¹,  M̄ = [[K̄ᵀP̄K̄, −K̄ᵀP̄], [−P̄K̄, P̄]],  v̄ = [K̄ᵀP̄k̄; −P̄k̄]
//!   C̃_t = C_t/η + M̄_t,  c̃_t = c_t/η + v̄_t
//! computed relative to p̄: u = K̄x + k̄ + v, w = [x; v], z = T w + s with T = [[I, 0], [K̄, I]],
//!   s = [0; k̄]; then −log p̄ = ½ vᵀP̄v + const and, per step,
//!   C_w = TᵀC T/η + [[0, 0], [0, P̄]],  c_w = Tᵀ(C s + c)/η,  G = F T,  g = F s + f
//!   (the same Lagrangian; at η → ∞ every V is exactly 0, where the absolute form above leaves
//!   the rounding of K̄ᵀP̄K̄ − K̄ᵀP̄K̄ to grow through an unstable closed loop)
//! backward (V_T = 0):  Q_ww = C_w + Gᵀ V_xx G,  q_w = c_w + Gᵀ (V_x + V_xx g)
//!   K_v = −Q_vv⁻¹ Q_vx,  k_v = −Q_vv⁻¹ q_v,  Σ = Q_vv⁻¹,  V_xx = Q_xx + Q_xv K_v,
//!   V_x = q_x + Q_xv k_v;  K = K̄ + K_v,  k = k̄ + k_v
//!   (Q_vv not positive definite: the pass restarts with η + δ, δ = 1e-4 doubling; an error
//!   at η ≥ 1e16)
//! forward:  μ_z = [μ_x; K μ_x + k],  Σ_z = [[Σ_x, Σ_x Kᵀ], [K Σ_x, K Σ_x Kᵀ + Σ]],
//!   μ_x' = F μ_z + f,  Σ_x' = F Σ_z Fᵀ + W
//! KL_t = ½ [tr(P̄Σ) − du + log|Σ̄| − log|Σ| + (ΔK μ_x + Δk)ᵀ P̄ (ΔK μ_x + Δk) + tr(ΔKᵀ P̄ ΔK Σ_x)]
//!   (ΔK = K − K̄, Δk = k − k̄; clamped at 0), summed over t
//! dual: η in [1e-8, 1e16]; KL < ε·0.9: η_max = η, η = max(√(η_min η_max), η_max / 10);
//!   KL > ε·1.1: η_min = η, η = min(√(η_min η_max), 10 η_min); at most 50 passes
//! ```
//!
//! Controllers come in and go out as the one type
//! [`crate::control::tvlg::LinearGaussianController`] (in its affine form: the maths above is
//! on x = [qpos; qvel; act], so nq = nv).
//!
//! One concept per file: `error.rs` ([`LqgKlError`]), `affine.rs` (the step's working matrices,
//! converted exactly at its boundary),
//! `cost.rs` ([`QuadraticCost`], [`quadratize_samples`], [`add_limit_penalty`]), `settings.rs`
//! ([`LqgKlSettings`], [`LqgKlStatus`], [`LqgKlOutcome`]), `forward.rs` ([`forward`],
//! [`expected_cost`], [`kl_divergence`]), `backward.rs` ([`backward`]), `step.rs` ([`step`],
//! [`step_multiplier`]) and `init.rs` ([`lqr`], under GPS's starting controllers).

mod affine;
mod backward;
mod cost;
mod error;
mod forward;
mod init;
mod settings;
mod step;

pub use backward::backward;
pub use cost::{QuadraticCost, add_limit_penalty, quadratize_samples};
pub use error::LqgKlError;
pub use forward::{Marginals, closed_loop_radius, expected_cost, forward, kl_divergence};
pub use init::lqr;
pub use settings::{LqgKlOutcome, LqgKlSettings, LqgKlStatus};
pub use step::{step, step_multiplier};
