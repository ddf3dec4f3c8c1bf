fn main() {
    let mut v: Vec<f32> = (0..131072)
        .map(|i| ((i as f32) * 0.001).sin() * 3.0)
        .collect();
    let t = std::time::Instant::now();
    for _ in 0..200 {
        <f32 as apprentice::nn::Real>::tanh_in_place(std::hint::black_box(&mut v));
        for x in v.iter_mut() {
            *x *= 2.5;
        }
    }
    println!(
        "fast tanh + scale: {:.3} ns/elem",
        t.elapsed().as_secs_f64() * 1e9 / 200.0 / 131072.0
    );
    let t = std::time::Instant::now();
    for _ in 0..200 {
        for x in std::hint::black_box(&mut v).iter_mut() {
            *x = x.tanh() * 2.5;
        }
    }
    println!(
        "libm tanh: {:.3} ns/elem",
        t.elapsed().as_secs_f64() * 1e9 / 200.0 / 131072.0
    );
}
