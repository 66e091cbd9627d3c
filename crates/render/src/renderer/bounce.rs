//! Bounce light from the twin (issue 17): per point, the irradiance that reached it after one
//! or more reflections off the twin, per unit La (`b_sky`) and per unit Ld (`b_sun`), RGB,
//! normalised like the sky visibility `c`. The model becomes
//! `L = rho/pi (La (c + b_sky) + Ld (s max(0, n.l) + b_sun))`.
//!
//! Method: radiosity on the texels of per-direction maps.
//! 1. Bounce maps: the twin rendered orthographically from M directions d_i spread uniformly
//!    over the whole sphere (`hemisphere::sphere_directions`, each worth 4 pi / M), plus the
//!    sun, keeping only faces that look away from the map's eye (`bounce_surfel.frag`). Each
//!    texel is a surfel: position (from its depth), normal, albedo. Lower directions matter: a
//!    wall gets light from the sunlit ground below its horizon.
//! 2. Direct light at every surfel y: `R0(y) = rho (c(y), s(y) max(0, n.l))`, with c and s
//!    looked up in the same maps (an occluder's near face is kept, so they serve as shadow
//!    maps, without self-shadowing); with `SunVisibility::Rays` (`--bounce-sun-visibility rays`) s by a shadow
//!    ray per surfel against the twin and the object instead (`surfel_sun`).
//! 3. Transport: a point x that is occluded in direction d_i sees, in map i's texel at x's
//!    projection, the face light leaves towards it. `G[T](x) = (4/M) sum_i occ_i(x) T(texel_i(x))
//!    max(0, n.d_i)`; `T_0 = R0`, `T_k = R0 + rho G[T_{k-1}]` on the surfels, and the points
//!    get `b = G[T_{K-1}]`: bounces 1..K.
//!
//! Approximations (docs/bounce-light.md): along each direction the outermost face turned
//! towards the point stands for the nearest one (exact with one occluder per direction; two
//! walls in a row give the far one's face); meshes are closed with outward normals (a lone
//! one-sided quad is seen from its front only); a texel is 2 extent / R wide (a point within
//! about 1.5 texels of a contact sees the contact's offset); directions are M samples of the
//! sphere (an occluder smaller than 4 pi / M sr can fall between them).
//!
//! Cost: maps M+1 layers x the scene's triangles; direct light M R^2 texels x M lookups;
//! each further bounce the same again; the gather points x M. Memory: two colour arrays
//! (8 bytes a texel) and a depth array of (M+1) R^2, and three transport buffers of 16 (M+1)
//! R^2 bytes (sky and sun RGB as half floats); all twice with an object's maps.
//!
//! Drop: waits for the ring, then the pass, then the context (pool last).

use super::context::{ContextBuilder, RenderContext};
use super::{RenderConfig, RenderError};
use ash::vk;
use glam::Vec3;
use gpu_allocator::MemoryLocation;
use std::sync::Arc;
use sunsky_gpu::passes::bounce::{
    BounceInputs, BouncePass, GatherPush, BOUNCE_DIRECTIONS_BYTES, BOUNCE_MAP_FORMAT, EXTRA_SKY_WEIGHTS_BYTES,
    MAX_EXTRA_SKIES, MODE_DIRECT, MODE_GATHER, MODE_GATHER_ORDERS, MODE_ITERATE, MODE_PROBE, MODE_SURFEL_STARTS,
    SUN_FROM_RAYS,
};
use sunsky_gpu::passes::sync::{Resource, Use};
use sunsky_gpu::pool::TransientPool;
use sunsky_gpu::pool::{BufferId, ImageDesc, ImageId};
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::Scene;
use sunsky_model::hemisphere::{light_basis, light_basis_weighted, sphere_directions, LightGpu};
use sunsky_model::model::ColumnTerms;

mod probe;
mod skies;
mod steps;
mod surfel_sun;

pub use skies::SkyOrders;
pub use steps::{BounceConfig, BounceStep, FUSED_ORDERS};

#[derive(Clone, Copy)]
struct BounceTargets {
    albedo: ImageId,
    normal: ImageId,
    depth: ImageId,
    directions: BufferId,
    direct: BufferId,
    transport_a: BufferId,
    transport_b: BufferId,
    points: BufferId,
    gathered: BufferId,
    extra_skies: BufferId,
    /// The surfels' shadow-ray starts and sun bits (`surfel_sun`; a stand-in of 16 bytes each
    /// without rays).
    surfel_starts: BufferId,
    sun_bits: BufferId,
}

