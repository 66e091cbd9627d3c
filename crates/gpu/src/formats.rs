//! Every format sunsky renders to or reads back, with the texel type that holds it: one table
//! (the role of wgpu-hal's `conv.rs`), so that a target's Vulkan format, a staging buffer's
//! size and a reader's texel layout cannot disagree. Passes take their attachment formats from
//! here, the pool sizes targets and staging buffers by `Texel`, and readback hands out `&[T]`.

use ash::vk;

/// A texel type and the Vulkan format that stores it (tightly packed, as copies lay it out).
pub trait Texel: bytemuck::Pod + Send + Sync + 'static {
    const FORMAT: vk::Format;
    /// Bytes per texel.
    const BYTES: u64 = std::mem::size_of::<Self>() as u64;
}

impl Texel for [f32; 4] {
    const FORMAT: vk::Format = vk::Format::R32G32B32A32_SFLOAT;
}

impl Texel for f32 {
    const FORMAT: vk::Format = vk::Format::R32_SFLOAT;
}

/// Four half floats, linear: the scenes' material textures, decoded from their 8-bit sRGB
/// files on the CPU with the exact curve (`colour::srgb_decode`) at upload. Not an `_SRGB`
/// format: lavapipe's hardware decode is an approximation (60, 110, 200 of 255 came back
/// +0.30 %, +0.57 %, -0.17 % off), and the path tracer, reading the same texels decoded
/// exactly, then saw albedo 0.3-0.5 % darker than the digital view (statue's ground). Half
/// floats keep 11 significant bits (at most 0.05 % off), and filtering happens in linear.
impl Texel for [u16; 4] {
    const FORMAT: vk::Format = vk::Format::R16G16B16A16_SFLOAT;
}

/// Bytes per texel of a colour format of the table (0 for any other format).
pub fn texel_bytes(format: vk::Format) -> u64 {
    match format {
        f if f == <[f32; 4] as Texel>::FORMAT => <[f32; 4] as Texel>::BYTES,
        f if f == <f32 as Texel>::FORMAT => <f32 as Texel>::BYTES,
        f if f == <[u16; 4] as Texel>::FORMAT => <[u16; 4] as Texel>::BYTES,
        _ => 0,
    }
}

