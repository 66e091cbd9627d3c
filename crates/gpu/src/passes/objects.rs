//! The Vulkan objects every pass owns, in one owner with one `Drop`: its pipelines, their
//! pipeline layout, one descriptor-set layout with a pool holding exactly its sets, the
//! samplers the sets bind, and the shader modules. A pass builds it step by step
//! (`sampler`, `sets`, `layout`, `pipeline`, `module`); a step that fails leaves the object to
//! drop what was made so far, so no failure leaks.
//!
//! Drop order: pipelines, pipeline layout, descriptor pool (frees the sets), set layout,
//! samplers, shader modules. Destroying a null handle is a no-op in Vulkan, so a partly built
//! owner drops safely.

use super::sync::{pipeline_stages, Resource, Use};
use crate::pool::PoolImage;
use crate::vk::VulkanCore;
use ash::vk;
use std::sync::Arc;

/// One resource of a descriptor set, at the binding of its position in the set's list.
#[derive(Clone, Copy)]
pub enum Binding<'a> {
    /// A render target, sampled in GENERAL layout.
    Image(&'a PoolImage),
    /// A material texture, in SHADER_READ_ONLY_OPTIMAL layout.
    Texture(&'a PoolImage),
    Sampler(vk::Sampler),
    Storage(vk::Buffer),
    /// A uniform buffer's first `range` bytes. Lavapipe loads a uniform buffer's values
    /// with vector gathers but a storage buffer's one lane and one component at a time, in a
    /// branchy loop: a table every invocation reads in its inner loop (light records) is
    /// 5-6x faster as a uniform buffer (docs/photo-speed.md).
    Uniform {
        buffer: vk::Buffer,
        range: u64,
    },
    /// A window of `range` bytes into a uniform buffer, placed by a dynamic offset when the
    /// set is bound (`UNIFORM_BUFFER_DYNAMIC`): a table too large for one uniform range.
    UniformWindow {
        buffer: vk::Buffer,
        range: u64,
    },
}

impl Binding<'_> {
    fn ty(&self) -> vk::DescriptorType {
        match self {
            Binding::Image(_) | Binding::Texture(_) => vk::DescriptorType::SAMPLED_IMAGE,
            Binding::Sampler(_) => vk::DescriptorType::SAMPLER,
            Binding::Storage(_) => vk::DescriptorType::STORAGE_BUFFER,
            Binding::Uniform { .. } => vk::DescriptorType::UNIFORM_BUFFER,
            Binding::UniformWindow { .. } => vk::DescriptorType::UNIFORM_BUFFER_DYNAMIC,
        }
    }

    fn buffer(&self) -> Option<vk::DescriptorBufferInfo> {
        match *self {
            Binding::Storage(buffer) => Some(vk::DescriptorBufferInfo { buffer, offset: 0, range: vk::WHOLE_SIZE }),
            Binding::Uniform { buffer, range } | Binding::UniformWindow { buffer, range } => {
                Some(vk::DescriptorBufferInfo { buffer, offset: 0, range })
            }
            _ => None,
        }
    }
}

/// How a sampler filters: `Nearest` for G-buffer fetches; `Compare` for shadow maps (depth
/// compare with bilinear filtering: 2x2 percentage-closer filtering, so `s` and each `V_i` are
/// fractions at shadow edges instead of staircases); `Repeat` for material textures (they tile
/// and are filtered; the G-buffer itself never is).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplerKind {
    Nearest,
    Compare,
    Repeat,
}

pub struct PassObjects {
    core: Arc<VulkanCore>,
    pub pipelines: Vec<vk::Pipeline>,
    pub layout: vk::PipelineLayout,
    descriptor_pool: vk::DescriptorPool,
    set_layout: vk::DescriptorSetLayout,
    pub sets: Vec<vk::DescriptorSet>,
    /// Per set, what its shaders read (`reads`).
    set_reads: Vec<Vec<(Resource, Use)>>,
    all_reads: Vec<(Resource, Use)>,
    samplers: Vec<vk::Sampler>,
    modules: Vec<vk::ShaderModule>,
    /// `fullscreen.vert`, once the pass has a fullscreen pipeline (it is in `modules` too).
    fullscreen_vert: Option<vk::ShaderModule>,
}