/// The BVHs the surfels' shadow rays are cast against, and the sun the sun bits hold
/// (`surfel_sun`).
struct SurfelRays {
    /// The twin's (shared: `twin_occluders`), then the object's where there is one.
    sets: Vec<Arc<sunsky_model::ray_cast::Occluders>>,
    /// Where the sun bits were last cast for (None: never, or the maps moved since; direct
    /// light then falls back to the sun's map, so stale bits are never read).
    cast_for: Option<Vec3>,
    /// Wall time of the last cast (ms: the maps and starts' submission, the rays, the bits).
    ms: f64,
}

/// The bounce light of a scene (its twin), at up to `max_points` points per call, optionally
/// with an inserted object in maps of its own (a second occluder per direction: the nearer of
/// the two to each point is the one it sees, so an object in front of a wall does not hide the
/// wall from the points behind it).
pub struct BounceRenderer {
    pass: BouncePass,
    t: BounceTargets,
    cfg: BounceConfig,
    max_points: usize,
    /// Points set (`set_points`) and the sun of the next steps (`set_sun`).
    points: u32,
    /// Wall time of each order of the last `gather_orders` (ms: submission to completion).
    order_ms: Vec<f64>,
    /// Wall time of the last `gather_orders`'s gather of every order at once (0: gathered
    /// order by order, in `order_ms`).
    gather_ms: f64,
    /// Copies of the gathered buffer: the loop's halves, or a bake's orders gathered at once.
    slots: u32,
    sun: Vec3,
    /// The sky's shape kept whatever the sun (`keep_sky_sun`; None: the shape at each sun).
    kept_sky: Option<sunsky_model::sky::SkyShape>,
    /// The object's meshes (handles into the context's pool), when there is one.
    object: Option<sunsky_gpu::gpu_scene::GpuScene>,
    /// Sky models carried beside the scene's (`skies`): their sky columns come out too.
    extra_skies: Vec<sunsky_model::sky::SkyModel>,
    /// The extra skies' columns of the last `gather_orders`: per order, per extra sky, per point.
    extra_gathered: Vec<Vec<Vec<[f32; 3]>>>,
    /// The surfels' sun visibility by rays (`cfg.sun_visibility`): the BVHs and what was cast.
    surfel_rays: Option<SurfelRays>,
    ctx: RenderContext,
}

impl Drop for BounceRenderer {
    fn drop(&mut self) {
        self.ctx.ring.wait_before_drop();
    }
}

impl BounceRenderer {
    pub fn new(
        core: Arc<VulkanCore>,
        scene: Scene,
        cfg: BounceConfig,
        max_points: usize,
        object: Option<&super::InsertObject>,
    ) -> Result<Self, RenderError> {
        Self::with_halves(core, scene, cfg, max_points, object, 1, None)
    }

    /// As `new`, its pool's resources taken from and given back to `transients` (photo mode's
    /// renderers share one: `sunsky_gpu::pool::TransientPool`).
    pub fn new_in(
        core: Arc<VulkanCore>,
        scene: Scene,
        cfg: BounceConfig,
        max_points: usize,
        object: Option<&super::InsertObject>,
        transients: Option<&TransientPool>,
    ) -> Result<Self, RenderError> {
        Self::with_halves(core, scene, cfg, max_points, object, 1, transients)
    }

    /// As `new`, with `halves` copies of the gathered buffer (the real-time loop refreshes one
    /// while its frames read the other).
    pub fn with_halves(
        core: Arc<VulkanCore>,
        scene: Scene,
        cfg: BounceConfig,
        max_points: usize,
        object: Option<&super::InsertObject>,
        halves: u32,
        transients: Option<&TransientPool>,
    ) -> Result<Self, RenderError> {
        Self::build(core, scene, cfg, max_points, object, halves, transients, &[])
    }

