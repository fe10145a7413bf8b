//! How each mesh of the exports looks in a renderer (EEVEE, Cycles, a game engine): one plain
//! physically based material per mesh, the same in the glTF and the USD. Plain colours, no
//! textures: a blackbird's glossy black plumage, ivory bones, and the marker mesh in blue so that
//! it reads as a measurement aid rather than as part of the bird. Workbench views and the
//! overlays colour by object instead (the add-on's and `raster`'s own colours).
//! It owns the materials' values only; each format writes them its own way.

/// One mesh's material: base colour (linear RGB and alpha), roughness (metallic is 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Look {
    /// The mesh it is for, as the exports name the mesh (`wing feathers`, ...).
    pub mesh: &'static str,
    /// The material's name.
    pub name: &'static str,
    /// Linear RGB and alpha (1: opaque).
    pub base_color: [f32; 4],
    /// 0 mirror-like to 1 matte.
    pub roughness: f32,
    /// Whether both faces render: vanes and surfaces are sheets seen from either side.
    pub double_sided: bool,
}

/// Every mesh's material.
pub const LOOKS: [Look; 5] = [
    Look {
        mesh: "wing bones",
        name: "bone",
        base_color: [0.80, 0.74, 0.62, 1.0],
        roughness: 0.55,
        double_sided: false,
    },
    Look {
        mesh: "wing feathers",
        name: "feather",
        base_color: [0.020, 0.019, 0.022, 1.0],
        roughness: 0.35,
        double_sided: true,
    },
    Look {
        mesh: "wing surface",
        name: "vane",
        base_color: [0.030, 0.028, 0.030, 1.0],
        roughness: 0.45,
        double_sided: true,
    },
    Look {
        mesh: "bird body",
        name: "plumage",
        base_color: [0.025, 0.022, 0.022, 1.0],
        roughness: 0.5,
        double_sided: true,
    },
    Look {
        mesh: "marker mesh",
        name: "marker mesh",
        base_color: [0.10, 0.45, 0.90, 1.0],
        roughness: 0.6,
        double_sided: true,
    },
];

/// The material of the mesh the exports call `mesh`.
pub fn of(mesh: &str) -> Option<&'static Look> {
    LOOKS.iter().find(|l| l.mesh == mesh)
}