impl PassObjects {
    pub fn new(core: Arc<VulkanCore>) -> Self {
        PassObjects {
            core,
            pipelines: vec![],
            layout: vk::PipelineLayout::null(),
            descriptor_pool: vk::DescriptorPool::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            sets: vec![],
            set_reads: vec![],
            all_reads: vec![],
            samplers: vec![],
            modules: vec![],
            fullscreen_vert: None,
        }
    }

    pub fn core(&self) -> &Arc<VulkanCore> {
        &self.core
    }

    /// A sampler of `kind`, owned by the pass.
    pub fn sampler(&mut self, kind: SamplerKind) -> Result<vk::Sampler, vk::Result> {
        let (filter, address) = match kind {
            SamplerKind::Nearest => (vk::Filter::NEAREST, vk::SamplerAddressMode::CLAMP_TO_EDGE),
            SamplerKind::Compare => (vk::Filter::LINEAR, vk::SamplerAddressMode::CLAMP_TO_EDGE),
            SamplerKind::Repeat => (vk::Filter::LINEAR, vk::SamplerAddressMode::REPEAT),
        };
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(filter)
            .min_filter(filter)
            .address_mode_u(address)
            .address_mode_v(address)
            .address_mode_w(address)
            .compare_enable(kind == SamplerKind::Compare)
            .compare_op(vk::CompareOp::LESS_OR_EQUAL)
            .max_lod(0.0);
        // SAFETY: a complete sampler description on a live device.
        let s = unsafe { self.core.device.create_sampler(&info, None)? };
        self.samplers.push(s);
        Ok(s)
    }

    /// What set `set`'s shaders read: its sampled images, storage and uniform buffers, in the set's
    /// stages (`sync`). Storage buffers count as read; a pass that writes one declares that
    /// write itself (`Use::ShaderWrite`).
    pub fn reads(&self, set: usize) -> &[(Resource, Use)] {
        &self.set_reads[set]
    }

    /// What every set's shaders read (a pass that binds one set per material).
    pub fn reads_all(&self) -> &[(Resource, Use)] {
        &self.all_reads
    }

    /// The shader module of embedded SPIR-V `spv`, owned by the pass.
    pub fn module(&mut self, spv: &[u8]) -> Result<vk::ShaderModule, vk::Result> {
        let words = crate::shaders::words(spv);
        let info = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: `words` is SPIR-V compiled by build.rs (tests/shaders.rs validates each module).
        let m = unsafe { self.core.device.create_shader_module(&info, None)? };
        self.modules.push(m);
        Ok(m)
    }

