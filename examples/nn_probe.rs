use apprentice::nn::*;
use rand::SeedableRng;
fn main() {
    let (obs, act) = apprentice::perf::nn::synthetic_data(100_000, 1);
    for threads in [1usize, 2, 1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
            let mut p =
                GaussianPolicy::<f32>::new(39, 30, &[64, 64], Activation::Tanh, -1.0, &mut rng)
                    .unwrap();
            let mut tr = BcTrainer::new(&p, BcLoss::Mse, AdamSettings::default()).unwrap();
            let b = 1024;
            let t = std::time::Instant::now();
            for _ in 0..97 {
                tr.step(&mut p, &obs[..b * 39], &act[..b * 30]).unwrap();
            }
            println!(
                "threads {threads}: same batch {:.1} us/step",
                t.elapsed().as_secs_f64() * 1e6 / 97.0
            );
            let t = std::time::Instant::now();
            for i in 0..97 {
                tr.step(
                    &mut p,
                    &obs[i * b * 39..(i + 1) * b * 39],
                    &act[i * b * 30..(i + 1) * b * 30],
                )
                .unwrap();
            }
            println!(
                "threads {threads}: sequential batches {:.1} us/step",
                t.elapsed().as_secs_f64() * 1e6 / 97.0
            );
            let t = std::time::Instant::now();
            tr.epoch(&mut p, &obs, &act, b, &mut rng).unwrap();
            println!(
                "threads {threads}: epoch {:.1} us/step",
                t.elapsed().as_secs_f64() * 1e6 / 98.0
            );
        });
    }
}
