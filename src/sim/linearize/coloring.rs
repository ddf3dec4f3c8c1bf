//! Column grouping of the finite-difference sweep over independent kinematic trees.
//!
//! The mass matrix is block-diagonal over kinematic trees (the bodies under one child of the
//! world) and every force acts within the trees its Jacobian touches. Trees that no
//! constraint row, actuator moment or tendon joins at a knot therefore do not affect each
//! other's next state: perturbing one dof of each group of joined trees (an "island") in the
//! same run gives one column per island from that run (Curtis, Powell & Reid's column
//! grouping for sparse Jacobians, with the sparsity read from the engine at each knot). ADROIT
//! relocate with the hand away from the ball: the hand's 30 dofs and the ball's 6 are two
//! islands, and 30 runs give the 36 position columns (and 30 the 36 velocity columns).

use mujoco_sys as ffi;

use crate::sim::data::Data;
use crate::sim::model::Model;

/// The islands of one knot and the runs ("colors") that cover their dofs. Buffers are sized
/// by [`TreeColoring::new`]; a knot allocates nothing.
#[derive(Debug, Clone)]
pub(crate) struct TreeColoring {
    /// Whether the model allows grouping at all (see `apx_trees_separable`).
    separable: bool,
    /// Tree index (0..ntree) of each dof.
    tree_of_dof: Vec<i32>,
    /// Union-find forest over trees.
    parent: Vec<i32>,
    /// Island of each tree's union-find root (scratch, `usize::MAX` while unassigned).
    island_of_root: Vec<usize>,
    /// Island of each dof.
    island_of_dof: Vec<usize>,
    /// The dofs of island i, ascending, are `island_dofs[island_start[i]..island_start[i + 1]]`.
    island_dofs: Vec<usize>,
    island_start: Vec<usize>,
    islands: usize,
    colors: usize,
}

impl TreeColoring {
    /// The trees of `model`, no island joined yet (call [`TreeColoring::begin`]).
    pub fn new(model: &Model) -> TreeColoring {
        let nv = model.nv();
        let mut roots = vec![0i32; nv];
        // SAFETY: `roots` has nv entries, which apx_dof_roots writes; it reads the model only.
        unsafe { ffi::apx_dof_roots(model.raw(), roots.as_mut_ptr()) };
        // Compact root body ids into 0..ntree, in order of first appearance.
        let mut seen: Vec<i32> = Vec::new();
        let tree_of_dof: Vec<i32> = roots
            .iter()
            .map(|root| match seen.iter().position(|r| r == root) {
                Some(t) => t as i32,
                None => {
                    seen.push(*root);
                    (seen.len() - 1) as i32
                }
            })
            .collect();
        let ntree = seen.len();
        // SAFETY: reads two size fields of the model.
        let separable = unsafe { ffi::apx_trees_separable(model.raw()) } != 0;
        TreeColoring {
            separable: separable && ntree > 1,
            tree_of_dof,
            parent: (0..ntree as i32).collect(),
            island_of_root: vec![usize::MAX; ntree],
            island_of_dof: vec![0; nv],
            island_dofs: vec![0; nv],
            island_start: vec![0; ntree + 1],
            islands: 1,
            colors: nv,
        }
    }

    /// Whether grouping can ever apply to this model (more than one tree, no flexes or
    /// plugins).
    pub fn possible(&self) -> bool {
        self.separable
    }

    /// Starts a knot: every tree its own island.
    pub fn begin(&mut self) {
        for (t, p) in self.parent.iter_mut().enumerate() {
            *p = t as i32;
        }
    }

    /// Joins the trees that `data`'s current stage results couple (call after each forward
    /// pass of the unperturbed run).
    pub fn join(&mut self, model: &Model, data: &Data) {
        // SAFETY: `tree_of_dof` has nv entries with values below ntree = parent.len(), as the
        // shim requires; it reads the model and data only and writes `parent`.
        unsafe {
            ffi::apx_join_coupled_trees(
                model.raw(),
                data.raw(),
                self.tree_of_dof.as_ptr(),
                self.parent.as_mut_ptr(),
            )
        };
    }

    fn find(&mut self, mut t: usize) -> usize {
        while self.parent[t] as usize != t {
            let grand = self.parent[self.parent[t] as usize];
            self.parent[t] = grand;
            t = grand as usize;
        }
        t
    }

    /// Ends a knot: numbers the islands (in order of their lowest dof) and the colors. Returns
    /// whether there is more than one island (otherwise every column has its own run).
    pub fn finish(&mut self) -> bool {
        let nv = self.tree_of_dof.len();
        self.island_of_root.fill(usize::MAX);
        let mut islands = 0;
        for dof in 0..nv {
            let root = self.find(self.tree_of_dof[dof] as usize);
            if self.island_of_root[root] == usize::MAX {
                self.island_of_root[root] = islands;
                islands += 1;
            }
            self.island_of_dof[dof] = self.island_of_root[root];
        }
        // Counting sort of the dofs by island (stable: ascending within an island).
        self.island_start[..=islands].fill(0);
        for dof in 0..nv {
            self.island_start[self.island_of_dof[dof] + 1] += 1;
        }
        let mut colors = 0;
        for i in 0..islands {
            colors = colors.max(self.island_start[i + 1]);
            self.island_start[i + 1] += self.island_start[i];
        }
        for dof in 0..nv {
            let island = self.island_of_dof[dof];
            // island_start[island] is used as the fill cursor, restored below.
            self.island_dofs[self.island_start[island]] = dof;
            self.island_start[island] += 1;
        }
        for i in (0..islands).rev() {
            self.island_start[i + 1] = self.island_start[i];
        }
        self.island_start[0] = 0;
        self.islands = islands;
        self.colors = colors;
        islands > 1
    }

    /// Runs needed per block of columns (the size of the largest island).
    pub fn colors(&self) -> usize {
        self.colors
    }

    /// The dofs that run `color` perturbs together: the `color`-th dof of every island that
    /// has one, in island order.
    pub fn members(&self, color: usize) -> impl Iterator<Item = usize> + '_ {
        (0..self.islands).filter_map(move |i| self.member(i, color))
    }

    /// Number of islands.
    pub fn islands(&self) -> usize {
        self.islands
    }

    /// The `color`-th dof of island `island`, if it has that many.
    pub fn member(&self, island: usize, color: usize) -> Option<usize> {
        let at = self.island_start[island] + color;
        (at < self.island_start[island + 1]).then(|| self.island_dofs[at])
    }

    /// The column that the row of `dof` reads from run `color`: the member of `dof`'s island
    /// in that run, if its island has one.
    pub fn column_of(&self, dof: usize, color: usize) -> Option<usize> {
        self.member(self.island_of_dof[dof], color)
    }
}
