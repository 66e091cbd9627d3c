//! Object insertion on the GPU: the after view (the scene with the object, a G-buffer whose
//! albedo w = 2 marks object pixels) and its visibilities before and after the object is there
//! (`insert_visibility.frag`: V = V_scene x V_object per light, from the scene's cached maps and
//! maps of the object alone). The CPU composite (`insert::composite`) and the loop's GPU
//! composite read them.
//!
//! `Insertion` owns the insertion pass, the after view's G-buffer pass, its targets (the scene's
//! cached sun and hemisphere maps, the object's, the after view, two visibility targets, their
//! staging buffers) and two scenes on the GPU (the object alone, and scene + object), whose
//! vertices are rewritten in place when the object moves: no allocation.
//!
//! Caching: the scene's hemisphere maps depend on nothing that changes and are rendered once;
//! the sun maps when the sun changes; the object's hemisphere maps only when it moves. All maps
//! cover the scene's own bounding sphere (the context's footprint), so the camera view and the
//! estimate do not depend on where the object is; an object (or a move) that leaves that
//! footprint is refused.
//!
//! Drop (fields in declaration order): the insertion pass, then the after view's G-buffer pass.
//! Targets and scene buffers are pool handles; the pool drops after this, with the context.

use super::context::{ContextBuilder, RenderContext, SUN_INDEX};
use super::{FrameParams, RenderConfig, RenderError, Renderer};
use ash::vk;
use glam::Vec3;
use std::sync::Arc;
use sunsky_gpu::formats::{Albedo, InsertVisibility, Normal, Position, Rgba};
use sunsky_gpu::gpu_scene::GpuScene;
use sunsky_gpu::passes::digital_view::{DigitalViewPass, DigitalViewTargets};
use sunsky_gpu::passes::insertion::{InsertInputs, InsertPush, InsertionPass};
use sunsky_gpu::passes::shadow::ShadowPath;
use sunsky_gpu::passes::sync::Use;
use sunsky_gpu::pool::{ImageDesc, ImageId, Staging, Target};
use sunsky_gpu::readback::{record_copy, record_host_read_barrier};
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::{Mesh, Scene, Vertex};
use sunsky_model::hemisphere::sky_weight;

/// Resolution cap of the insertion's cached hemisphere maps (two arrays of N layers; soft sky
/// shadows need less than the sun).
pub const INSERT_CACHE_RES: u32 = 512;

/// The object to insert: its mesh in world space at its initial place, and its albedo.
#[derive(Clone, Debug)]
pub struct InsertObject {
    pub mesh: Mesh,
    pub albedo: [f32; 3],
}

/// Counters of one insertion frame: which shadow maps were (re-)rendered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct InsertStats {
    pub scene_map_layers: u64,
    pub object_map_layers: u64,
    pub submissions: u64,
}

/// Textures of the after view (scene + object), read back from the pool.
#[derive(Clone, Debug)]
pub struct InsertCapture {
    pub albedo: Vec<[f32; 3]>,
    pub normal: Vec<[f32; 3]>,
    /// World position of each pixel (background: zero).
    pub position: Vec<[f32; 3]>,
    /// Pixel shows the inserted object.
    pub is_object: Vec<bool>,
    /// The sun shadow `s` without and with the object.
    pub sun_shadow_before: Vec<f32>,
    pub sun_shadow_after: Vec<f32>,
    /// The sky visibility `c` without and with the object.
    pub sky_visibility_before: Vec<f32>,
    pub sky_visibility_after: Vec<f32>,
    /// The thesis's sky term without the cosine, `c' = (1/N) sum V_i`, before and after.
    pub sky_fraction_before: Vec<f32>,
    pub sky_fraction_after: Vec<f32>,
}

#[derive(Clone, Copy, Debug)]
pub(super) struct InsertTargets {
    scene_maps: ImageId,
    object_maps: ImageId,
    pub(super) scene_sun: ImageId,
    pub(super) object_sun: ImageId,
    cache_res: u32,
    pub(super) albedo: Target<Albedo>,
    pub(super) normal: Target<Normal>,
    position: Target<Position>,
    depth: ImageId,
    /// (s_before, s_after, c_before, c_after).
    pub(super) vis0: Target<InsertVisibility>,
    /// The thesis's c' before and after.
    vis1: Target<InsertVisibility>,
    staging_albedo: Staging<Albedo>,
    staging_normal: Staging<Normal>,
    staging_position: Staging<Position>,
    staging_vis0: Staging<InsertVisibility>,
    staging_vis1: Staging<InsertVisibility>,
}