    #[allow(clippy::too_many_arguments)]
    fn build(
        core: Arc<VulkanCore>,
        scene: Scene,
        cfg: BounceConfig,
        max_points: usize,
        object: Option<&super::InsertObject>,
        halves: u32,
        transients: Option<&TransientPool>,
        extra_skies: &[sunsky_model::sky::SkyModel],
    ) -> Result<Self, RenderError> {
        cfg.check()?;
        if extra_skies.len() > MAX_EXTRA_SKIES {
            return Err(RenderError::Config(format!(
                "{} extra skies in one bounce bake: at most {MAX_EXTRA_SKIES}",
                extra_skies.len()
            )));
        }
        // uvec4s a texel's transport record takes, vec4s a gathered point (`bounce_gather.comp`).
        let (record, point) =
            if extra_skies.is_empty() { (16u64, 32u64) } else { (48, 32 + 16 * extra_skies.len() as u64) };
        let sets = if object.is_some() { 2 } else { 1 };
        let layers = (cfg.directions + 1) * sets;
        if layers > core.limits.max_image_array_layers {
            return Err(RenderError::Config(format!(
                "{} bounce directions exceed the device's maxImageArrayLayers {}",
                cfg.directions, core.limits.max_image_array_layers
            )));
        }
        super::context::uniform_range(&core, "the bounce gather's direction records", BOUNCE_DIRECTIONS_BYTES)?;
        // The context's own targets are unused here; its pool holds the bounce maps.
        let config = RenderConfig {
            width: 1,
            height: 1,
            shadow_res: 16,
            ref_shadow_res: 16,
            batch_layers: 1,
            transients: transients.cloned(),
            ..Default::default()
        };
        let core_limits = core.limits;
        let mut b = ContextBuilder::new(core, scene, config)?;
        let r = cfg.res;
        let colour = ImageDesc {
            width: r,
            height: r,
            layers,
            format: BOUNCE_MAP_FORMAT,
            usage: vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::SAMPLED,
            per_layer_views: false,
            host_visible: false,
        };
        // Every layer's texels (the sun's stay unused): index = layer R^2 + texel.
        let texels = layers as u64 * r as u64 * r as u64;
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let points = max_points.max(1) as u64;
        // Each transport buffer is bound whole: it must fit one storage binding.
        let most = core_limits.max_storage_buffer_range as u64;
        if texels * record > most {
            return Err(RenderError::Config(format!(
                "{} bounce directions at {r}x{r} texels need {} MiB transport buffers: the device binds at most {} MiB \
                 (fewer --bounce-directions or a smaller --bounce-res)",
                cfg.directions,
                (texels * record) >> 20,
                most >> 20
            )));
        }
        let rays = cfg.sun_visibility == super::SunVisibility::Rays;
        let (starts, bits) = if rays { (texels * 16, texels.div_ceil(32) * 4) } else { (16, 16) };
        // A half per copy the loop keeps; a bake (one half) a slot per order gathered at once.
        let slots = if halves <= 1 && FUSED_ORDERS.contains(&cfg.bounces) { cfg.bounces } else { halves.max(1) };
        let pool = &mut b.pool;
        let t = BounceTargets {
            albedo: pool.create_image("bounce-map albedo", colour)?,
            normal: pool.create_image("bounce-map normal", colour)?,
            depth: pool.create_image("bounce-map depth", ImageDesc::depth(r, r, layers))?,
            // At least the gather's uniform block (`BOUNCE_DIRECTIONS_BYTES`), which is bound whole.
            directions: pool.create_buffer(
                "bounce directions",
                (layers as u64 * std::mem::size_of::<LightGpu>() as u64).max(BOUNCE_DIRECTIONS_BYTES),
                storage | vk::BufferUsageFlags::UNIFORM_BUFFER,
                MemoryLocation::CpuToGpu,
            )?,
            direct: pool.create_buffer("bounce direct light R0", texels * record, storage, MemoryLocation::GpuOnly)?,
            transport_a: pool.create_buffer("bounce transport A", texels * record, storage, MemoryLocation::GpuOnly)?,
            transport_b: pool.create_buffer("bounce transport B", texels * record, storage, MemoryLocation::GpuOnly)?,
            points: pool.create_buffer("bounce points", points * 32, storage, MemoryLocation::CpuToGpu)?,
            gathered: pool.create_buffer(
                "bounce gathered",
                points * point * slots as u64,
                storage | vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::GpuToCpu,
            )?,
            extra_skies: pool.create_buffer(
                "bounce extra skies' weights",
                EXTRA_SKY_WEIGHTS_BYTES,
                vk::BufferUsageFlags::UNIFORM_BUFFER,
                MemoryLocation::CpuToGpu,
            )?,
            surfel_starts: pool.create_buffer("bounce surfel ray starts", starts, storage, MemoryLocation::GpuToCpu)?,
            sun_bits: pool.create_buffer("bounce surfel sun bits", bits, storage, MemoryLocation::CpuToGpu)?,
        };
        // Every direction record defined, written or not (`context`'s light records say why).
        pool.buffer_mut(t.directions).mapped_mut().fill(0);
        pool.buffer_mut(t.extra_skies).mapped_mut().fill(0);
        pool.buffer_mut(t.surfel_starts).mapped_mut().fill(0);
        pool.buffer_mut(t.sun_bits).mapped_mut().fill(0);
        let object_scene = match object {
            Some(o) => {
                let mut alone = Scene { meshes: vec![], materials: vec![], ..b.scene().clone() };
                alone.push_mesh("inserted object", o.mesh.clone(), o.albedo, None);
                Some(sunsky_gpu::gpu_scene::GpuScene::upload_marked(&mut b.pool, &mut b.ring, &alone, 0)?)
            }
            None => None,
        };
        let ctx = b.freeze()?;
        let pool = &ctx.pool;
        let inputs = BounceInputs {
            albedo: pool.image(t.albedo),
            normal: pool.image(t.normal),
            depth: pool.image(t.depth),
            directions: pool.buffer(t.directions).buffer,
            direct: pool.buffer(t.direct).buffer,
            transport_a: pool.buffer(t.transport_a).buffer,
            transport_b: pool.buffer(t.transport_b).buffer,
            points: pool.buffer(t.points).buffer,
            gathered: pool.buffer(t.gathered).buffer,
            extra_skies: pool.buffer(t.extra_skies).buffer,
            surfel_starts: pool.buffer(t.surfel_starts).buffer,
            sun_bits: pool.buffer(t.sun_bits).buffer,
        };
        let scenes: Vec<&sunsky_gpu::gpu_scene::GpuScene> =
            std::iter::once(&ctx.gpu_scene).chain(&object_scene).collect();
        let pass = BouncePass::new(ctx.core.clone(), pool, &scenes, &inputs, extra_skies.len() as u32)?;
        let surfel_rays = rays.then(|| SurfelRays::new(&ctx.scene, object));
        let mut me = BounceRenderer {
            pass,
            t,
            cfg,
            max_points: max_points.max(1),
            points: 0,
            order_ms: vec![],
            gather_ms: 0.0,
            slots,
            sun: Vec3::Y,
            kept_sky: None,
            object: object_scene,
            extra_skies: extra_skies.to_vec(),
            extra_gathered: vec![],
            surfel_rays,
            ctx,
        };
        me.set_sun(Vec3::Y)?;
        Ok(me)
    }

