use bliss_planner::*;
fn main() {
    let w = World::load(std::env::args().nth(1).unwrap()).unwrap();
    let b = Belief::scanned_at(w.start);
    let n = planning_horizon(&w, &b);
    let step = w.planner.step_length() * (std::f64::consts::PI / 16.0).cos() * (1.0 - 1e-6);
    for buf in [0.0, 0.25, 0.5, 1.0] {
        let p = bliss_planner::heuristic::single_scan_plan(&w, &b, step, n, buf * step);
        println!("buf {buf} N {n} plan {:?}", p.as_ref().map(|p| (p.moves(), p.scans())));
    }
}
