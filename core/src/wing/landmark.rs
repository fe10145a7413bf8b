//! The marker landmarks wingfit knows: one named constant per landmark, so that code names a
//! landmark once and a typo is a compile error. The spellings are the session's and the rig's
//! (`[markers]` keys and `landmark = "..."`), and a dorsal duplicate adds `_dorsal`. It owns names
//! only; what a landmark sits on is the rig's (`rig`), where it was seen the markers' (`markers`).
//! It imports nothing, so that every module, `session` included, can name landmarks without an
//! import circle.

/// The shoulder (the humerus's head), a joint marker on the body.
pub const SHOULDER: &str = "shoulder";
/// The elbow, a joint marker on the humerus's distal end.
pub const ELBOW: &str = "elbow";
/// The wrist, a joint marker on the forearm's distal end.
pub const WRIST: &str = "wrist";
/// A marker on the manus (the hand), towards its tip.
pub const MANUS: &str = "manus";
/// The hip, on the body: with the shoulder it gives the body's long axis.
pub const HIP: &str = "hip";
/// The ankle, on the body's side.
pub const ANKLE: &str = "ankle";
/// The tip of the 9th primary (the wingtip).
pub const P9_TIP: &str = "p9_tip";
/// The middle of the 9th primary's vane.
pub const P9_MID: &str = "p9_mid";
/// The tip of the 4th primary.
pub const P4_TIP: &str = "p4_tip";
/// The middle of the 4th primary's vane.
pub const P4_MID: &str = "p4_mid";
/// The tip of the 2nd secondary.
pub const S2_TIP: &str = "s2_tip";

/// Every landmark, in the order the study lists them.
pub const LANDMARKS: [&str; 11] = [
    P9_TIP, P9_MID, P4_TIP, P4_MID, S2_TIP, MANUS, WRIST, ELBOW, SHOULDER, HIP, ANKLE,
];

/// The landmark a name refers to, with a dorsal duplicate folded onto its ventral twin.
pub fn base_landmark(name: &str) -> Option<&'static str> {
    let base = name.strip_suffix("_dorsal").unwrap_or(name);
    LANDMARKS.iter().copied().find(|l| *l == base)
}
