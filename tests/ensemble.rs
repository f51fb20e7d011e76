use dircol::dynamics::simulate::simulate;
use dircol::ensemble::file;

#[test]
#[ignore]
fn scratch() {
    let rf = file::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/arm7_robust.toml"
    ))
    .unwrap();
    let p = &rf.problem.problems[0];
    let t0 = std::time::Instant::now();
    let sol = dircol::solver::solve(p);
    println!("nominal {:.3} s", t0.elapsed().as_secs_f64());
    println!("{:?} cost {} it {}", sol.status, sol.cost, sol.iterations);
    let n = 7;
    let q = simulate(
        &p.model,
        &sol.q[..n],
        &sol.q[n..2 * n],
        &sol.u,
        p.timestep,
        p.horizon,
    )
    .unwrap();
    let err = q
        .iter()
        .zip(&sol.q)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("nominal re-simulation error {err:e}");
    let samples = rf.robust.perturbation().sample(&p.model, 4, 1).unwrap();
    for s in &samples {
        let m = s.apply(&p.model);
        match simulate(
            &m,
            &sol.q[..n],
            &sol.q[n..2 * n],
            &sol.u,
            p.timestep,
            p.horizon,
        ) {
            Ok(q) => println!("final err {:e}", dircol::ensemble::experiment::ErrorMeasure::Site.error(p, &m, &q)),
            Err(e) => println!("{e}"),
        }
    }
    for t in (0..=100).step_by(10) {
        println!(
            "t {t} q {:?} u {:?}",
            &sol.q[t * n..(t + 1) * n],
            if t >= 1 && t < 100 {
                &sol.u[(t - 1) * n..t * n]
            } else {
                &[][..]
            }
        );
    }
}
