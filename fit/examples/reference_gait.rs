//! Writes the reference gait (G3 of research/biped-spike.md, prototype contact rules) as
//! gait.json to stdout: `cargo run -p gaitlab-fit --example reference_gait > g3.json`.
use gaitlab_fit::gait::reference_gait;

fn main() {
    let mut g = reference_gait().expect("the reference gait solves");
    g.provenance =
        serde_json::json!({"source": "research/biped-spike.md G3, prototype contact rules"});
    print!("{}", g.to_json());
}