/// Pool resources made before the pool freezes.
pub(super) struct InsertParts {
    t: InsertTargets,
    object_scene: GpuScene,
    combined: GpuScene,
    combined_object_mesh: usize,
}

impl InsertParts {
    pub(super) fn create(b: &mut ContextBuilder, obj: &InsertObject, n: u32) -> Result<Self, RenderError> {
        if !(1..=b.core().limits.max_image_array_layers).contains(&n) {
            return Err(RenderError::Config(format!(
                "object insertion caches one shadow-map layer per hemisphere light: {n} lights exceed maxImageArrayLayers {}",
                b.core().limits.max_image_array_layers
            )));
        }
        let c: RenderConfig = b.config().clone();
        let scene: Scene = b.scene().clone();
        let (w, h, r) = (c.width, c.height, c.shadow_res);
        let cache_res = r.min(INSERT_CACHE_RES);
        let px = w as usize * h as usize;
        let none = vk::ImageUsageFlags::empty();
        let layered = |res: u32, layers: u32| ImageDesc { per_layer_views: true, ..ImageDesc::depth(res, res, layers) };
        let pool = &mut b.pool;
        let t = InsertTargets {
            scene_maps: pool.create_image("scene hemisphere shadow-map cache", layered(cache_res, n))?,
            object_maps: pool.create_image("object hemisphere shadow maps", layered(cache_res, n))?,
            scene_sun: pool.create_image("scene sun map cache", ImageDesc::depth(r, r, 1))?,
            object_sun: pool.create_image("object sun map", ImageDesc::depth(r, r, 1))?,
            cache_res,
            albedo: pool.create_target("after view albedo", w, h, none)?,
            normal: pool.create_target("after view normal", w, h, none)?,
            position: pool.create_target("after view position", w, h, none)?,
            depth: pool.create_image("after view depth buffer", ImageDesc::depth(w, h, 1))?,
            vis0: pool.create_target("after view s/c before/after", w, h, none)?,
            vis1: pool.create_target("after view thesis sky term", w, h, none)?,
            staging_albedo: pool.create_staging("after albedo readback", px)?,
            staging_normal: pool.create_staging("after normal readback", px)?,
            staging_position: pool.create_staging("after position readback", px)?,
            staging_vis0: pool.create_staging("after visibility readback", px)?,
            staging_vis1: pool.create_staging("after thesis sky readback", px)?,
        };
        let mut alone = Scene { meshes: vec![], materials: vec![], ..scene.clone() };
        alone.push_mesh("inserted object", obj.mesh.clone(), obj.albedo, None);
        let object_scene = GpuScene::upload_marked(&mut b.pool, &mut b.ring, &alone, 0)?;
        let mut both = scene;
        let combined_object_mesh = both.meshes.len();
        both.push_mesh("inserted object", obj.mesh.clone(), obj.albedo, None);
        let combined = GpuScene::upload_marked(&mut b.pool, &mut b.ring, &both, combined_object_mesh)?;
        Ok(InsertParts { t, object_scene, combined, combined_object_mesh })
    }
}

pub(super) struct Insertion {
    pub(super) pass: InsertionPass,
    after_view: DigitalViewPass,
    pub(super) t: InsertTargets,
    pub(super) object_scene: GpuScene,
    combined: GpuScene,
    combined_object_mesh: usize,
    lights: u32,
    /// The object's vertices at offset zero (its initial place).
    base: Vec<Vertex>,
    /// Sun direction the cached scene sun map (and the object's sun map) were rendered for.
    scene_cache: Option<Vec3>,
    /// The scene's hemisphere maps are rendered (they depend on nothing that changes).
    hemisphere_cached: bool,
    /// Offset the object maps were rendered for.
    object_at: Option<Vec3>,
    /// A frame was rendered (the staging buffers hold data).
    rendered: bool,
}

