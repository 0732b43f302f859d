//! `gaitlab sample-data --out DIR`: regenerate the bundled synthetic sessions.

use super::{Failure, Outcome};
use std::path::Path;

pub fn run(out: &Path) -> Result<Outcome, Failure> {
    let written = gaitlab_sample_data::generate_all(out).map_err(|e| {
        Failure::Input(format!(
            "cannot generate the sample data into {}: {e}",
            out.display()
        ))
    })?;
    for p in &written {
        println!("wrote {}", p.display());
    }
    Ok(Outcome::AllOk)
}
