//! Writes the reference gait (G3 of research/biped-spike.md, prototype contact rules) as
//! gait.json to stdout: `cargo run -p gaitlab-fit --example reference_gait > g3.json`.
use gaitlab_fit::biped::{BipedParams, RunOptions};
use gaitlab_fit::control::Coordination;
use gaitlab_fit::gait::solve_gait;
use gaitlab_fit::poincare::NewtonOptions;

fn main() {
    let mut g = solve_gait(
        BipedParams::default(),
        &Coordination::reference(),
        &Coordination::REFERENCE_SECTION,
        RunOptions::prototype(),
        &NewtonOptions::default(),
    )
    .expect("the reference gait solves");
    g.provenance =
        serde_json::json!({"source": "research/biped-spike.md G3, prototype contact rules"});
    print!("{}", g.to_json());
}