impl Insertion {
    pub(super) fn new(ctx: &RenderContext, parts: InsertParts, obj: InsertObject, n: u32) -> Result<Self, RenderError> {
        check_inside(&obj.mesh.vertices, Vec3::ZERO, ctx.centre, ctx.extent / 1.02)?;
        let (t, pool) = (parts.t, &ctx.pool);
        let pass = InsertionPass::new(
            ctx.core.clone(),
            &InsertInputs {
                albedo: pool.target(t.albedo),
                normal: pool.target(t.normal),
                position: pool.target(t.position),
                scene_maps: pool.image(t.scene_maps),
                object_maps: pool.image(t.object_maps),
                lights: pool.buffer(ctx.lights).buffer,
                scene_sun: pool.image(t.scene_sun),
                object_sun: pool.image(t.object_sun),
            },
        )?;
        let after_view = DigitalViewPass::new(ctx.core.clone(), pool, &parts.combined)?;
        Ok(Insertion {
            pass,
            after_view,
            t,
            object_scene: parts.object_scene,
            combined: parts.combined,
            combined_object_mesh: parts.combined_object_mesh,
            lights: n,
            base: obj.mesh.vertices,
            scene_cache: None,
            hemisphere_cached: false,
            object_at: None,
            rendered: false,
        })
    }