/// A texel type of its own for each kind of target (a newtype over its layout): a
/// `Target<Normal>` cannot be handed where a `Target<Albedo>` is read, nor a sun shadow where a
/// sky visibility is, though their formats are one.
macro_rules! texel {
    ($(#[$doc:meta])* $name:ident($inner:ty) = $format:expr) => {
        $(#[$doc])*
        #[repr(transparent)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name(pub $inner);

        impl Texel for $name {
            const FORMAT: vk::Format = $format;
        }
    };
}

/// The four floats of an RGBA32F texel type, and its rgb.
pub trait Rgba: Copy {
    fn rgba(self) -> [f32; 4];
    fn rgb(self) -> [f32; 3] {
        let [r, g, b, _] = self.rgba();
        [r, g, b]
    }
}

macro_rules! rgba {
    ($($name:ident),*) => {
        $(impl Rgba for $name {
            fn rgba(self) -> [f32; 4] {
                self.0
            }
        })*
    };
}

// The table: what each target holds. Targets are linear f32 throughout (the thesis's 8-bit
// textures were one of its faults); 8 bits only at explicit I/O edges.
texel!(
    /// Digital view albedo: linear rgb; w 1 on the scene, 2 on an inserted object, 0 on background.
    Albedo([f32; 4]) = vk::Format::R32G32B32A32_SFLOAT
);
texel!(
    /// World-space unit normal; w 1 on foreground, 0 on background.
    Normal([f32; 4]) = vk::Format::R32G32B32A32_SFLOAT
);
texel!(
    /// World position; w the view depth along the camera axis.
    Position([f32; 4]) = vk::Format::R32G32B32A32_SFLOAT
);
texel!(
    /// The sun shadow `s`.
    SunShadow(f32) = vk::Format::R32_SFLOAT
);
texel!(
    /// The sky visibility `c` (additively blended by batches of hemisphere lights).
    SkyVisibility(f32) = vk::Format::R32_SFLOAT
);
texel!(
    /// Four lanes of the sky visibility under `--sky auto`'s candidate shapes
    /// (`passes::sky_candidates`), additively blended like `SkyVisibility`.
    SkyCandidates([f32; 4]) = vk::Format::R32G32B32A32_SFLOAT
);
texel!(
    /// Camera-view radiance, linear rgb (a = 1).
    Radiance([f32; 4]) = vk::Format::R32G32B32A32_SFLOAT
);
texel!(
    /// The insertion's visibilities: (s_before, s_after, c_before, c_after), and the thesis's
    /// cosine-free sky term (c'_before, c'_after, 0, 0).
    InsertVisibility([f32; 4]) = vk::Format::R32G32B32A32_SFLOAT
);
texel!(
    /// The real-time loop's composited frame, linear rgb (a = 1).
    Frame([f32; 4]) = vk::Format::R32G32B32A32_SFLOAT
);

rgba!(Albedo, Normal, Position, SkyCandidates, Radiance, InsertVisibility, Frame);

/// Material textures: linear RGBA as half-float bits (`half::f16::to_bits`).
pub type Material = [u16; 4];

/// The subresource range of a whole single-layer colour image.
pub const COLOUR_LAYER0: vk::ImageSubresourceRange = vk::ImageSubresourceRange {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    base_mip_level: 0,
    level_count: 1,
    base_array_layer: 0,
    layer_count: 1,
};

/// Depth buffers and shadow maps (sampled with a compare sampler: 2x2 PCF).
pub const DEPTH: vk::Format = vk::Format::D32_SFLOAT;

/// One pixel of the loop's capture surface (`capture_surface.comp`, written once per loop):
/// `[rho.r, rho.g, rho.b, c, n.x, n.y, n.z, 0]`, with `c < 0` on background and n unit.
pub type Surface = [f32; 8];

/// Bytes per pixel of one loop capture slot: the radiance, then `s`.
pub const CAPTURE_BYTES_PER_PIXEL: u64 = <Radiance as Texel>::BYTES + <SunShadow as Texel>::BYTES;

/// Vertex attributes of `scene::Vertex` (position, normal, uv), at these byte offsets.
pub const VERTEX_ATTRIBUTES: [(vk::Format, u32); 3] =
    [(vk::Format::R32G32B32_SFLOAT, 0), (vk::Format::R32G32B32_SFLOAT, 12), (vk::Format::R32G32_SFLOAT, 24)];

/// What a device must support for these formats, checked before it is picked (`vk::unsuitable`).
pub const REQUIRED: [(vk::Format, vk::FormatFeatureFlags, &str); 4] = [
    (
        <SkyVisibility as Texel>::FORMAT,
        vk::FormatFeatureFlags::COLOR_ATTACHMENT_BLEND,
        "additive blending on R32_SFLOAT",
    ),
    // Blending: the real-time loop adds its bounce light onto the camera view.
    (
        <Radiance as Texel>::FORMAT,
        vk::FormatFeatureFlags::from_raw(
            vk::FormatFeatureFlags::COLOR_ATTACHMENT.as_raw() | vk::FormatFeatureFlags::COLOR_ATTACHMENT_BLEND.as_raw(),
        ),
        "R32G32B32A32_SFLOAT targets with blending",
    ),
    // Depth compares with LINEAR filtering (PCF) need no FILTER_LINEAR bit: the spec's filter
    // rule (VUID-vkCmdDraw-magFilter-04553) applies to compareEnable = FALSE only.
    (
        DEPTH,
        vk::FormatFeatureFlags::from_raw(
            vk::FormatFeatureFlags::SAMPLED_IMAGE.as_raw() | vk::FormatFeatureFlags::DEPTH_STENCIL_ATTACHMENT.as_raw(),
        ),
        "sampled D32_SFLOAT depth attachments",
    ),
    (
        <Material as Texel>::FORMAT,
        vk::FormatFeatureFlags::SAMPLED_IMAGE_FILTER_LINEAR,
        "R16G16B16A16_SFLOAT textures with linear filtering",
    ),
];

#[cfg(test)]
mod tests {
    use super::*;

    /// Bytes per texel of a Vulkan format, from the spec's format table (the formats used here).
    fn format_bytes(f: vk::Format) -> u64 {
        match f {
            vk::Format::R32G32B32A32_SFLOAT => 16,
            vk::Format::R16G16B16A16_SFLOAT => 8,
            vk::Format::R32_SFLOAT | vk::Format::R8G8B8A8_SRGB | vk::Format::D32_SFLOAT => 4,
            other => panic!("format {other:?} is not in this table"),
        }
    }

    fn check<T: Texel>() {
        assert_eq!(T::BYTES, format_bytes(T::FORMAT), "{:?}", T::FORMAT);
    }

    #[test]
    fn texel_sizes_match_their_formats() {
        check::<Albedo>();
        check::<Normal>();
        check::<Position>();
        check::<SunShadow>();
        check::<SkyVisibility>();
        check::<SkyCandidates>();
        check::<Radiance>();
        check::<InsertVisibility>();
        check::<Frame>();
        check::<Material>();
        assert_eq!(CAPTURE_BYTES_PER_PIXEL, 20);
        assert_eq!(texel_bytes(<Radiance as Texel>::FORMAT), 16);
        assert_eq!(texel_bytes(<SunShadow as Texel>::FORMAT), 4);
        assert_eq!(texel_bytes(<Material as Texel>::FORMAT), 8);
        assert_eq!(texel_bytes(DEPTH), 0);
        assert_eq!(std::mem::size_of::<Surface>(), 32);
        assert_eq!(std::mem::size_of::<sunsky_io::scene::Vertex>(), 32);
    }
}
