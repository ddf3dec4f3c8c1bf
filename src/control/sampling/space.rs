//! [`ControlSpace`]: the space the planner searches, `ctrl = clamp(offset + basis · z)`.

/// The space the planner searches: controls are `ctrl = clamp(offset + basis · z)` for a
/// parameter vector `z` (dim) within its bounds. The identity space (`z` = ctrl) searches every
/// actuator independently; a low-dimensional space (synergies: one parameter closing all
/// fingers together) makes sampling far more efficient on a hand.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlSpace {
    /// Parameters.
    pub dim: usize,
    /// Control at z = 0 (nu).
    pub offset: Vec<f64>,
    /// nu × dim, row-major: d ctrl / d z.
    pub basis: Vec<f64>,
    /// Lower parameter bounds (dim).
    pub lo: Vec<f64>,
    /// Upper parameter bounds (dim).
    pub hi: Vec<f64>,
    /// Lower control bounds (nu); controls are clamped into them.
    pub ctrl_lo: Vec<f64>,
    /// Upper control bounds (nu).
    pub ctrl_hi: Vec<f64>,
}

impl ControlSpace {
    /// The identity space over the control bounds.
    pub fn identity(ctrl_lo: &[f64], ctrl_hi: &[f64]) -> ControlSpace {
        let nu = ctrl_lo.len();
        let mut basis = vec![0.0; nu * nu];
        for j in 0..nu {
            basis[j * nu + j] = 1.0;
        }
        ControlSpace {
            dim: nu,
            offset: vec![0.0; nu],
            basis,
            lo: ctrl_lo.to_vec(),
            hi: ctrl_hi.to_vec(),
            ctrl_lo: ctrl_lo.to_vec(),
            ctrl_hi: ctrl_hi.to_vec(),
        }
    }

    /// Number of controls.
    pub fn nu(&self) -> usize {
        self.offset.len()
    }

    /// Writes the controls (nu) of parameters `z` (dim).
    pub fn to_ctrl(&self, z: &[f64], ctrl: &mut [f64]) {
        for (j, c) in ctrl.iter_mut().enumerate() {
            let row = &self.basis[j * self.dim..(j + 1) * self.dim];
            let v = self.offset[j] + row.iter().zip(z).map(|(b, z)| b * z).sum::<f64>();
            *c = v.clamp(self.ctrl_lo[j], self.ctrl_hi[j]);
        }
    }

    /// The parameters (dim) whose controls come closest to `ctrl` (nu), clamped to the
    /// parameter bounds: per parameter, the least-squares fit over the actuators it moves
    /// (exact for spaces whose parameters move disjoint sets of actuators, as the identity and
    /// synergy spaces do).
    pub fn fit(&self, ctrl: &[f64], z: &mut [f64]) {
        for (k, zk) in z.iter_mut().enumerate() {
            let (mut num, mut den) = (0.0, 0.0);
            for (j, (c, offset)) in ctrl.iter().zip(&self.offset).enumerate() {
                let b = self.basis[j * self.dim + k];
                num += b * (c - offset);
                den += b * b;
            }
            *zk = if den > 0.0 { num / den } else { 0.0 }.clamp(self.lo[k], self.hi[k]);
        }
    }

    /// Checks the lengths and bounds. Errors: a [`crate::settings::SettingError`] describing
    /// the first mismatch.
    pub fn validate(&self) -> Result<(), crate::settings::SettingError> {
        let bad = |value: String, expected: &str| {
            Err(crate::settings::SettingError::new(
                "control space",
                value,
                expected,
            ))
        };
        let nu = self.nu();
        if self.basis.len() != nu * self.dim
            || self.lo.len() != self.dim
            || self.hi.len() != self.dim
            || self.ctrl_lo.len() != nu
            || self.ctrl_hi.len() != nu
        {
            return bad(
                format!(
                    "dim {}, nu {nu}, basis {}, bounds {}/{}, ctrl bounds {}/{}",
                    self.dim,
                    self.basis.len(),
                    self.lo.len(),
                    self.hi.len(),
                    self.ctrl_lo.len(),
                    self.ctrl_hi.len()
                ),
                "lengths must agree: basis nu × dim, bounds dim, ctrl bounds nu",
            );
        }
        if self
            .lo
            .iter()
            .zip(&self.hi)
            .any(|(l, h)| l.is_nan() || h.is_nan() || l > h)
        {
            return bad(
                format!("lo {:?}, hi {:?}", self.lo, self.hi),
                "every lower bound must be at most its upper bound",
            );
        }
        Ok(())
    }
}