    /// Renders the after view with the object moved by `offset` from its initial place (see the
    /// module's caching rules). `p.lights` must be the count the insertion was made for.
    pub(super) fn render(
        &mut self,
        ctx: &mut RenderContext,
        p: &FrameParams,
        offset: Vec3,
    ) -> Result<InsertStats, RenderError> {
        if p.lights != self.lights {
            return Err(RenderError::Config(format!(
                "insertion was set up for {} lights, frame asks for {}",
                self.lights, p.lights
            )));
        }
        if !offset.is_finite() {
            return Err(RenderError::Config("object offset must be finite".into()));
        }
        p.check()?;
        check_inside(&self.base, offset, ctx.centre, ctx.extent / 1.02)?;
        ctx.ring.wait_all()?;
        let sun = p.sun_direction.normalize();
        ctx.write_lights(sun, p.lights, p.ref_lights, p.sky, p.sky_channel, p.sky_sun.unwrap_or(sun));
        let moved = self.object_at != Some(offset);
        if moved {
            // The ring is idle: rewrite the object's vertices in place in both (host-visible)
            // vertex buffers, with no allocation.
            let vsize = std::mem::size_of::<Vertex>();
            let first = self.combined.mesh_first_vertex[self.combined_object_mesh] * vsize;
            let n = self.base.len();
            for (buffer, start) in [(self.object_scene.vertex_buffer_id, 0), (self.combined.vertex_buffer_id, first)] {
                let bytes = &mut ctx.pool.buffer_mut(buffer).mapped_mut()[start..start + n * vsize];
                let dst: &mut [Vertex] = bytemuck::cast_slice_mut(bytes);
                for (d, v) in dst.iter_mut().zip(&self.base) {
                    *d = Vertex { position: (Vec3::from(v.position) + offset).into(), ..*v };
                }
            }
        }
        let mut stats = InsertStats::default();
        let before = ctx.ring.submissions;
        let ce = ctx.centre_extent();
        let res = ctx.config.shadow_res;
        let cres = self.t.cache_res;
        let cb = ctx.ring.begin()?;
        let (core, pool) = (ctx.core.clone(), &ctx.pool);
        let mut sync = ctx.sync.borrow_mut();
        let depth = Use::DepthAttachment;
        // Layer counts include sun maps. The maps are independent of each other.
        let sun_changed = self.scene_cache != Some(sun);
        if sun_changed {
            sync.pass(&core, cb, ctx.shadow.reads(), &[(ctx.image(self.t.scene_sun), depth)]);
            ctx.shadow.record_sun(cb, &ctx.gpu_scene, pool.image(self.t.scene_sun), res, ce, SUN_INDEX);
            stats.scene_map_layers += 1;
        }
        if !self.hemisphere_cached {
            sync.pass(&core, cb, ctx.shadow.reads(), &[(ctx.image(self.t.scene_maps), depth)]);
            let maps = pool.image(self.t.scene_maps);
            let cost = ctx.shadow.record_batch(cb, &ctx.gpu_scene, maps, cres, ce, 1, self.lights, ShadowPath::Layered);
            stats.scene_map_layers += cost.layers;
        }
        if moved || sun_changed {
            sync.pass(&core, cb, ctx.shadow.reads(), &[(ctx.image(self.t.object_sun), depth)]);
            ctx.shadow.record_sun(cb, &self.object_scene, pool.image(self.t.object_sun), res, ce, SUN_INDEX);
            stats.object_map_layers += 1;
        }
        if moved {
            sync.pass(&core, cb, ctx.shadow.reads(), &[(ctx.image(self.t.object_maps), depth)]);
            let maps = pool.image(self.t.object_maps);
            let cost =
                ctx.shadow.record_batch(cb, &self.object_scene, maps, cres, ce, 1, self.lights, ShadowPath::Layered);
            stats.object_map_layers += cost.layers;
        }
        let targets = DigitalViewTargets {
            albedo: pool.target(self.t.albedo),
            normal: pool.target(self.t.normal),
            position: pool.target(self.t.position),
            depth: pool.image(self.t.depth),
        };
        let colour = Use::ColourAttachment;
        let g_buffer = [
            (ctx.image(self.t.albedo.id()), colour),
            (ctx.image(self.t.normal.id()), colour),
            (ctx.image(self.t.position.id()), colour),
            (ctx.image(self.t.depth), depth),
        ];
        sync.pass(&core, cb, &[], &g_buffer);
        ctx.record_view(cb, &self.after_view, &self.combined, &targets, &p.camera);
        let (hemi_offset, hemi_bias) = ctx.shadow_offsets(cres);
        let (sun_offset, sun_bias) = ctx.shadow_offsets(res);
        let push = InsertPush {
            centre_extent: ce,
            shadow: [1.0, hemi_offset, hemi_bias, 0.0],
            batch: [0; 4], // `InsertionPass::record` sets it
            weight: [sky_weight(self.lights), sun_offset, sun_bias, 0.0],
            ..Default::default()
        };
        let vis = [(ctx.image(self.t.vis0.id()), colour), (ctx.image(self.t.vis1.id()), colour)];
        sync.pass(&core, cb, self.pass.reads(), &vis);
        self.pass.record(cb, pool.target(self.t.vis0), pool.target(self.t.vis1), self.lights, SUN_INDEX, &push);
        let t = self.t;
        let (reads, writes) = ctx.copy_uses(&[
            (t.albedo.id(), t.staging_albedo.id()),
            (t.normal.id(), t.staging_normal.id()),
            (t.position.id(), t.staging_position.id()),
            (t.vis0.id(), t.staging_vis0.id()),
            (t.vis1.id(), t.staging_vis1.id()),
        ]);
        sync.pass(&core, cb, &reads, &writes);
        drop(sync);
        record_copy(&core, cb, pool, t.albedo, t.staging_albedo);
        record_copy(&core, cb, pool, t.normal, t.staging_normal);
        record_copy(&core, cb, pool, t.position, t.staging_position);
        record_copy(&core, cb, pool, t.vis0, t.staging_vis0);
        record_copy(&core, cb, pool, t.vis1, t.staging_vis1);
        record_host_read_barrier(&core, cb);
        ctx.ring.submit(cb)?;
        ctx.ring.wait_all()?;
        self.scene_cache = Some(sun);
        self.hemisphere_cached = true;
        self.object_at = Some(offset);
        self.rendered = true;
        stats.submissions = ctx.ring.submissions - before;
        Ok(stats)
    }

