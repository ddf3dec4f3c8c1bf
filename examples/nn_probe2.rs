use apprentice::nn::*;
use rand::SeedableRng;
fn main() {
    let (obs, _act) = apprentice::perf::nn::synthetic_data(4096, 1);
    for act in [Activation::Tanh, Activation::Relu] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mlp = Mlp::new(&[39, 64, 64, 30], act).unwrap();
        let params: Vec<f32> = mlp.init(&mut rng, 1.0);
        let mut ws = Workspace::default();
        for b in [64usize, 1024] {
            let t = std::time::Instant::now();
            let n = 200_000 / b;
            for _ in 0..n {
                mlp.forward(&params, &obs[..b * 39], b, &mut ws);
            }
            println!(
                "{act:?} b{b}: forward {:.1} us",
                t.elapsed().as_secs_f64() * 1e6 / n as f64
            );
        }
    }
}
