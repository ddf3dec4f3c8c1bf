//! The low-dimensional control spaces the ADROIT experts search (hand synergies): every arm and
//! wrist actuator keeps its own parameter, one parameter closes all four fingers together
//! (flexion joints 2, 1, 0 of index, middle, ring and little finger), one sets the thumb's
//! opposition (THJ4, THJ3) and one its flexion (THJ2, THJ1, THJ0); the ab/adduction joints
//! and the little finger's metacarpal stay at the middle of their ranges. Parameters are
//! normalized actions in [−1, 1]. Relocate searches 11 parameters instead of 30, door 9
//! instead of 28, hammer 7 instead of 26.

use super::{Adroit, AdroitKind};
use crate::control::sampling::ControlSpace;
use crate::sim::SimError;
use crate::task::Task;

const FINGERS: [&str; 12] = [
    "A_FFJ2", "A_FFJ1", "A_FFJ0", "A_MFJ2", "A_MFJ1", "A_MFJ0", "A_RFJ2", "A_RFJ1", "A_RFJ0",
    "A_LFJ2", "A_LFJ1", "A_LFJ0",
];
const THUMB_OPPOSITION: [&str; 2] = ["A_THJ4", "A_THJ3"];
const THUMB_FLEXION: [&str; 3] = ["A_THJ2", "A_THJ1", "A_THJ0"];

/// Names of the arm and wrist actuators of each task (each its own parameter).
fn arm(kind: AdroitKind) -> &'static [&'static str] {
    match kind {
        AdroitKind::Relocate => &[
            "A_ARTx", "A_ARTy", "A_ARTz", "A_ARRx", "A_ARRy", "A_ARRz", "A_WRJ1", "A_WRJ0",
        ],
        AdroitKind::Door => &["A_ARTz", "A_ARRx", "A_ARRy", "A_ARRz", "A_WRJ1", "A_WRJ0"],
        AdroitKind::Hammer => &["A_ARRx", "A_ARRy", "A_WRJ1", "A_WRJ0"],
        AdroitKind::Pen => &["A_WRJ1", "A_WRJ0"],
    }
}

/// Every actuator its own parameter, in normalized actions.
pub fn full_space(task: &Adroit) -> ControlSpace {
    let groups = (0..task.action_map().mid.len()).map(|j| vec![j]).collect();
    grouped_space(task, groups)
}

/// The synergy space of `task` (see the module docs). Errors: a model without one of the
/// named actuators.
pub fn synergy_space(task: &Adroit) -> Result<ControlSpace, SimError> {
    let model = task.model();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for name in arm(task.kind()) {
        groups.push(vec![model.actuator_id(name)?]);
    }
    for group in [&FINGERS[..], &THUMB_OPPOSITION[..], &THUMB_FLEXION[..]] {
        groups.push(
            group
                .iter()
                .map(|n| model.actuator_id(n))
                .collect::<Result<_, _>>()?,
        );
    }
    Ok(grouped_space(task, groups))
}

/// One normalized-action parameter per group of actuators (a parameter z moves every
/// actuator of its group to `mid + z·half_range`); actuators in no group stay at `mid`.
fn grouped_space(task: &Adroit, groups: Vec<Vec<usize>>) -> ControlSpace {
    let map = task.action_map();
    let nu = map.mid.len();
    let dim = groups.len();
    let mut basis = vec![0.0; nu * dim];
    for (k, group) in groups.iter().enumerate() {
        for &j in group {
            basis[j * dim + k] = map.half_range[j];
        }
    }
    ControlSpace {
        dim,
        offset: map.mid.clone(),
        basis,
        lo: vec![-1.0; dim],
        hi: vec![1.0; dim],
        ctrl_lo: map
            .mid
            .iter()
            .zip(&map.half_range)
            .map(|(m, h)| m - h)
            .collect(),
        ctrl_hi: map
            .mid
            .iter()
            .zip(&map.half_range)
            .map(|(m, h)| m + h)
            .collect(),
    }
}
