//! Coupling terms: accelerations added to a DMP's transformation system.

/// Something that adds an acceleration to a DMP given its position and velocity.
pub trait Coupling {
    /// Writes the coupling acceleration for position `y` and velocity `yd` to `out` (all dofs
    /// long).
    fn accel(&self, y: &[f64], yd: &[f64], out: &mut [f64]);
}

/// Point-obstacle avoidance (Hoffmann et al. 2009): `C = γ R ẏ θ exp(−β θ)` summed over the
/// obstacles, with θ the angle between ẏ and the direction to the obstacle and R the rotation by
/// +90° about `(o − y) × ẏ`, which turns the velocity away from the obstacle and fades once it is
/// behind. 2-D (dofs 2, rotation in the plane) and 3-D (dofs 3). Defaults γ = 1000, β = 20/π.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleAvoidance {
    /// Obstacle positions (each 2 or 3 values, as the DMP's dofs).
    pub obstacles: Vec<Vec<f64>>,
    /// Gain γ.
    pub gamma: f64,
    /// Angular decay β (1/rad).
    pub beta: f64,
}

impl ObstacleAvoidance {
    /// Avoidance of `obstacles` with the default gains.
    pub fn new(obstacles: Vec<Vec<f64>>) -> Self {
        ObstacleAvoidance {
            obstacles,
            gamma: 1000.0,
            beta: 20.0 / std::f64::consts::PI,
        }
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl Coupling for ObstacleAvoidance {
    fn accel(&self, y: &[f64], yd: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        let dim = y.len();
        if !(dim == 2 || dim == 3) {
            return;
        }
        let v3 = |v: &[f64]| [v[0], v[1], if dim == 3 { v[2] } else { 0.0 }];
        let vel = v3(yd);
        let speed = vel.iter().map(|v| v * v).sum::<f64>().sqrt();
        if speed < 1e-12 {
            return;
        }
        for o in &self.obstacles {
            if o.len() != dim {
                continue;
            }
            let rel = [
                o[0] - y[0],
                o[1] - y[1],
                if dim == 3 { o[2] - y[2] } else { 0.0 },
            ];
            let dist = rel.iter().map(|v| v * v).sum::<f64>().sqrt();
            if dist < 1e-12 {
                continue;
            }
            let cos = (rel[0] * vel[0] + rel[1] * vel[1] + rel[2] * vel[2]) / (dist * speed);
            let theta = cos.clamp(-1.0, 1.0).acos();
            let axis = cross(rel, vel);
            let norm = axis.iter().map(|v| v * v).sum::<f64>().sqrt();
            if norm < 1e-12 {
                continue;
            }
            let axis = [axis[0] / norm, axis[1] / norm, axis[2] / norm];
            let turned = cross(axis, vel);
            let scale = self.gamma * theta * (-self.beta * theta).exp();
            for d in 0..dim {
                out[d] += scale * turned[d];
            }
        }
    }
}