    /// Uses another footprint for the bounce maps (centre, half extent; it must contain the
    /// scene): the views without and with an inserted object share one, so that their bounce
    /// light differs only where the object changes it.
    pub fn set_bounds(&mut self, centre: Vec3, extent: f32) -> Result<(), RenderError> {
        self.forget_surfel_sun();
        self.ctx.set_shadow_bounds(centre, extent)
    }

    pub fn config(&self) -> BounceConfig {
        self.cfg
    }

    /// Pool bytes (the bounce maps and transport buffers dominate).
    pub fn pool_bytes(&self) -> u64 {
        self.ctx.pool_stats().bytes
    }

    /// The bounce light at `points` (position, unit normal; a zero normal gets zero) with the
    /// sun towards `sun` (unit): bounces 1 to K of the config. At most `max_points` points.
    pub fn gather(&mut self, sun: Vec3, points: &[([f32; 3], [f32; 3])]) -> Result<Vec<ColumnTerms>, RenderError> {
        Ok(self.gather_orders(sun, points)?.pop().expect("at least one bounce"))
    }

    /// As `gather`, for every K' in 1..=K: element K' - 1 holds bounces 1 to K' (what
    /// `--bounces auto` chooses among). One submission per bounce; with K in `FUSED_ORDERS`
    /// the orders are gathered at the end, all at once (`BounceStep::GatherOrders`: the same
    /// sums, one occluder lookup a direction), else each after its bounce.
    pub fn gather_orders(
        &mut self,
        sun: Vec3,
        points: &[([f32; 3], [f32; 3])],
    ) -> Result<Vec<Vec<ColumnTerms>>, RenderError> {
        let n = self.prepare_gather(sun, points)?;
        if FUSED_ORDERS.contains(&self.cfg.bounces) && self.slots >= self.cfg.bounces {
            return self.gather_fused(n, points.len());
        }
        self.gather_each(n, points.len())
    }

    /// Before a bake: the ring idle, the points and the sun set, the timings cleared. Returns
    /// how many points.
    fn prepare_gather(&mut self, sun: Vec3, points: &[([f32; 3], [f32; 3])]) -> Result<u32, RenderError> {
        self.ctx.ring.wait_all()?;
        self.set_points(points)?;
        self.set_sun(sun)?;
        self.order_ms.clear();
        self.extra_gathered.clear();
        self.gather_ms = 0.0;
        Ok(points.len() as u32)
    }

    /// `gather_orders` with each order gathered after its bounce, whatever K: the reference
    /// the gather of every order at once is held to, bit for bit (the render harness).
    pub fn gather_orders_each(
        &mut self,
        sun: Vec3,
        points: &[([f32; 3], [f32; 3])],
    ) -> Result<Vec<Vec<ColumnTerms>>, RenderError> {
        let n = self.prepare_gather(sun, points)?;
        self.gather_each(n, points.len())
    }

