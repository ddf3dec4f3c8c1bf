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
    /// This chunk's gathered rows (epochs over a permutation).
    obs: Vec<f32>,
    act: Vec<f32>,
    prec: Vec<f32>,
}

/// Which rows of the training set a step uses.
#[derive(Debug, Clone, Copy)]
enum Rows<'a> {
    /// `first..first + len`.
    Range(usize, usize),
    /// The listed rows.
    Indexed(&'a [usize]),
}

impl Rows<'_> {
    fn len(&self) -> usize {
        match self {
            Rows::Range(_, len) => *len,
            Rows::Indexed(idx) => idx.len(),
        }
    }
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
        self.step_rows(policy, obs_normalized, actions, None, Rows::Range(0, batch))
    }

    /// One Adam step of guided policy search's precision-weighted loss
    /// ([`GaussianPolicy::weighted_loss_grad`], the minibatch mean) on the listed `rows` of a
    /// training set of normalized observations (n × obs_dim), targets (n × act_dim) and
    /// precisions (n × act_dim², row-major). log σ is not trained (the caller sets it).
    /// Returns the minibatch's mean loss (before the step).
    ///
    /// Errors: [`NnError::Dimension`] for mismatched shapes, no rows or a row out of range;
    /// [`NnError::NotFinite`] if the gradient is not finite (the policy is then unchanged).
    pub fn step_weighted(
        &mut self,
        policy: &mut GaussianPolicy<f32>,
        obs_normalized: &[f32],
        targets: &[f32],
        precisions: &[f32],
        rows: &[usize],
    ) -> Result<f64, NnError> {
        let (od, ad) = (policy.obs_dim(), policy.act_dim());
        let n = targets.len() / ad.max(1);
        if rows.is_empty()
            || obs_normalized.len() != n * od
            || targets.len() != n * ad
            || precisions.len() != n * ad * ad
            || rows.iter().any(|&r| r >= n)
        {
            return Err(NnError::Dimension(format!(
                "weighted step on {} rows of {} observation, {} target and {} precision values \
                 for obs_dim {od}, act_dim {ad}",
                rows.len(),
                obs_normalized.len(),
                targets.len(),
                precisions.len()
            )));
        }
        self.step_rows(
            policy,
            obs_normalized,
            targets,
            Some(precisions),
            Rows::Indexed(rows),
        )
    }

    /// The step on rows of the training set: each chunk gathers its own rows inside the
    /// parallel section (so no thread waits on a serial gather between steps).
    fn step_rows(
        &mut self,
        policy: &mut GaussianPolicy<f32>,
        obs_all: &[f32],
        act_all: &[f32],
        prec_all: Option<&[f32]>,
        rows: Rows<'_>,
    ) -> Result<f64, NnError> {
        let (od, ad) = (policy.obs_dim(), policy.act_dim());
        let batch = rows.len();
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
            let Chunk {
                ws,
                grad,
                loss: chunk_loss,
                obs: obs_buf,
                act: act_buf,
                prec: prec_buf,
            } = chunk;
            let start = (c * rows_per).min(batch);
            let end = ((c + 1) * rows_per).min(batch);
            grad.resize(n_params, 0.0);
            grad.fill(0.0);
            *chunk_loss = 0.0;
            if end == start {
                return;
            }
            let pd = ad * ad;
            let (obs, act, prec): (&[f32], &[f32], &[f32]) = match rows {
                Rows::Range(first, _) => (
                    &obs_all[(first + start) * od..(first + end) * od],
                    &act_all[(first + start) * ad..(first + end) * ad],
                    prec_all.map_or(&[][..], |p| &p[(first + start) * pd..(first + end) * pd]),
                ),
                Rows::Indexed(idx) => {
                    obs_buf.clear();
                    act_buf.clear();
                    prec_buf.clear();
                    for &i in &idx[start..end] {
                        obs_buf.extend_from_slice(&obs_all[i * od..(i + 1) * od]);
                        act_buf.extend_from_slice(&act_all[i * ad..(i + 1) * ad]);
                        if let Some(p) = prec_all {
                            prec_buf.extend_from_slice(&p[i * pd..(i + 1) * pd]);
                        }
                    }
                    (obs_buf, act_buf, prec_buf)
                }
            };
            *chunk_loss = match prec_all {
                Some(_) => pol.weighted_loss_grad(obs, act, prec, end - start, scale, ws, grad),
                None => pol.bc_loss_grad(obs, act, end - start, loss, scale, ws, grad),
            };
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
        if loss == BcLoss::Mse || prec_all.is_some() {
            // MSE does not train log σ (mjrl keeps it at the demonstrations' spread), nor does
            // the weighted loss (GPS sets it in closed form).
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
        let order = std::mem::take(&mut self.order);
        let mut sum = 0.0;
        let mut batches = 0;
        let mut result = Ok(());
        for idx in order.chunks(batch_size) {
            match self.step_rows(policy, obs_normalized, actions, None, Rows::Indexed(idx)) {
                Ok(l) => sum += l,
                Err(e) => {
                    result = Err(e);
                    break;
                }
            }
            batches += 1;
        }
        self.order = order;
        result?;
        Ok(sum / batches as f64)
    }
}
