//! The wing's surface, one triangulation for every output that shows it: the glTF's skinned wing
//! surface, the overlays' silhouette and `synth`'s footage. Triangles are named by the wing's
//! points, so each output places them its own way (a pose and feather tips, or skeleton joints).
//! It owns the triangulation only and imports nothing: placing the points is each output's.

/// A point of the wing: the arm's joints and tip, and each feather's insertion and tip (feathers
/// counted as the rig lists them, distal to proximal).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Vertex {
    /// The shoulder joint.
    Shoulder,
    /// The elbow joint.
    Elbow,
    /// The wrist joint.
    Wrist,
    /// The manus's distal end.
    ManusTip,
    /// Where feather `i` (the rig's order) inserts on its bone.
    Insertion(usize),
    /// Feather `i`'s tip.
    Tip(usize),
}

/// The vane between each pair of neighbouring feathers, the propatagium (shoulder, elbow, wrist),
/// the inner wing from the shoulder to the innermost feather, and the tip of the manus beyond the
/// outermost one.
pub fn triangles(n_feathers: usize) -> Vec<[Vertex; 3]> {
    use Vertex::*;
    let mut t = vec![[Shoulder, Elbow, Wrist]];
    if n_feathers > 0 {
        let last = n_feathers - 1;
        t.push([Shoulder, Insertion(last), Tip(last)]);
        t.push([Insertion(0), ManusTip, Tip(0)]);
    }
    for i in 1..n_feathers {
        t.push([Insertion(i - 1), Tip(i - 1), Tip(i)]);
        t.push([Insertion(i - 1), Tip(i), Insertion(i)]);
    }
    t
}