    fn gather_each(&mut self, n: u32, points: usize) -> Result<Vec<Vec<ColumnTerms>>, RenderError> {
        let all = self.surfel_layers();
        let mut orders = Vec::with_capacity(self.cfg.bounces as usize);
        // T_a holds T_0 = R0 after the direct pass; each further bounce swaps A and B.
        let mut current = 1u32;
        for k in 1..=self.cfg.bounces {
            let t0 = std::time::Instant::now();
            let drawn = k == 1 && self.cast_surfel_sun()?;
            let cb = self.ctx.ring.begin()?;
            current = self.record_bounce(cb, k, current, all, drawn);
            self.record_step(cb, &BounceStep::Gather { input: current, first: 0, count: n, out_offset: 0 });
            sunsky_gpu::readback::record_host_read_barrier(&self.ctx.core, cb);
            let v = self.ctx.ring.submit(cb)?;
            self.ctx.ring.wait(v)?;
            self.order_ms.push(t0.elapsed().as_secs_f64() * 1e3);
            orders.push(self.read_gathered(0)[..points].to_vec());
            self.keep_extra(0, points);
        }
        Ok(orders)
    }

    /// Records bounce `k` of a bake on all `layers` surfel layers: for k = 1 the maps (unless
    /// `drawn`: the surfels' rays drew them) and the direct light (into T_a), after that one
    /// more bounce from the transport `current` holds into the other. Returns the transport
    /// that holds the result (1 T_a, 2 T_b).
    fn record_bounce(&self, cb: vk::CommandBuffer, k: u32, current: u32, layers: u32, drawn: bool) -> u32 {
        if k == 1 {
            if !drawn {
                self.record_step(cb, &BounceStep::Maps { sun_only: false });
            }
            self.record_step(cb, &BounceStep::Direct { first: 0, count: layers, sun_only: false });
            return 1;
        }
        let next = 3 - current;
        self.record_step(cb, &BounceStep::Iterate { input: current, output: next, first: 0, count: layers });
        next
    }