    /// The last insertion frame's after-view textures (None before the first).
    pub(super) fn read(&self, ctx: &RenderContext) -> Option<InsertCapture> {
        if !self.rendered {
            return None;
        }
        let pool = &ctx.pool;
        let albedo = pool.texels(self.t.staging_albedo);
        let (v0, v1) = (pool.texels(self.t.staging_vis0), pool.texels(self.t.staging_vis1));
        fn rgb<T: Rgba>(v: &[T]) -> Vec<[f32; 3]> {
            v.iter().map(|c| c.rgb()).collect()
        }
        let pick = |v: &[InsertVisibility], k: usize| v.iter().map(|c| c.0[k]).collect::<Vec<f32>>();
        Some(InsertCapture {
            albedo: rgb(albedo),
            normal: rgb(pool.texels(self.t.staging_normal)),
            position: rgb(pool.texels(self.t.staging_position)),
            is_object: albedo.iter().map(|c| c.0[3] > 1.5).collect(),
            sun_shadow_before: pick(v0, 0),
            sun_shadow_after: pick(v0, 1),
            sky_visibility_before: pick(v0, 2),
            sky_visibility_after: pick(v0, 3),
            sky_fraction_before: pick(v1, 0),
            sky_fraction_after: pick(v1, 1),
        })
    }
}

/// A renderer that can also insert an object: the views, plus the insertion's passes and
/// targets. Its pool additionally holds the scene's cached shadow maps and the object's maps
/// for all N hemisphere lights plus the sun, and the after-view G-buffer.
///
/// Drop: waits for the ring's last value, then the insertion (its passes), then the renderer
/// (views, context), in declaration order.
pub struct InsertRenderer {
    pub(super) insertion: Insertion,
    pub(super) renderer: Renderer,
}

impl InsertRenderer {
    /// A renderer of `scene` that inserts `object` with `lights` hemisphere lights.
    pub fn new(
        core: Arc<VulkanCore>,
        scene: Scene,
        config: RenderConfig,
        object: InsertObject,
        lights: u32,
    ) -> Result<Self, RenderError> {
        Ok(Self::build(core, scene, config, object, lights, |_| Ok(()))?.0)
    }

    /// `new`, with more targets added by `extra` before the pool freezes (the loop's).
    pub(super) fn build<T>(
        core: Arc<VulkanCore>,
        scene: Scene,
        config: RenderConfig,
        object: InsertObject,
        lights: u32,
        extra: impl FnOnce(&mut ContextBuilder) -> Result<T, RenderError>,
    ) -> Result<(Self, T), RenderError> {
        let mut b = ContextBuilder::new(core, scene, config)?;
        let views = super::views::ViewTargets::create(&mut b)?;
        let parts = InsertParts::create(&mut b, &object, lights)?;
        let more = extra(&mut b)?;
        let renderer = Renderer::finish(b, views)?;
        let insertion = Insertion::new(&renderer.ctx, parts, object, lights)?;
        Ok((InsertRenderer { insertion, renderer }, more))
    }

    /// The digital and camera views (`Renderer::render_frame`).
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }
    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.renderer
    }

    /// Renders the after view with the object moved by `offset` from its initial place: the
    /// scene's maps come from the cache (rendered only when the sun changes), the object's maps
    /// are re-rendered only when it moves. `p.lights` must be the count given to `new`.
    pub fn render_insert(&mut self, p: &FrameParams, offset: Vec3) -> Result<InsertStats, RenderError> {
        self.insertion.render(&mut self.renderer.ctx, p, offset)
    }

    /// The last insertion frame's after-view textures.
    pub fn read_insert(&self) -> Option<InsertCapture> {
        self.insertion.read(&self.renderer.ctx)
    }
}

impl Drop for InsertRenderer {
    fn drop(&mut self) {
        // The insertion's passes drop first: wait for the ring that used them.
        self.renderer.ctx.ring.wait_before_drop();
    }
}

/// The object's vertices moved by `offset` must lie inside the shadow maps' sphere.
fn check_inside(vertices: &[Vertex], offset: Vec3, centre: Vec3, radius: f32) -> Result<(), RenderError> {
    let far = vertices.iter().map(|v| (Vec3::from(v.position) + offset - centre).length()).fold(0.0f32, f32::max);
    if far > radius {
        return Err(RenderError::Config(format!(
            "the object reaches {far:.2} from the scene's centre {centre}, outside the shadow maps' footprint (radius {radius:.2}): move it into the scene"
        )));
    }
    Ok(())
}
