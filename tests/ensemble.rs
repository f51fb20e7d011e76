use dircol::dynamics::simulate::simulate;
use dircol::ensemble::file;

#[test]
#[ignore]
fn scratch() {
    let rf = file::load(std::env::var("SCRATCH").unwrap()).unwrap();
    let p = &rf.problem.problems[0];
    let sol = dircol::solver::solve(p);
    println!("{:?} cost {} it {}", sol.status, sol.cost, sol.iterations);
    let n = p.model.nq();
    let (q0, q1) = (&sol.q[..n], &sol.q[n..2 * n]);
    println!("q0 {q0:?} q1 {q1:?}");
    match simulate(&p.model, q0, q1, &sol.u, p.timestep, p.horizon) {
        Ok(q) => {
            let err = q.iter().zip(&sol.q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            println!("nominal re-simulation error {err:e}");
        }
        Err(e) => println!("re-simulation: {e}"),
    }
    for t in (0..=p.horizon).step_by(10) {
        println!("t {t} q {:?}", &sol.q[t * n..(t + 1) * n]);
    }
}

#[test]
#[ignore]
fn scratch_coupled() {
    use dircol::ensemble::{solve::CoupledState, RobustProblem};
    let rf = file::load(std::env::var("SCRATCH").unwrap()).unwrap();
    let p = &rf.problem.problems[0];
    let sol = dircol::solver::solve(p);
    let rp = RobustProblem::new(p.clone(), vec![p.model.clone()]).unwrap();
    let mut st = CoupledState::new(&rp, &sol.u, 100.0).unwrap();
    let t = st.evaluate(false, true);
    println!("{t:?}");
    println!("{:?}", st.linearize().map(|_| ()));
}
