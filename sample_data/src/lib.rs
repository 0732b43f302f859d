//! gaitlab-sample-data: the deterministic generator of the bundled sample sessions.
//!
//! It synthesises physically consistent treadmill walking (two belts, one 6-component plate
//! each at 2000 Hz, markers at 100 Hz) for several synthetic subjects following the thesis's
//! five-trial protocol, writes each subject in a different lab format through
//! `gaitlab-ingest`'s writers, and records the true values in `truth.json`.
//!
//! It must not depend on the analysis: the truth is what the generator built, not what the
//! analysis measures.
//!
//! Pipeline per trial: [`protocol`] (who, which trial) → [`gait`] (contact timeline, forces
//! balanced step by step, CoM from the forces) → [`kinematics`] (feet on the belt, hip from the
//! CoM, knee by IK) → [`truth`] (noise-free events and metrics) and [`signals`] (plates,
//! markers, belt speed, artefacts) → [`mod@write`] (session folders). docs/sample-data.md describes
//! the data and the truth definitions.

pub mod gait;
pub mod kinematics;
pub mod protocol;
pub mod shapes;
pub mod signals;
pub mod truth;
pub mod write;

pub use protocol::{FileFormat, SubjectSpec, TrialKind, subjects};
pub use truth::{PerSide, SessionTruth, TrialTruth};
pub use write::{GenerateError, generate_all, write_session};

use gaitlab_ingest::trial::Trial;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One synthesised trial: the recording, its truth, and the noise-free model behind both.
#[derive(Clone, Debug)]
pub struct Synthesis {
    /// What the instruments recorded (lab frame; plate channels in plate axes), artefacts
    /// included.
    pub trial: Trial,
    pub truth: TrialTruth,
    /// The noise-free walker (forces, CoM, linkage) for tests that need more than the truth.
    pub walker: kinematics::Walker,
    pub contacts: Vec<truth::Contact>,
    pub strides: Vec<truth::Stride>,
    pub gaps: Vec<signals::Gap>,
}

/// The random stream of one trial: the subject's seed and the trial, with separate streams
/// for the gait, the foot placement and the instruments so each can change alone.
fn rng(subject: &SubjectSpec, kind: TrialKind, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(
        subject.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ kind.ordinal(),
    );
    r.set_stream(stream);
    r
}

/// Synthesises one trial of one subject.
pub fn synthesize(subject: &SubjectSpec, kind: TrialKind) -> Result<Synthesis, GenerateError> {
    let plan = gait::TrialPlan::new(subject, kind);
    let dynamics = gait::Dynamics::build(subject, plan, &mut rng(subject, kind, 0));
    let walker = kinematics::Walker::new(subject, dynamics, &mut rng(subject, kind, 1))?;
    let contacts = truth::contacts(&walker);
    let strides = truth::strides(&walker, &contacts);
    let truth = truth::trial_truth(&walker, &strides)?;
    let rec = signals::record(subject, &walker, &mut rng(subject, kind, 2));
    Ok(Synthesis {
        trial: rec.trial,
        truth,
        walker,
        contacts,
        strides,
        gaps: rec.gaps,
    })
}
