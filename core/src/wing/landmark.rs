//! The marker landmarks wingfit knows: one named constant per landmark, so that code names a
//! landmark once and a typo is a compile error. The spellings are the session's and the rig's
//! (`[markers]` keys and `landmark = "..."`), and a dorsal duplicate adds `_dorsal`. It owns names
//! only; what a landmark sits on is the rig's (`rig`), where it was seen the markers' (`markers`).
//! A rig may declare landmarks of its own (`landmark_key` spells them); the study's eleven are
//! the default rig's. It imports only `std`, so that every module, `session` included, can name
//! landmarks without an import circle.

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

/// The study's landmarks and those the rigs loaded so far declared, so that a name is turned
/// into a `&'static str` once. Every part of the fit keys its tables by `&'static str` (a
/// landmark is a constant in the study's rig); a rig's own names are leaked here, once each, so
/// they key the same tables. Which names a rig or session may use is the rig's (`Rig::knows`);
/// this only spells them.
static DECLARED: std::sync::Mutex<std::collections::BTreeSet<&'static str>> =
    std::sync::Mutex::new(std::collections::BTreeSet::new());

/// Whether `name` can be a landmark's name: lower-case ASCII letters, digits and underscores,
/// starting with a letter, at most 40 characters (it becomes column names like `name_x`).
pub fn is_name(name: &str) -> bool {
    name.len() <= 40
        && name.starts_with(|c: char| c.is_ascii_lowercase())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

/// The landmark a name refers to, with a dorsal duplicate (`<name>_dorsal`) folded onto its
/// ventral twin: one of the study's constants, or the rig-declared name spelled once for the
/// process. None when it is not a landmark's name at all (see `is_name`).
pub fn landmark_key(name: &str) -> Option<&'static str> {
    let base = name.strip_suffix("_dorsal").unwrap_or(name);
    if let Some(l) = LANDMARKS.iter().copied().find(|l| *l == base) {
        return Some(l);
    }
    if !is_name(base) {
        return None;
    }
    // A poisoned lock only means another thread panicked while inserting a name; the set is
    // still a valid set of names.
    let mut set = DECLARED.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(l) = set.get(base) {
        return Some(l);
    }
    let l: &'static str = Box::leak(base.to_owned().into_boxed_str());
    set.insert(l);
    Some(l)
}
