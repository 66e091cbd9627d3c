//! A scene on the GPU: one vertex buffer and one index buffer for all meshes, and one sampled
//! texture per material (a 1x1 white one where a material has none). All of it is created
//! through the image pool at load time, before the pool is frozen.

use crate::pool::{BufferId, ImageDesc, ImageId, ImagePool, PoolError};
use crate::readback::{CommandRing, SubmitError};
use ash::vk;
use gpu_allocator::MemoryLocation;
use sunsky_io::scene::{Scene, Vertex};

#[derive(Debug, thiserror::Error)]
pub enum UploadError {
    #[error(transparent)]
    Pool(#[from] PoolError),
    #[error(transparent)]
    Submit(#[from] SubmitError),
    #[error("Vulkan: {0}")]
    Vk(#[from] vk::Result),
}

#[derive(Clone, Copy, Debug)]
pub struct MeshDraw {
    pub first_index: u32,
    pub index_count: u32,
    pub vertex_offset: i32,
    pub material: usize,
    /// Drawn as the inserted object (the G-buffer marks its pixels).
    pub is_object: bool,
}

#[derive(Clone, Copy, Debug)]
pub struct MaterialGpu {
    pub colour: [f32; 3],
    pub texture: ImageId,
}

pub struct GpuScene {
    pub vertex_buffer: vk::Buffer,
    /// The pool buffer behind `vertex_buffer` (host-visible: a moved object is rewritten in place).
    pub vertex_buffer_id: BufferId,
    /// First vertex of each mesh in `vertex_buffer`.
    pub mesh_first_vertex: Vec<usize>,
    pub index_buffer: vk::Buffer,
    pub draws: Vec<MeshDraw>,
    pub materials: Vec<MaterialGpu>,
    pub triangles: usize,
}

impl GpuScene {
    /// Uploads `scene`; meshes from index `object_from` on are marked as the inserted object.
    pub fn upload(pool: &mut ImagePool, ring: &mut CommandRing, scene: &Scene) -> Result<Self, UploadError> {
        Self::upload_marked(pool, ring, scene, usize::MAX)
    }

    pub fn upload_marked(
        pool: &mut ImagePool,
        ring: &mut CommandRing,
        scene: &Scene,
        object_from: usize,
    ) -> Result<Self, UploadError> {
        let mut vertices: Vec<Vertex> = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        let mut draws = Vec::new();
        let mut mesh_first_vertex = Vec::new();
        for (mi, m) in scene.meshes.iter().enumerate() {
            mesh_first_vertex.push(vertices.len());
            draws.push(MeshDraw {
                first_index: indices.len() as u32,
                index_count: m.indices.len() as u32,
                vertex_offset: vertices.len() as i32,
                material: m.material,
                is_object: mi >= object_from,
            });
            vertices.extend_from_slice(&m.vertices);
            indices.extend_from_slice(&m.indices);
        }
        let vb = pool.create_buffer(
            "scene vertices",
            std::mem::size_of_val(vertices.as_slice()) as u64,
            vk::BufferUsageFlags::VERTEX_BUFFER,
            MemoryLocation::CpuToGpu,
        )?;
        pool.buffer_mut(vb).mapped_mut().copy_from_slice(bytemuck::cast_slice(&vertices));
        let ib = pool.create_buffer(
            "scene indices",
            std::mem::size_of_val(indices.as_slice()) as u64,
            vk::BufferUsageFlags::INDEX_BUFFER,
            MemoryLocation::CpuToGpu,
        )?;
        pool.buffer_mut(ib).mapped_mut().copy_from_slice(bytemuck::cast_slice(&indices));

        let white = sunsky_io::scene::Texture { width: 1, height: 1, rgba8_srgb: vec![255; 4] };
        let mut materials = Vec::new();
        let mut staging = Vec::new();
        let cb = ring.begin()?;
        let core = pool.core().clone();
        for (i, mat) in scene.materials.iter().enumerate() {
            let tex = mat.texture.as_ref().unwrap_or(&white);
            let img = pool.create_image(
                &format!("material {i} texture"),
                ImageDesc {
                    width: tex.width,
                    height: tex.height,
                    layers: 1,
                    format: <crate::formats::Material as crate::formats::Texel>::FORMAT,
                    usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
                    per_layer_views: false,
                    host_visible: false,
                },
            )?;
            let texels = linear_texels(&tex.rgba8_srgb);
            let sb = pool.create_buffer(
                "texture upload",
                std::mem::size_of_val(texels.as_slice()) as u64,
                vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::CpuToGpu,
            )?;
            pool.buffer_mut(sb).mapped_mut().copy_from_slice(bytemuck::cast_slice(&texels));
            staging.push(sb);
            let image = pool.image(img).image;
            let range = crate::formats::COLOUR_LAYER0;
            let to_dst = vk::ImageMemoryBarrier::default()
                .image(image)
                .old_layout(vk::ImageLayout::UNDEFINED)
                .new_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
                .dst_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .subresource_range(range);
            let to_read = vk::ImageMemoryBarrier::default()
                .image(image)
                .old_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
                .new_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)
                .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
                .dst_access_mask(vk::AccessFlags::SHADER_READ)
                .subresource_range(range);
            let region = vk::BufferImageCopy {
                image_subresource: vk::ImageSubresourceLayers {
                    aspect_mask: vk::ImageAspectFlags::COLOR,
                    mip_level: 0,
                    base_array_layer: 0,
                    layer_count: 1,
                },
                image_extent: vk::Extent3D { width: tex.width, height: tex.height, depth: 1 },
                ..Default::default()
            };
            // SAFETY: `cb` is recording; the image and the upload buffer are live pool objects,
            // the upload holds exactly the texture's texels, and the barriers take the image from
            // UNDEFINED to TRANSFER_DST to SHADER_READ_ONLY around the copy.
            unsafe {
                let d = &core.device;
                d.cmd_pipeline_barrier(
                    cb,
                    vk::PipelineStageFlags::TOP_OF_PIPE,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &[to_dst],
                );
                d.cmd_copy_buffer_to_image(
                    cb,
                    pool.buffer(sb).buffer,
                    image,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &[region],
                );
                d.cmd_pipeline_barrier(
                    cb,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::PipelineStageFlags::FRAGMENT_SHADER,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &[to_read],
                );
            }
            materials.push(MaterialGpu { colour: mat.colour, texture: img });
        }
        let v = ring.submit(cb)?;
        ring.wait(v)?;
        for sb in staging {
            pool.release_buffer(sb);
        }
        Ok(GpuScene {
            vertex_buffer: pool.buffer(vb).buffer,
            vertex_buffer_id: vb,
            mesh_first_vertex,
            index_buffer: pool.buffer(ib).buffer,
            draws,
            materials,
            triangles: indices.len() / 3,
        })
    }
}

/// A texture's 8-bit sRGB texels as linear half floats (`formats::Material`): colour through
/// the exact sRGB curve, alpha linear (`colour::srgb_decode`; a table of the 256 values).
pub fn linear_texels(rgba8_srgb: &[u8]) -> Vec<crate::formats::Material> {
    let f16 = |x: f32| half::f16::from_f32(x).to_bits();
    let colour: [u16; 256] = std::array::from_fn(|v| f16(sunsky_model::colour::srgb_decode(v as f32 / 255.0)));
    rgba8_srgb
        .chunks_exact(4)
        .map(|p| [colour[p[0] as usize], colour[p[1] as usize], colour[p[2] as usize], f16(p[3] as f32 / 255.0)])
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn textures_decode_exactly_to_half_floats() {
        let t = super::linear_texels(&[0, 60, 110, 255, 200, 255, 1, 128]);
        let back = |b: u16| half::f16::from_bits(b).to_f32();
        for (got, v) in [(t[0][0], 0u8), (t[0][1], 60), (t[0][2], 110), (t[1][0], 200), (t[1][2], 1)] {
            let want = sunsky_model::colour::srgb_decode(v as f32 / 255.0);
            // Half floats round to 11 significant bits: within 2^-11 of the value.
            assert!((back(got) - want).abs() <= want.max(6.2e-5) / 2048.0, "{v}: {} vs {want}", back(got));
        }
        assert_eq!(back(t[0][3]), 1.0);
        assert!((back(t[1][3]) - 128.0 / 255.0).abs() < 1e-3);
    }
}
