//! Supervised training of a [`GaussianPolicy`] (behaviour cloning) with Adam, data-parallel
//! over the minibatch: the batch is cut into one contiguous chunk per rayon thread (at least
//! [`MIN_CHUNK_ROWS`] rows each), each chunk runs forward and backward into its own gradient
//! buffer, and the buffers are summed in chunk order (so a given thread count always gives the
//! same numbers).

use rand::Rng;
use rand::seq::SliceRandom;
use rayon::prelude::*;

use super::adam::{Adam, AdamSettings};
use super::error::NnError;
use super::gaussian::{BcLoss, GaussianPolicy, PolicyWorkspace};

/// Chunks smaller than this are not worth a thread (measured: at 64 rows, 2 × 32 is no faster
/// than 1 × 64 for a 64-64 network).
pub const MIN_CHUNK_ROWS: usize = 64;

#[derive(Debug, Clone, Default)]
struct Chunk {
    ws: PolicyWorkspace<f32>,
    grad: Vec<f32>,
    loss: f64,
}

/// Adam, the data-parallel workspaces and the minibatch buffers of behaviour cloning.
#[derive(Debug, Clone)]
pub struct BcTrainer {
    /// The optimizer.
    pub adam: Adam<f32>,
    /// The loss.
    pub loss: BcLoss,
    chunks: Vec<Chunk>,
    grad: Vec<f32>,
    batch_obs: Vec<f32>,
    batch_act: Vec<f32>,
    order: Vec<usize>,
}

impl BcTrainer {
    /// A trainer for `policy` (its parameter count fixes Adam's size).
    ///
    /// Errors: [`NnError::Setting`] from the Adam settings.
    pub fn new(
        policy: &GaussianPolicy<f32>,
        loss: BcLoss,
        adam: AdamSettings,
    ) -> Result<Self, NnError> {
        Ok(BcTrainer {
            adam: Adam::new(policy.num_params(), adam)?,
            loss,
            chunks: Vec::new(),
            grad: vec![0.0; policy.num_params()],
            batch_obs: Vec::new(),
            batch_act: Vec::new(),
            order: Vec::new(),
        })
    }

    /// One Adam step on a minibatch of normalized observations (batch × obs_dim) and expert
    /// actions (batch × act_dim). Returns the minibatch's mean loss (before the step).
    ///
    /// Errors: [`NnError::Dimension`] for mismatched shapes; [`NnError::NotFinite`] if the
    /// gradient is not finite (the policy is then unchanged).
    pub fn step(
        &mut self,
        policy: &mut GaussianPolicy<f32>,
        obs_normalized: &[f32],
        actions: &[f32],
    ) -> Result<f64, NnError> {
        let (od, ad) = (policy.obs_dim(), policy.act_dim());
        let batch = actions.len() / ad;
        if batch == 0 || obs_normalized.len() != batch * od || actions.len() != batch * ad {
            return Err(NnError::Dimension(format!(
                "minibatch of {} observation and {} action values for obs_dim {od}, act_dim {ad}",
                obs_normalized.len(),
                actions.len()
            )));
        }
        let threads = rayon::current_num_threads().max(1);
        let n_chunks = threads.min((batch / MIN_CHUNK_ROWS).max(1));
        if self.chunks.len() < n_chunks {
            self.chunks.resize_with(n_chunks, Chunk::default);
        }
        let rows_per = batch.div_ceil(n_chunks);
        let scale = 1.0 / batch as f64;
        let loss = self.loss;
        let n_params = policy.num_params();
        let pol = &*policy;
        let work = |(c, chunk): (usize, &mut Chunk)| {
            let start = (c * rows_per).min(batch);
            let end = ((c + 1) * rows_per).min(batch);
            chunk.grad.resize(n_params, 0.0);
            chunk.grad.fill(0.0);
            chunk.loss = 0.0;
            if end > start {
                chunk.loss = pol.bc_loss_grad(
                    &obs_normalized[start * od..end * od],
                    &actions[start * ad..end * ad],
                    end - start,
                    loss,
                    scale,
                    &mut chunk.ws,
                    &mut chunk.grad,
                );
            }
        };
        if n_chunks == 1 {
            work((0, &mut self.chunks[0]));
        } else {
            self.chunks[..n_chunks]
                .par_iter_mut()
                .enumerate()
                .for_each(work);
        }
        self.grad.copy_from_slice(&self.chunks[0].grad);
        let mut total = self.chunks[0].loss;
        for chunk in &self.chunks[1..n_chunks] {
            for (g, c) in self.grad.iter_mut().zip(&chunk.grad) {
                *g += *c;
            }
            total += chunk.loss;
        }
        if loss == BcLoss::Mse {
            // MSE does not train log σ (mjrl keeps it at the demonstrations' spread).
            let n_net = policy.mlp().num_params();
            self.grad[n_net..].fill(0.0);
        }
        self.adam.step(&mut policy.params, &mut self.grad)?;
        policy.clamp_log_std();
        Ok(total)
    }

    /// One epoch: a random permutation of the `rows` samples cut into minibatches of
    /// `batch_size` (the last one may be smaller), one [`BcTrainer::step`] each. Returns the
    /// mean of the minibatch losses.
    ///
    /// Errors: as [`BcTrainer::step`]; [`NnError::Setting`] for a zero batch size.
    pub fn epoch(
        &mut self,
        policy: &mut GaussianPolicy<f32>,
        obs_normalized: &[f32],
        actions: &[f32],
        batch_size: usize,
        rng: &mut impl Rng,
    ) -> Result<f64, NnError> {
        let (od, ad) = (policy.obs_dim(), policy.act_dim());
        let rows = actions.len() / ad;
        if batch_size == 0 {
            return Err(NnError::Setting {
                name: "batch_size",
                message: "must be positive".into(),
            });
        }
        if rows == 0 || obs_normalized.len() != rows * od || actions.len() != rows * ad {
            return Err(NnError::Dimension(format!(
                "training set of {} observation and {} action values for obs_dim {od}, act_dim {ad}",
                obs_normalized.len(),
                actions.len()
            )));
        }
        self.order.clear();
        self.order.extend(0..rows);
        self.order.shuffle(rng);
        let mut order = std::mem::take(&mut self.order);
        let mut sum = 0.0;
        let mut batches = 0;
        for idx in order.chunks(batch_size) {
            let mut bo = std::mem::take(&mut self.batch_obs);
            let mut ba = std::mem::take(&mut self.batch_act);
            bo.clear();
            ba.clear();
            for &i in idx {
                bo.extend_from_slice(&obs_normalized[i * od..(i + 1) * od]);
                ba.extend_from_slice(&actions[i * ad..(i + 1) * ad]);
            }
            let result = self.step(policy, &bo, &ba);
            self.batch_obs = bo;
            self.batch_act = ba;
            sum += result?;
            batches += 1;
        }
        order.clear();
        self.order = order;
        Ok(sum / batches as f64)
    }
}
