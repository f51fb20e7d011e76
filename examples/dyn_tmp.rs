use dircol::dynamics::{inverse_dynamics_derivatives, Derivatives, Workspace};
fn main() {
    let name = std::env::args().nth(1).unwrap_or("arm7".into());
    let model =
        dircol::model::load(format!("{}/models/{name}.xml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let nv = model.nv();
    let q: Vec<f64> = (0..nv).map(|i| 0.1 * i as f64).collect();
    let mut ws = Workspace::new(&model);
    let mut d = Derivatives::new(nv);
    let n: usize = std::env::var("N")
        .map(|v| v.parse().unwrap())
        .unwrap_or(200_000);
    let t = std::time::Instant::now();
    for i in 0..n {
        let mut qq = q.clone();
        qq[0] += i as f64 * 1e-9;
        inverse_dynamics_derivatives(&model, &mut ws, &qq, &q, &q, &mut d);
    }
    println!(
        "{name}: {:.3} µs per call ({})",
        t.elapsed().as_secs_f64() / n as f64 * 1e6,
        d.tau[0]
    );
}