    /// `gather_orders` with K in `FUSED_ORDERS`: the maps and direct light, K - 1 bounces (a
    /// submission each, timed in `order_ms`), then the gather of every order (`gather_ms`).
    fn gather_fused(&mut self, n: u32, points: usize) -> Result<Vec<Vec<ColumnTerms>>, RenderError> {
        let all = self.surfel_layers();
        let k_max = self.cfg.bounces;
        let mut current = 1u32;
        for k in 1..=k_max {
            let t0 = std::time::Instant::now();
            let drawn = k == 1 && self.cast_surfel_sun()?;
            let cb = self.ctx.ring.begin()?;
            current = self.record_bounce(cb, k, current, all, drawn);
            let v = self.ctx.ring.submit(cb)?;
            self.ctx.ring.wait(v)?;
            self.order_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let t0 = std::time::Instant::now();
        let cb = self.ctx.ring.begin()?;
        self.record_step(cb, &BounceStep::GatherOrders { orders: k_max, first: 0, count: n });
        sunsky_gpu::readback::record_host_read_barrier(&self.ctx.core, cb);
        let v = self.ctx.ring.submit(cb)?;
        self.ctx.ring.wait(v)?;
        self.gather_ms = t0.elapsed().as_secs_f64() * 1e3;
        (0..k_max).for_each(|o| self.keep_extra(o, points));
        Ok((0..k_max).map(|o| self.read_gathered(o)[..points].to_vec()).collect())
    }

    /// Writes zeros over the whole gathered buffer (every half), so that its pages are
    /// resident before a loop measures its memory.
    pub fn zero_gathered(&mut self) {
        self.ctx.pool.buffer_mut(self.t.gathered).mapped_mut().fill(0);
    }

    /// Wall time of each order of the last `gather_orders` (ms): the first holds the maps,
    /// the direct light and its gather, each further one a bounce and its gather; where the
    /// orders were gathered at once, without the gather (`gather_ms`).
    pub fn order_ms(&self) -> &[f64] {
        &self.order_ms
    }

    /// Wall time of the last `gather_orders`'s gather of every order at once (ms; 0 where each
    /// order was gathered after its bounce, in `order_ms`).
    pub fn gather_ms(&self) -> f64 {
        self.gather_ms
    }

    /// The gathered light of half `half` (`with_halves`), every point (valid once the steps
    /// that wrote it completed).
    pub fn read_gathered(&self, half: u32) -> Vec<ColumnTerms> {
        self.gathered_half(half)
            .chunks_exact(2 + self.extra_skies.len())
            .map(|c| ColumnTerms { sky: [c[0][0], c[0][1], c[0][2]], sun: [c[1][0], c[1][1], c[1][2]] })
            .collect()
    }

    /// Half `half` of the gathered buffer: per point, 2 + extra skies vec4.
    fn gathered_half(&self, half: u32) -> &[[f32; 4]] {
        let bytes = self.max_points * 16 * (2 + self.extra_skies.len());
        let at = half as usize * bytes;
        bytemuck::cast_slice(&self.ctx.pool.buffer(self.t.gathered).mapped()[at..at + bytes])
    }

    /// Reads the extra skies' columns of the first `points` points of gathered slot `half`
    /// into `extra_gathered` (nothing without extra skies).
    fn keep_extra(&mut self, half: u32, points: usize) {
        let e = self.extra_skies.len();
        if e == 0 {
            return;
        }
        let g = self.gathered_half(half);
        let per_extra = (0..e)
            .map(|k| g.chunks_exact(2 + e).take(points).map(|c| [c[2 + k][0], c[2 + k][1], c[2 + k][2]]).collect())
            .collect();
        self.extra_gathered.push(per_extra);
    }

    /// The layers the texel modes run over: the scene's M, and with an object all 2 (M + 1)
    /// (the shader skips the suns').
    pub fn surfel_layers(&self) -> u32 {
        let m = self.cfg.directions;
        if self.object.is_some() {
            2 * (m + 1)
        } else {
            m
        }
    }

    /// The points the gather steps read (position, unit normal; a zero normal gets zero), at
    /// most `max_points`. Nothing recorded and in flight may read them.
    pub fn set_points(&mut self, points: &[([f32; 3], [f32; 3])]) -> Result<(), RenderError> {
        if points.len() > self.max_points {
            return Err(RenderError::Config(format!(
                "{} bounce points exceed the {} allotted",
                points.len(),
                self.max_points
            )));
        }
        let packed: Vec<[f32; 4]> = points
            .iter()
            .flat_map(|(p, n)| {
                let ok = n.iter().any(|&v| v != 0.0) && p.iter().chain(n).all(|v| v.is_finite());
                [[p[0], p[1], p[2], 1.0], [n[0], n[1], n[2], if ok { 1.0 } else { 0.0 }]]
            })
            .collect();
        let bytes: &[u8] = bytemuck::cast_slice(&packed);
        self.ctx.pool.buffer_mut(self.t.points).mapped_mut()[..bytes.len()].copy_from_slice(bytes);
        self.points = points.len() as u32;
        Ok(())
    }

    /// The sky's shape from now on has its sun towards `sky_sun` whatever the sun (`set_sun`
    /// applies it): the real-time loop's caches hold the sky of one sun.
    /// The shape is evaluated here once: the loop's refreshes call `set_sun` on its hot path.
    pub fn keep_sky_sun(&mut self, sky_sun: Vec3) {
        self.kept_sky = Some(self.ctx.scene.sky.shape(sky_sun));
    }

    /// The sun the next steps use (unit after normalising; its map is the last layer of each
    /// set). Nothing recorded and in flight may read the directions buffer.
    pub fn set_sun(&mut self, sun: Vec3) -> Result<(), RenderError> {
        let sun = sun.normalize();
        if !sun.is_finite() {
            return Err(RenderError::Config("sun direction must be finite and non-zero".into()));
        }
        // Each direction weighted by the sky's shape under this sun (only the upper half's
        // weights are read: the sky lights the direct light's c(y)).
        let at_sun;
        let shape = match &self.kept_sky {
            Some(kept) => kept,
            None => {
                at_sun = self.ctx.scene.sky.shape(sun);
                &at_sun
            }
        };
        let mut records: Vec<LightGpu> = sphere_directions(self.cfg.directions)
            .into_iter()
            .map(|d| light_basis_weighted(d, shape.factor(d)))
            .collect();
        records.push(light_basis(sun));
        let bytes: &[u8] = bytemuck::cast_slice(&records);
        self.ctx.pool.buffer_mut(self.t.directions).mapped_mut()[..bytes.len()].copy_from_slice(bytes);
        if !self.extra_skies.is_empty() {
            let weights = extra_weights(&self.extra_skies, sun, self.cfg.directions);
            let bytes: &[u8] = bytemuck::cast_slice(&weights);
            self.ctx.pool.buffer_mut(self.t.extra_skies).mapped_mut()[..bytes.len()].copy_from_slice(bytes);
        }
        self.sun = sun;
        Ok(())
    }

    /// The steps of one bake into half `half` of the gathered buffer, the texel modes
    /// `chunk_layers` layers and the gather `chunk_points` points at a time (each step about
    /// the same work when `chunk_points` = `chunk_layers` R^2): the maps (the suns' layers
    /// alone with `sun_only`), direct light (with `sun_only` its sun part alone, in one step:
    /// a lookup a texel), bounces 2..K, the gather of the last.
    pub fn plan(&self, half: u32, chunk_layers: u32, chunk_points: u32, sun_only: bool) -> Vec<BounceStep> {
        let (layers, points) = (self.surfel_layers(), self.points);
        let (cl, cp) = (chunk_layers.max(1), chunk_points.max(1));
        let chunks = |n: u32, c: u32| (0..n.div_ceil(c)).map(move |i| (i * c, c.min(n - i * c)));
        let mut steps = vec![BounceStep::Maps { sun_only }];
        let direct = if sun_only { layers } else { cl };
        steps.extend(chunks(layers, direct).map(|(first, count)| BounceStep::Direct { first, count, sun_only }));
        let mut current = 1u32;
        for _ in 2..=self.cfg.bounces {
            let next = 3 - current;
            steps.extend(chunks(layers, cl).map(|(first, count)| BounceStep::Iterate {
                input: current,
                output: next,
                first,
                count,
            }));
            current = next;
        }
        let out_offset = half * self.max_points as u32;
        steps.extend(chunks(points, cp).map(|(first, count)| BounceStep::Gather {
            input: current,
            first,
            count,
            out_offset,
        }));
        steps
    }

    /// Records `steps` into one command buffer of this renderer's own ring, submits it and
    /// waits (blocking: a bake before a loop runs).
    pub fn run_steps(&mut self, steps: &[BounceStep]) -> Result<(), RenderError> {
        self.ctx.ring.wait_all()?;
        let cb = self.ctx.ring.begin()?;
        for s in steps {
            self.record_step(cb, s);
        }
        sunsky_gpu::readback::record_host_read_barrier(&self.ctx.core, cb);
        let v = self.ctx.ring.submit(cb)?;
        self.ctx.ring.wait(v)?;
        Ok(())
    }

    /// What `step` reads and writes (`sync::Tracker`): the maps pass writes the maps (reading
    /// the directions and materials its sets bind); each compute step reads the maps and the
    /// directions, and the transport buffers and points its mode takes, and writes its output.
    fn step_uses(&self, step: &BounceStep) -> (Vec<(Resource, Use)>, Vec<(Resource, Use)>) {
        let (ctx, t) = (&self.ctx, &self.t);
        let buf = |b: BufferId| Resource::Buffer(ctx.pool.buffer(b).buffer);
        let transport = |i: u32| match i {
            0 => t.direct,
            1 => t.transport_a,
            _ => t.transport_b,
        };
        let compute = vk::PipelineStageFlags::COMPUTE_SHADER;
        let (read, write) = (Use::ShaderRead(compute), Use::ShaderWrite(compute));
        let mut reads: Vec<(Resource, Use)> =
            [t.albedo, t.normal, t.depth].iter().map(|&i| (ctx.image(i), read)).collect();
        reads.push((buf(t.directions), read));
        reads.push((buf(t.extra_skies), read));
        let writes = match *step {
            BounceStep::Maps { .. } => {
                let (colour, depth) = (Use::ColourAttachment, Use::DepthAttachment);
                return (
                    self.pass.maps_reads().to_vec(),
                    vec![(ctx.image(t.albedo), colour), (ctx.image(t.normal), colour), (ctx.image(t.depth), depth)],
                );
            }
            BounceStep::Direct { .. } => {
                reads.push((buf(t.sun_bits), read));
                vec![(buf(t.direct), write), (buf(t.transport_a), write)]
            }
            BounceStep::SurfelStarts => vec![(buf(t.surfel_starts), write)],
            BounceStep::Iterate { input, output, .. } => {
                reads.extend([(buf(t.direct), read), (buf(transport(input)), read)]);
                vec![(buf(transport(output)), write)]
            }
            BounceStep::Gather { input, .. } | BounceStep::Probe { input } => {
                reads.extend([(buf(transport(input)), read), (buf(t.points), read)]);
                vec![(buf(t.gathered), write)]
            }
            BounceStep::GatherOrders { .. } => {
                reads.extend([0, 1, 2].map(|i| (buf(transport(i)), read)));
                reads.push((buf(t.points), read));
                vec![(buf(t.gathered), write)]
            }
        };
        (reads, writes)
    }

    /// Records `step` into `cb` (a command buffer of the device's queue, recording, outside a
    /// pass), after the barrier its uses need after this renderer's earlier steps
    /// (`step_uses`; the context's tracker).
    pub fn record_step(&self, cb: vk::CommandBuffer, step: &BounceStep) {
        let ctx = &self.ctx;
        let (reads, writes) = self.step_uses(step);
        ctx.sync.borrow_mut().pass(&ctx.core, cb, &reads, &writes);
        let (m, r) = (self.cfg.directions, self.cfg.res);
        let ce = ctx.centre_extent();
        let texel = 2.0 * ctx.extent / r as f32;
        let mut push = GatherPush {
            centre_extent: ce,
            params: [MODE_DIRECT, m, r, self.points],
            io: [
                0,
                1,
                sunsky_model::model::sun_up(self.sun, sunsky_model::model::UP) as u32,
                if self.object.is_some() { m + 1 } else { 0 },
            ],
            f: [
                4.0 / m as f32,
                1.5 * texel,
                texel / (2.0 * ctx.extent),
                self.surfel_rays.as_ref().map_or(0.0, |r| r.offset()),
            ],
            sun_dir: self.sun.extend(0.0).into(),
            range: [0; 4],
        };
        match *step {
            BounceStep::Maps { sun_only } => {
                let pool = &ctx.pool;
                let maps = (pool.image(self.t.albedo), pool.image(self.t.normal), pool.image(self.t.depth));
                let scenes: Vec<&sunsky_gpu::gpu_scene::GpuScene> =
                    std::iter::once(&ctx.gpu_scene).chain(&self.object).collect();
                self.pass.record_maps(cb, &scenes, maps, m + 1, ce, sun_only);
            }
            BounceStep::Direct { first, count, sun_only } => {
                push.range = [first, count, 0, 0];
                push.sun_dir[3] = if sun_only { 1.0 } else { 0.0 };
                if push.io[2] != 0 && self.sun_from_rays() {
                    push.io[2] = SUN_FROM_RAYS;
                }
                self.pass.record_gather(cb, &push);
            }
            BounceStep::SurfelStarts => {
                push.params[0] = MODE_SURFEL_STARTS;
                push.range = [0, self.surfel_layers(), 0, 0];
                self.pass.record_gather(cb, &push);
            }
            BounceStep::Iterate { input, output, first, count } => {
                push.params[0] = MODE_ITERATE;
                push.io[0] = input;
                push.io[1] = output;
                push.range = [first, count, 0, 0];
                self.pass.record_gather(cb, &push);
            }
            BounceStep::Probe { input } => {
                push.params[0] = MODE_PROBE;
                push.io[0] = input;
                self.pass.record_gather(cb, &push);
            }
            BounceStep::Gather { input, first, count, out_offset } => {
                push.params[0] = MODE_GATHER;
                push.io[0] = input;
                push.range = [first, count, out_offset, 0];
                self.pass.record_gather(cb, &push);
            }
            BounceStep::GatherOrders { orders, first, count } => {
                push.params[0] = MODE_GATHER_ORDERS;
                push.io[0] = orders;
                push.range = [first, count, self.max_points as u32, 0];
                self.pass.record_gather(cb, &push);
            }
        }
    }

    /// The gathered buffer's mapped memory (host-visible: `GpuToCpu`).
    pub fn gathered_mapped(&self) -> *const u8 {
        self.ctx.pool.buffer(self.t.gathered).mapped().as_ptr()
    }

    /// The gathered buffer (per point and half: sky RGB_, sun RGB_ as f32) and the points of
    /// one half (`with_halves`).
    pub fn gathered(&self) -> (vk::Buffer, usize) {
        (self.ctx.pool.buffer(self.t.gathered).buffer, self.max_points)
    }
}

/// The extra skies' weights, as the shader reads them: direction i's two vec4, extra e in
/// lane e of them (the luminance shape under `sun`, as the scene's sky weighs its records).
fn extra_weights(models: &[sunsky_model::sky::SkyModel], sun: Vec3, directions: u32) -> Vec<[f32; 4]> {
    let shapes: Vec<_> = models.iter().map(|m| m.shape(sun)).collect();
    let mut out = Vec::with_capacity(2 * directions as usize);
    for d in sphere_directions(directions) {
        let mut w = [0.0f32; 8];
        for (e, s) in shapes.iter().enumerate() {
            w[e] = s.factor(d);
        }
        out.push([w[0], w[1], w[2], w[3]]);
        out.push([w[4], w[5], w[6], w[7]]);
    }
    out
}
