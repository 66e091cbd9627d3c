//! SPIR-V of every shader in `shaders/`, compiled by build.rs with shaderc and embedded here.
//! One file per stage and pass; tests parse and validate each with naga.

macro_rules! spv {
    ($name:literal) => {
        ($name, include_bytes!(concat!(env!("OUT_DIR"), "/shaders/", $name, ".spv")) as &[u8])
    };
}

pub const FULLSCREEN_VERT: (&str, &[u8]) = spv!("fullscreen.vert");
pub const SHADOW_LAYER_VERT: (&str, &[u8]) = spv!("shadow_layer.vert");
pub const SHADOW_LAYERED_VERT: (&str, &[u8]) = spv!("shadow_layered.vert");
pub const DIGITAL_VIEW_VERT: (&str, &[u8]) = spv!("digital_view.vert");
pub const DIGITAL_VIEW_FRAG: (&str, &[u8]) = spv!("digital_view.frag");
pub const SUN_SHADOW_FRAG: (&str, &[u8]) = spv!("sun_shadow.frag");
pub const SKY_VISIBILITY_FRAG: (&str, &[u8]) = spv!("sky_visibility.frag");
pub const SKY_VISIBILITY_RGB_FRAG: (&str, &[u8]) = spv!("sky_visibility_rgb.frag");
pub const SKY_VISIBILITY_CANDIDATES_FRAG: (&str, &[u8]) = spv!("sky_visibility_candidates.frag");
pub const CAMERA_VIEW_FRAG: (&str, &[u8]) = spv!("camera_view.frag");
pub const INSERT_VISIBILITY_FRAG: (&str, &[u8]) = spv!("insert_visibility.frag");
pub const COMPOSITE_FRAG: (&str, &[u8]) = spv!("composite.frag");
pub const CAMERA_BOUNCE_FRAG: (&str, &[u8]) = spv!("camera_bounce.frag");
pub const CAPTURE_SURFACE_COMP: (&str, &[u8]) = spv!("capture_surface.comp");
pub const BOUNCE_SURFEL_VERT: (&str, &[u8]) = spv!("bounce_surfel.vert");
pub const BOUNCE_SURFEL_FRAG: (&str, &[u8]) = spv!("bounce_surfel.frag");
pub const BOUNCE_GATHER_COMP: (&str, &[u8]) = spv!("bounce_gather.comp");

/// Every module, for validation tests.
pub const ALL: &[(&str, &[u8])] = &[
    FULLSCREEN_VERT,
    SHADOW_LAYER_VERT,
    SHADOW_LAYERED_VERT,
    DIGITAL_VIEW_VERT,
    DIGITAL_VIEW_FRAG,
    SUN_SHADOW_FRAG,
    SKY_VISIBILITY_FRAG,
    SKY_VISIBILITY_RGB_FRAG,
    SKY_VISIBILITY_CANDIDATES_FRAG,
    CAMERA_VIEW_FRAG,
    INSERT_VISIBILITY_FRAG,
    COMPOSITE_FRAG,
    CAMERA_BOUNCE_FRAG,
    CAPTURE_SURFACE_COMP,
    BOUNCE_SURFEL_VERT,
    BOUNCE_SURFEL_FRAG,
    BOUNCE_GATHER_COMP,
];

/// SPIR-V words from embedded bytes (include_bytes! gives no alignment guarantee).
pub fn words(bytes: &[u8]) -> Vec<u32> {
    bytes.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}