    /// The set layout of `types` (bindings 0.. for `stage`) and one set per entry of `sets`,
    /// each written with its own resources (of those types, in that order).
    pub fn sets(
        &mut self,
        stage: vk::ShaderStageFlags,
        types: &[vk::DescriptorType],
        sets: &[Vec<Binding<'_>>],
    ) -> Result<(), vk::Result> {
        assert!(sets.iter().all(|s| s.iter().map(Binding::ty).eq(types.iter().copied())), "bindings of another layout");
        let read = Use::ShaderRead(pipeline_stages(stage));
        self.set_reads = sets
            .iter()
            .map(|set| {
                set.iter()
                    .filter_map(|b| match b {
                        Binding::Image(i) | Binding::Texture(i) => Some((Resource::Image(i.image), read)),
                        Binding::Storage(buffer)
                        | Binding::Uniform { buffer, .. }
                        | Binding::UniformWindow { buffer, .. } => Some((Resource::Buffer(*buffer), read)),
                        Binding::Sampler(_) => None,
                    })
                    .collect()
            })
            .collect();
        self.all_reads.clear();
        for r in self.set_reads.iter().flatten() {
            if !self.all_reads.contains(r) {
                self.all_reads.push(*r);
            }
        }
        let d = &self.core.device;
        let layout_bindings: Vec<_> = types
            .iter()
            .enumerate()
            .map(|(i, &ty)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(i as u32)
                    .descriptor_type(ty)
                    .descriptor_count(1)
                    .stage_flags(stage)
            })
            .collect();
        // SAFETY: the binding array lives until the call returns.
        self.set_layout = unsafe {
            d.create_descriptor_set_layout(
                &vk::DescriptorSetLayoutCreateInfo::default().bindings(&layout_bindings),
                None,
            )?
        };
        // The pool holds exactly these sets (a pool needs room for at least one).
        let n = sets.len().max(1) as u32;
        let mut sizes: Vec<vk::DescriptorPoolSize> = vec![];
        for &ty in types {
            match sizes.iter_mut().find(|s| s.ty == ty) {
                Some(s) => s.descriptor_count += n,
                None => sizes.push(vk::DescriptorPoolSize { ty, descriptor_count: n }),
            }
        }
        // SAFETY: the size array lives until the call returns.
        self.descriptor_pool = unsafe {
            d.create_descriptor_pool(&vk::DescriptorPoolCreateInfo::default().max_sets(n).pool_sizes(&sizes), None)?
        };
        if sets.is_empty() {
            return Ok(());
        }
        let layouts = vec![self.set_layout; sets.len()];
        // SAFETY: the pool was sized for exactly these sets of this layout.
        self.sets = unsafe {
            d.allocate_descriptor_sets(
                &vk::DescriptorSetAllocateInfo::default().descriptor_pool(self.descriptor_pool).set_layouts(&layouts),
            )?
        };
        for (&set, bindings) in self.sets.iter().zip(sets) {
            let images: Vec<[vk::DescriptorImageInfo; 1]> = bindings
                .iter()
                .map(|b| {
                    let view = |i: &PoolImage, layout| vk::DescriptorImageInfo {
                        sampler: vk::Sampler::null(),
                        image_view: i.view,
                        image_layout: layout,
                    };
                    [match b {
                        Binding::Image(i) => view(i, vk::ImageLayout::GENERAL),
                        Binding::Texture(i) => view(i, vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL),
                        Binding::Sampler(s) => vk::DescriptorImageInfo { sampler: *s, ..Default::default() },
                        _ => vk::DescriptorImageInfo::default(),
                    }]
                })
                .collect();
            let buffers: Vec<[vk::DescriptorBufferInfo; 1]> =
                bindings.iter().map(|b| [b.buffer().unwrap_or_default()]).collect();
            let writes: Vec<_> = bindings
                .iter()
                .enumerate()
                .map(|(i, b)| {
                    let w =
                        vk::WriteDescriptorSet::default().dst_set(set).dst_binding(i as u32).descriptor_type(b.ty());
                    match b.buffer() {
                        Some(_) => w.buffer_info(&buffers[i]),
                        None => w.image_info(&images[i]),
                    }
                })
                .collect();
            // SAFETY: every write names a live view, sampler or buffer of the right type for its
            // binding (asserted above); the sets are not in use by any command yet.
            unsafe { d.update_descriptor_sets(&writes, &[]) };
        }
        Ok(())
    }

    /// The pipeline layout over the set layout, with `push_bytes` of push constants for
    /// `push_stage`.
    pub fn layout(&mut self, push_stage: vk::ShaderStageFlags, push_bytes: usize) -> Result<(), vk::Result> {
        let sl = [self.set_layout];
        let ranges = [vk::PushConstantRange { stage_flags: push_stage, offset: 0, size: push_bytes as u32 }];
        // SAFETY: the set layout is live (made by `sets`); the arrays live until the call returns.
        self.layout = unsafe {
            self.core.device.create_pipeline_layout(
                &vk::PipelineLayoutCreateInfo::default().set_layouts(&sl).push_constant_ranges(&ranges),
                None,
            )?
        };
        Ok(())
    }

    /// Keeps `pipeline` (made with `self.layout`) and returns it.
    pub fn keep(&mut self, pipeline: vk::Pipeline) -> vk::Pipeline {
        self.pipelines.push(pipeline);
        pipeline
    }

    /// A fullscreen-triangle pipeline with this pass's layout: `fullscreen.vert` (made once per
    /// pass) and the fragment shader `frag`, writing colour targets of `formats` (added into
    /// them when `additive`: the sky-visibility batches).
    pub fn fullscreen_pipeline(
        &mut self,
        frag: &[u8],
        formats: &[vk::Format],
        additive: bool,
    ) -> Result<vk::Pipeline, vk::Result> {
        let vert = match self.fullscreen_vert {
            Some(v) => v,
            None => {
                let v = self.module(crate::shaders::FULLSCREEN_VERT.1)?;
                *self.fullscreen_vert.insert(v)
            }
        };
        let frag = self.module(frag)?;
        let desc = super::PipelineDesc {
            vert,
            frag: Some(frag),
            layout: self.layout,
            colour_formats: formats,
            depth_format: None,
            vertex_stride: 0,
            attributes: &[],
            additive,
        };
        let p = super::graphics_pipeline(&self.core, &desc)?;
        Ok(self.keep(p))
    }

    /// A compute pipeline of `module` with this pass's layout.
    pub fn compute_pipeline(&mut self, module: vk::ShaderModule) -> Result<vk::Pipeline, vk::Result> {
        self.compute_pipeline_with(module, &[])
    }

    /// As `compute_pipeline`, with specialisation constant i (`constant_id = i`, a 32-bit
    /// integer) set to `constants[i]`.
    pub fn compute_pipeline_with(
        &mut self,
        module: vk::ShaderModule,
        constants: &[u32],
    ) -> Result<vk::Pipeline, vk::Result> {
        let entries: Vec<vk::SpecializationMapEntry> = (0..constants.len() as u32)
            .map(|i| vk::SpecializationMapEntry { constant_id: i, offset: 4 * i, size: 4 })
            .collect();
        let data: &[u8] = bytemuck::cast_slice(constants);
        let spec = vk::SpecializationInfo::default().map_entries(&entries).data(data);
        let mut stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(c"main");
        if !constants.is_empty() {
            stage = stage.specialization_info(&spec);
        }
        let info = vk::ComputePipelineCreateInfo::default().stage(stage).layout(self.layout);
        // SAFETY: the module and layout are live and were made for each other (the shader's
        // bindings and push block are this layout's).
        let p = unsafe { self.core.device.create_compute_pipelines(vk::PipelineCache::null(), &[info], None) }
            .map_err(|(_, e)| e)?[0];
        Ok(self.keep(p))
    }
}

impl Drop for PassObjects {
    fn drop(&mut self) {
        let d = &self.core.device;
        // SAFETY: the pass's owner waited for the last submission that used these objects (the
        // renderers wait for their ring before their parts drop); each is destroyed once, in
        // the documented order, and null handles (a partly built pass) are no-ops.
        unsafe {
            for &p in &self.pipelines {
                d.destroy_pipeline(p, None);
            }
            d.destroy_pipeline_layout(self.layout, None);
            d.destroy_descriptor_pool(self.descriptor_pool, None);
            d.destroy_descriptor_set_layout(self.set_layout, None);
            for &s in &self.samplers {
                d.destroy_sampler(s, None);
            }
            for &m in &self.modules {
                d.destroy_shader_module(m, None);
            }
        }
    }
}
