//! Vulkan core: instance, validation messenger, physical-device choice, logical device, the one
//! queue, and the gpu-allocator instance that all memory goes through.
//!
//! Ownership: every other module holds an `Arc<VulkanCore>` and destroys its own Vulkan objects in
//! its `Drop`; because they hold the `Arc`, the core is always dropped last. The core itself
//! destroys, in this order: the allocator (it frees its memory blocks through the device), the
//! device, the debug messenger, the instance.

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use gpu_allocator::{AllocationSizes, AllocatorDebugSettings};
use std::ffi::{c_void, CStr, CString};
use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Errors from bringing Vulkan up. Each says what to install or change.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    #[error("cannot load the Vulkan loader (libvulkan.so.1): {0}; install libvulkan1 and mesa-vulkan-drivers")]
    Loader(String),
    #[error("the Khronos validation layer was requested but is not installed (apt install vulkan-validationlayers)")]
    NoValidationLayer,
    #[error("no Vulkan 1.2+ device with dynamic rendering found (install mesa-vulkan-drivers for lavapipe); saw: {0}")]
    NoDevice(String),
    #[error("no Vulkan device matches '{wanted}'; available: {available}")]
    NoMatchingDevice { wanted: String, available: String },
    #[error("device '{0}' lacks a required feature: {1}")]
    MissingFeature(String, &'static str),
    #[error("device '{0}' cannot run sunsky: {1}")]
    Unsuitable(String, String),
    #[error("Vulkan call failed: {0}")]
    Vk(#[from] vk::Result),
    #[error("allocator: {0}")]
    Alloc(#[from] gpu_allocator::AllocationError),
}

/// How to bring the core up. `from_env` reads `SUNSKY_VALIDATION=1` and `SUNSKY_DEVICE=name`.
#[derive(Clone, Debug, Default)]
pub struct CoreOptions {
    /// Enable `VK_LAYER_KHRONOS_validation` and count its messages.
    pub validation: bool,
    /// Case-insensitive substring of the device name to pick; `None` picks automatically.
    pub device: Option<String>,
}

impl CoreOptions {
    pub fn from_env() -> Self {
        let validation = std::env::var("SUNSKY_VALIDATION").is_ok_and(|v| v != "0" && !v.is_empty());
        let device = std::env::var("SUNSKY_DEVICE").ok().filter(|s| !s.is_empty());
        CoreOptions { validation, device }
    }
}

/// Validation messages counted by severity. Tests assert `errors == 0` (the "canary").
#[derive(Default, Debug)]
pub struct ValidationCounts {
    pub errors: AtomicU64,
    pub warnings: AtomicU64,
    pub infos: AtomicU64,
    pub verbose: AtomicU64,
    /// Of the above, performance-type messages (not printed).
    pub performance: AtomicU64,
    /// The first few error and warning texts, for the test's failure message.
    pub first_messages: Mutex<Vec<String>>,
}

impl ValidationCounts {
    pub fn errors(&self) -> u64 {
        self.errors.load(Ordering::Relaxed)
    }
    pub fn warnings(&self) -> u64 {
        self.warnings.load(Ordering::Relaxed)
    }
    pub fn messages(&self) -> Vec<String> {
        self.first_messages.lock().unwrap().clone()
    }
}

unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: `user` is the boxed `ValidationCounts` of the core, which outlives the messenger
    // (the core destroys the messenger before it drops the box).
    let counts = unsafe { &*(user as *const ValidationCounts) };
    // SAFETY: the loader passes null or a valid callback-data struct for the duration of the
    // call; its message is null or a NUL-terminated string (checked for null first).
    let msg = unsafe { data.as_ref().filter(|d| !d.p_message.is_null()).map(|d| CStr::from_ptr(d.p_message)) }
        .map(|m| m.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (counter, tag) = if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        (&counts.errors, "error")
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
        (&counts.warnings, "warning")
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::INFO) {
        (&counts.infos, "info")
    } else {
        (&counts.verbose, "verbose")
    };
    counter.fetch_add(1, Ordering::Relaxed);
    // Performance hints (e.g. "use TRANSFER_SRC_OPTIMAL instead of GENERAL") are counted but not
    // printed: every image lives in GENERAL by design (see passes::full_barrier).
    let perf_only = _types == vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE;
    if perf_only {
        counts.performance.fetch_add(1, Ordering::Relaxed);
    }
    if tag == "error" || (tag == "warning" && !perf_only) {
        eprintln!("[vulkan {tag}] {msg}");
        let mut first = counts.first_messages.lock().unwrap();
        if first.len() < 16 {
            first.push(format!("{tag}: {msg}"));
        }
    }
    vk::FALSE
}

/// Dynamic rendering comes from Vulkan 1.3 core or, on a 1.2 device, from VK_KHR_dynamic_rendering.
enum DynamicRendering {
    Core,
    Khr(ash::khr::dynamic_rendering::Device),
}

pub struct VulkanCore {
    pub entry: ash::Entry,
    pub instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    /// Boxed so its address, handed to the messenger, never moves.
    validation: Box<ValidationCounts>,
    pub validation_enabled: bool,
    pub physical_device: vk::PhysicalDevice,
    pub device_name: String,
    /// The driver's version (VkPhysicalDeviceProperties::driverVersion): the twin-bake cache's
    /// key holds it, since another driver may render other bits.
    pub driver_version: u32,
    pub device_type: vk::PhysicalDeviceType,
    pub api_version: u32,
    pub limits: vk::PhysicalDeviceLimits,
    pub device: ash::Device,
    pub queue_family: u32,
    /// The single queue (lavapipe has exactly one). Guarded because submissions may come from
    /// more than one thread in later stages.
    pub queue: Mutex<vk::Queue>,
    dynamic_rendering: DynamicRendering,
    allocator: ManuallyDrop<Mutex<Allocator>>,
    /// Device-memory allocations ever made through `allocator()` by the pool (never decreases):
    /// a per-frame allocation shows here even if it is freed again.
    allocations_made: std::sync::atomic::AtomicU64,
}

/// Commands recorded, counted where they are recorded (`VulkanCore::cmd_*`), per thread: what a
/// frame really asked of the device, for tests, the loop's report and the study's work.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RecordCounts {
    /// Rendering passes (`vkCmdBeginRendering`).
    pub passes: u64,
    /// Layers rendered: each pass's layer count.
    pub layers: u64,
    /// Texels rendered: each pass's render area times its layer count.
    pub texels: u64,
    /// Draw calls, and the instances they drew.
    pub draws: u64,
    pub instances: u64,
    pub dispatches: u64,
    /// Image-to-buffer copy regions, and the texels they copy.
    pub copy_regions: u64,
    pub copy_texels: u64,
    /// Pipeline barriers (`cmd_memory_barrier`), and those of them that were full ones
    /// (all commands to all commands, every write to every read and write).
    pub barriers: u64,
    pub full_barriers: u64,
}

impl RecordCounts {
    pub const ZERO: RecordCounts = RecordCounts {
        passes: 0,
        layers: 0,
        texels: 0,
        draws: 0,
        instances: 0,
        dispatches: 0,
        copy_regions: 0,
        copy_texels: 0,
        barriers: 0,
        full_barriers: 0,
    };

    /// The sum of two counts.
    pub fn plus(&self, o: &RecordCounts) -> RecordCounts {
        RecordCounts {
            passes: self.passes + o.passes,
            layers: self.layers + o.layers,
            texels: self.texels + o.texels,
            draws: self.draws + o.draws,
            instances: self.instances + o.instances,
            dispatches: self.dispatches + o.dispatches,
            copy_regions: self.copy_regions + o.copy_regions,
            copy_texels: self.copy_texels + o.copy_texels,
            barriers: self.barriers + o.barriers,
            full_barriers: self.full_barriers + o.full_barriers,
        }
    }

    /// What was recorded since `earlier`.
    pub fn since(&self, earlier: &RecordCounts) -> RecordCounts {
        RecordCounts {
            passes: self.passes - earlier.passes,
            layers: self.layers - earlier.layers,
            texels: self.texels - earlier.texels,
            draws: self.draws - earlier.draws,
            instances: self.instances - earlier.instances,
            dispatches: self.dispatches - earlier.dispatches,
            copy_regions: self.copy_regions - earlier.copy_regions,
            copy_texels: self.copy_texels - earlier.copy_texels,
            barriers: self.barriers - earlier.barriers,
            full_barriers: self.full_barriers - earlier.full_barriers,
        }
    }
}

thread_local! {
    /// This thread's recorded commands: recording happens on the thread that asks for the
    /// counts (a renderer's or loop's render thread), so counts per thread are counts per
    /// recorder, even with several loops on one core (a C host's context).
    static RECORDED: std::cell::Cell<RecordCounts> = const { std::cell::Cell::new(RecordCounts::ZERO) };
}

/// Adds to this thread's counts.
fn count(f: impl FnOnce(&mut RecordCounts)) {
    RECORDED.with(|c| {
        let mut v = c.get();
        f(&mut v);
        c.set(v);
    });
}

// SAFETY: all Vulkan handles here are plain identifiers; external synchronisation of the queue
// is done by its Mutex, and the allocator sits behind a Mutex.
unsafe impl Send for VulkanCore {}
// SAFETY: as for Send: every `&self` method either only reads identifiers or takes a Mutex.
unsafe impl Sync for VulkanCore {}

impl VulkanCore {
    pub fn new(opts: &CoreOptions) -> Result<Arc<Self>, CoreError> {
        // SAFETY: loads the system Vulkan loader; nothing else in this process has loaded it
        // differently.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| CoreError::Loader(e.to_string()))?;
        // SAFETY: a plain query on the loaded entry.
        let layers = unsafe { entry.enumerate_instance_layer_properties()? };
        let have_validation = layers.iter().any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == VALIDATION_LAYER));
        if opts.validation && !have_validation {
            return Err(CoreError::NoValidationLayer);
        }
        let app_name = CString::new("sunsky").unwrap();
        let app = vk::ApplicationInfo::default()
            .application_name(&app_name)
            .application_version(1)
            .engine_name(&app_name)
            .api_version(vk::API_VERSION_1_3); // the highest we use; effective = min(this, device)
        let layer_ptrs: Vec<*const i8> = if opts.validation { vec![VALIDATION_LAYER.as_ptr()] } else { vec![] };
        let ext_ptrs: Vec<*const i8> = if opts.validation {
            vec![ash::ext::debug_utils::NAME.as_ptr(), ash::ext::validation_features::NAME.as_ptr()]
        } else {
            vec![]
        };
        let validation = Box::<ValidationCounts>::default();
        let mut messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(
                vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                    | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                    | vk::DebugUtilsMessageSeverityFlagsEXT::INFO
                    | vk::DebugUtilsMessageSeverityFlagsEXT::VERBOSE,
            )
            .message_type(
                vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                    | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                    | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
            )
            .pfn_user_callback(Some(debug_callback))
            .user_data(&*validation as *const ValidationCounts as *mut c_void);
        let mut info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layer_ptrs)
            .enabled_extension_names(&ext_ptrs);
        // Synchronization validation too: the canary must catch hazards, not only API misuse.
        let enabled_features = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut features = vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_features);
        if opts.validation {
            // Also catches messages from vkCreateInstance/vkDestroyInstance themselves.
            info = info.push_next(&mut messenger_info).push_next(&mut features);
        }
        // SAFETY: `info` and everything it points to (names, messenger and validation features)
        // live until
        // the call returns.
        let instance = unsafe { entry.create_instance(&info, None)? };
        let debug = if opts.validation {
            let du = ash::ext::debug_utils::Instance::new(&entry, &instance);
            // SAFETY: the instance is live; the messenger's user data (the boxed counts) outlives
            // it.
            match unsafe { du.create_debug_utils_messenger(&messenger_info, None) } {
                Ok(m) => Some((du, m)),
                Err(e) => {
                    // SAFETY: nothing was made from the instance yet.
                    unsafe { instance.destroy_instance(None) };
                    return Err(e.into());
                }
            }
        } else {
            None
        };
        // From here on, failures must destroy the instance: wrap it up in a partial guard.
        let picked = pick_physical_device(&instance, opts.device.as_deref());
        let (physical_device, props) = match picked {
            Ok(p) => p,
            Err(e) => {
                destroy_instance(&instance, &debug);
                return Err(e);
            }
        };
        let device_name = props.device_name_as_c_str().unwrap_or(c"?").to_string_lossy().into_owned();
        let result = create_device(&instance, physical_device, &props, &device_name);
        let (device, queue_family, dynamic_rendering) = match result {
            Ok(d) => d,
            Err(e) => {
                destroy_instance(&instance, &debug);
                return Err(e);
            }
        };
        // SAFETY: queue 0 of this family was requested in `create_device`.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let allocator = match Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device,
            debug_settings: {
                let mut d = AllocatorDebugSettings::default();
                d.log_leaks_on_shutdown = true;
                d
            },
            buffer_device_address: false,
            allocation_sizes: AllocationSizes::default(),
        }) {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: nothing was made from the device yet, and it is not used again.
                unsafe { device.destroy_device(None) };
                destroy_instance(&instance, &debug);
                return Err(e.into());
            }
        };
        Ok(Arc::new(VulkanCore {
            entry,
            instance,
            debug,
            validation,
            validation_enabled: opts.validation,
            physical_device,
            device_name,
            driver_version: props.driver_version,
            device_type: props.device_type,
            api_version: props.api_version,
            limits: props.limits,
            device,
            queue_family,
            queue: Mutex::new(queue),
            dynamic_rendering,
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
            allocations_made: std::sync::atomic::AtomicU64::new(0),
        }))
    }

    /// Validation message counts (all zero when validation is off).
    pub fn validation(&self) -> &ValidationCounts {
        &self.validation
    }

    pub fn allocator(&self) -> std::sync::MutexGuard<'_, Allocator> {
        self.allocator.lock().unwrap()
    }

    /// Counts one allocation (the pool calls this for each it makes).
    pub fn count_allocation(&self) {
        self.allocations_made.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }

    /// Allocations made so far (cumulative; see `allocations_made`).
    pub fn allocations_made(&self) -> u64 {
        self.allocations_made.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Live allocations and bytes as gpu-allocator sees them (everything, not only the pool's).
    pub fn allocator_totals(&self) -> (usize, u64) {
        let r = self.allocator().generate_report();
        (r.allocations.len(), r.total_allocated_bytes)
    }

    /// "NAME (TYPE, Vulkan MAJOR.MINOR)": what `sunsky devices` prints of the device picked.
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, Vulkan {}.{})",
            self.device_name,
            self.device_type,
            vk::api_version_major(self.api_version),
            vk::api_version_minor(self.api_version)
        )
    }

    pub fn is_cpu_device(&self) -> bool {
        self.device_type == vk::PhysicalDeviceType::CPU
    }

    /// Commands this thread has recorded so far through the `cmd_*` methods (see
    /// `RecordCounts`; never decreases): take the difference around what is to be measured.
    pub fn recorded(&self) -> RecordCounts {
        RECORDED.with(|c| c.get())
    }

    /// Begins a dynamic rendering pass (core or KHR), counted.
    ///
    /// # Safety
    /// `cb` is a command buffer of this device in the recording state, outside any rendering
    /// pass; `info`'s attachments are live images of this device in GENERAL layout, of the
    /// render area's size or larger (the device enabled dynamic rendering: checked at pick).
    pub unsafe fn cmd_begin_rendering(&self, cb: vk::CommandBuffer, info: &vk::RenderingInfo<'_>) {
        let area = info.render_area.extent.width as u64 * info.render_area.extent.height as u64;
        count(|c| {
            c.passes += 1;
            c.layers += info.layer_count as u64;
            c.texels += area * info.layer_count as u64;
        });
        // SAFETY: the caller's contract (above); the device enabled dynamic rendering.
        unsafe {
            match &self.dynamic_rendering {
                DynamicRendering::Core => self.device.cmd_begin_rendering(cb, info),
                DynamicRendering::Khr(d) => d.cmd_begin_rendering(cb, info),
            }
        }
    }

    /// Ends the rendering pass `cmd_begin_rendering` began.
    ///
    /// # Safety
    /// `cb` is recording inside a rendering pass this caller began with `cmd_begin_rendering`.
    pub unsafe fn cmd_end_rendering(&self, cb: vk::CommandBuffer) {
        // SAFETY: the caller's contract (above).
        unsafe {
            match &self.dynamic_rendering {
                DynamicRendering::Core => self.device.cmd_end_rendering(cb),
                DynamicRendering::Khr(d) => d.cmd_end_rendering(cb),
            }
        }
    }

    /// A non-indexed draw, counted.
    ///
    /// # Safety
    /// `cb` is recording inside a rendering pass, with a graphics pipeline made for its
    /// attachments bound, and every descriptor set and push constant that pipeline reads.
    pub unsafe fn cmd_draw(&self, cb: vk::CommandBuffer, vertices: u32, instances: u32) {
        count(|c| {
            c.draws += 1;
            c.instances += instances as u64;
        });
        // SAFETY: the caller's contract (above).
        unsafe { self.device.cmd_draw(cb, vertices, instances, 0, 0) }
    }

    /// An indexed draw of `index_count` indices from `first_index`, counted.
    ///
    /// # Safety
    /// As `cmd_draw_indexed_from`.
    pub unsafe fn cmd_draw_indexed(
        &self,
        cb: vk::CommandBuffer,
        index_count: u32,
        instances: u32,
        first_index: u32,
        vertex_offset: i32,
    ) {
        // SAFETY: the caller's contract is this one's.
        unsafe { self.cmd_draw_indexed_from(cb, index_count, instances, 0, first_index, vertex_offset) }
    }

    /// `cmd_draw_indexed` from instance `first_instance` (its shaders see gl_InstanceIndex from
    /// there), counted.
    ///
    /// # Safety
    /// As `cmd_draw`, with vertex and index buffers bound that hold the `index_count` indices
    /// from `first_index` and the vertices they name (offset by `vertex_offset`).
    pub unsafe fn cmd_draw_indexed_from(
        &self,
        cb: vk::CommandBuffer,
        index_count: u32,
        instances: u32,
        first_instance: u32,
        first_index: u32,
        vertex_offset: i32,
    ) {
        count(|c| {
            c.draws += 1;
            c.instances += instances as u64;
        });
        // SAFETY: the caller's contract (above).
        unsafe { self.device.cmd_draw_indexed(cb, index_count, instances, first_index, vertex_offset, first_instance) }
    }

    /// One global memory barrier (all images stay in GENERAL layout: no image barriers are
    /// needed), counted; a full one when its scopes are all commands and all accesses.
    ///
    /// # Safety
    /// `cb` is a command buffer of this device in the recording state, outside any rendering
    /// pass; the stage and access masks are valid flag sets for the one graphics queue.
    pub unsafe fn cmd_memory_barrier(
        &self,
        cb: vk::CommandBuffer,
        (src_stage, src_access): (vk::PipelineStageFlags, vk::AccessFlags),
        (dst_stage, dst_access): (vk::PipelineStageFlags, vk::AccessFlags),
    ) {
        let full =
            src_stage == vk::PipelineStageFlags::ALL_COMMANDS && dst_stage == vk::PipelineStageFlags::ALL_COMMANDS;
        count(|c| {
            c.barriers += 1;
            c.full_barriers += full as u64;
        });
        let mb = vk::MemoryBarrier::default().src_access_mask(src_access).dst_access_mask(dst_access);
        // SAFETY: the caller's contract (above).
        unsafe {
            self.device.cmd_pipeline_barrier(cb, src_stage, dst_stage, vk::DependencyFlags::empty(), &[mb], &[], &[])
        }
    }

    /// A compute dispatch, counted.
    ///
    /// # Safety
    /// `cb` is recording outside any rendering pass, with a compute pipeline bound and every
    /// descriptor set and push constant it reads; its writes stay inside the bound buffers.
    pub unsafe fn cmd_dispatch(&self, cb: vk::CommandBuffer, x: u32, y: u32, z: u32) {
        count(|c| c.dispatches += 1);
        // SAFETY: the caller's contract (above).
        unsafe { self.device.cmd_dispatch(cb, x, y, z) }
    }

    /// Copies `regions` of a colour image in GENERAL layout into `buffer`, counted.
    ///
    /// # Safety
    /// `cb` is recording outside any rendering pass; `image` and `buffer` are live objects of
    /// this device, the image in GENERAL layout with TRANSFER_SRC usage, the buffer with
    /// TRANSFER_DST usage; every region lies inside both.
    pub unsafe fn cmd_copy_image_to_buffer(
        &self,
        cb: vk::CommandBuffer,
        image: vk::Image,
        buffer: vk::Buffer,
        regions: &[vk::BufferImageCopy],
    ) {
        let texels: u64 = regions.iter().map(|r| r.image_extent.width as u64 * r.image_extent.height as u64).sum();
        count(|c| {
            c.copy_regions += regions.len() as u64;
            c.copy_texels += texels;
        });
        // SAFETY: the caller's contract (above).
        unsafe { self.device.cmd_copy_image_to_buffer(cb, image, vk::ImageLayout::GENERAL, buffer, regions) }
    }

    /// Submits one command buffer that signals `signal_value` on the timeline `timeline`.
    /// Waiting happens on the host (never a GPU wait on a later host-signalled value: with a
    /// single queue that deadlocks).
    pub fn submit_signal(
        &self,
        cb: vk::CommandBuffer,
        timeline: vk::Semaphore,
        signal_value: u64,
    ) -> Result<(), vk::Result> {
        let cbs = [cb];
        let sems = [timeline];
        let values = [signal_value];
        let mut tl = vk::TimelineSemaphoreSubmitInfo::default().signal_semaphore_values(&values);
        let submit = vk::SubmitInfo::default().command_buffers(&cbs).signal_semaphores(&sems).push_next(&mut tl);
        let q = self.queue.lock().unwrap();
        // SAFETY: the queue is externally synchronised by its Mutex (held); `cb` has ended
        // recording and
        // the submit info's arrays live until the call returns.
        unsafe { self.device.queue_submit(*q, &[submit], vk::Fence::null()) }
    }
}

/// Destroys the messenger and the instance when `VulkanCore::new` fails after making them.
fn destroy_instance(
    instance: &ash::Instance,
    debug: &Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
) {
    // SAFETY: nothing else made from the instance is alive (a device, if any, was destroyed
    // first), and neither the messenger nor the instance is used again.
    unsafe {
        if let Some((du, m)) = debug {
            du.destroy_debug_utils_messenger(*m, None);
        }
        instance.destroy_instance(None);
    }
}

impl Drop for VulkanCore {
    fn drop(&mut self) {
        // The last owner is gone: every renderer, ring and pool (each holds an `Arc` of this)
        // has dropped and waited for its own work, so waiting for the device here stalls no
        // one; vkDestroyDevice needs all of the device's work complete.
        // SAFETY: no other object made from this device or instance is alive (see above); the
        // allocator is dropped exactly once, here, before the device it frees memory through.
        unsafe {
            let _ = self.device.device_wait_idle();
            // The allocator frees its blocks through the device: it goes first.
            ManuallyDrop::drop(&mut self.allocator);
            self.device.destroy_device(None);
            if let Some((du, m)) = self.debug.take() {
                du.destroy_debug_utils_messenger(m, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

fn pick_physical_device(
    instance: &ash::Instance,
    wanted: Option<&str>,
) -> Result<(vk::PhysicalDevice, vk::PhysicalDeviceProperties), CoreError> {
    // SAFETY: a plain query on a live instance.
    let devices = unsafe { instance.enumerate_physical_devices()? };
    let described: Vec<(vk::PhysicalDevice, vk::PhysicalDeviceProperties, String)> = devices
        .into_iter()
        .map(|d| {
            // SAFETY: `d` was enumerated from this live instance.
            let p = unsafe { instance.get_physical_device_properties(d) };
            let name = p.device_name_as_c_str().unwrap_or(c"?").to_string_lossy().into_owned();
            (d, p, name)
        })
        .collect();
    let list = |v: &[(vk::PhysicalDevice, vk::PhysicalDeviceProperties, String)]| {
        v.iter()
            .map(|(_, p, n)| {
                format!(
                    "{n} (Vulkan {}.{})",
                    vk::api_version_major(p.api_version),
                    vk::api_version_minor(p.api_version)
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some(w) = wanted {
        let w_lower = w.to_lowercase();
        let (d, p, n) = described
            .iter()
            .find(|(_, _, n)| n.to_lowercase().contains(&w_lower))
            .ok_or_else(|| CoreError::NoMatchingDevice { wanted: w.to_string(), available: list(&described) })?;
        if let Some(why) = unsuitable(instance, *d, p) {
            return Err(CoreError::Unsuitable(n.clone(), why));
        }
        return Ok((*d, *p));
    }
    let verdicts: Vec<Option<String>> = described.iter().map(|(d, p, _)| unsuitable(instance, *d, p)).collect();
    let usable: Vec<_> = described.iter().zip(&verdicts).filter(|(_, v)| v.is_none()).map(|(d, _)| d.clone()).collect();
    let why_not = described
        .iter()
        .zip(&verdicts)
        .filter_map(|((_, _, n), v)| v.as_ref().map(|v| format!("{n}: {v}")))
        .collect::<Vec<_>>()
        .join("; ");
    // A real GPU when there is one, lavapipe (a CPU device) otherwise.
    let rank = |t: vk::PhysicalDeviceType| match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 0,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 1,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 3,
        _ => 4,
    };
    usable
        .iter()
        .min_by_key(|(_, p, _)| rank(p.device_type))
        .map(|(d, p, _)| (*d, *p))
        .ok_or_else(|| CoreError::NoDevice(if described.is_empty() { "none".into() } else { why_not }))
}

/// Why a device cannot run sunsky (None: it can). Checks everything the renderer relies on, so
/// an unsuitable GPU is passed over for lavapipe instead of failing later.
fn unsuitable(
    instance: &ash::Instance,
    pd: vk::PhysicalDevice,
    props: &vk::PhysicalDeviceProperties,
) -> Option<String> {
    if props.api_version < vk::API_VERSION_1_2 {
        return Some("Vulkan 1.2 or newer needed".into());
    }
    // SAFETY: `pd` was enumerated from this live instance.
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    if !families.iter().any(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS)) {
        return Some("no graphics queue".into());
    }
    // SAFETY: `pd` was enumerated from this live instance.
    let exts = unsafe { instance.enumerate_device_extension_properties(pd) }.unwrap_or_default();
    let has_khr_dr =
        exts.iter().any(|e| e.extension_name_as_c_str().is_ok_and(|n| n == ash::khr::dynamic_rendering::NAME));
    let mut f12 = vk::PhysicalDeviceVulkan12Features::default();
    let mut fdr = vk::PhysicalDeviceDynamicRenderingFeatures::default();
    let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut f12);
    if props.api_version >= vk::API_VERSION_1_3 || has_khr_dr {
        f2 = f2.push_next(&mut fdr);
    }
    // SAFETY: `pd` was enumerated from this live instance; `f2` chains structs that live
    // until the call returns.
    unsafe { instance.get_physical_device_features2(pd, &mut f2) };
    if f12.timeline_semaphore == 0 {
        return Some("no timelineSemaphore".into());
    }
    if f12.shader_output_layer == 0 {
        return Some("no shaderOutputLayer (gl_Layer in vertex shaders)".into());
    }
    if fdr.dynamic_rendering == 0 {
        return Some("no dynamicRendering".into());
    }
    // Format features the passes use (the table in `formats`).
    for (format, feature, what) in crate::formats::REQUIRED {
        // SAFETY: `pd` was enumerated from this live instance.
        let fp = unsafe { instance.get_physical_device_format_properties(pd, format) };
        if !fp.optimal_tiling_features.contains(feature) {
            return Some(format!("no {what}"));
        }
    }
    None
}

fn create_device(
    instance: &ash::Instance,
    pd: vk::PhysicalDevice,
    props: &vk::PhysicalDeviceProperties,
    name: &str,
) -> Result<(ash::Device, u32, DynamicRendering), CoreError> {
    // SAFETY: `pd` was enumerated from this live instance.
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    let family = families
        .iter()
        .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
        .ok_or(CoreError::MissingFeature(name.into(), "a graphics queue"))? as u32;
    let is13 = props.api_version >= vk::API_VERSION_1_3;

    // Query what we need: timeline semaphores, gl_Layer from the vertex shader, dynamic rendering.
    let mut f12 = vk::PhysicalDeviceVulkan12Features::default();
    let mut fdr = vk::PhysicalDeviceDynamicRenderingFeatures::default();
    let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut f12).push_next(&mut fdr);
    // SAFETY: `pd` was enumerated from this live instance; `f2` chains structs that live
    // until the call returns.
    unsafe { instance.get_physical_device_features2(pd, &mut f2) };
    let base = f2.features;
    if f12.timeline_semaphore == 0 {
        return Err(CoreError::MissingFeature(name.into(), "timelineSemaphore"));
    }
    if f12.shader_output_layer == 0 {
        return Err(CoreError::MissingFeature(name.into(), "shaderOutputLayer (gl_Layer in vertex shaders)"));
    }
    // SAFETY: `pd` was enumerated from this live instance.
    let exts = unsafe { instance.enumerate_device_extension_properties(pd)? };
    let has_khr_dr =
        exts.iter().any(|e| e.extension_name_as_c_str().is_ok_and(|n| n == ash::khr::dynamic_rendering::NAME));
    if fdr.dynamic_rendering == 0 && !(has_khr_dr) {
        return Err(CoreError::MissingFeature(name.into(), "dynamicRendering"));
    }
    let priorities = [1.0f32];
    let qinfo = [vk::DeviceQueueCreateInfo::default().queue_family_index(family).queue_priorities(&priorities)];
    let _ = base;
    let features = vk::PhysicalDeviceFeatures::default();
    let mut e12 = vk::PhysicalDeviceVulkan12Features::default().timeline_semaphore(true).shader_output_layer(true);
    let mut edr = vk::PhysicalDeviceDynamicRenderingFeatures::default().dynamic_rendering(true);
    let ext_names: Vec<*const i8> = if is13 { vec![] } else { vec![ash::khr::dynamic_rendering::NAME.as_ptr()] };
    let info = vk::DeviceCreateInfo::default()
        .queue_create_infos(&qinfo)
        .enabled_features(&features)
        .enabled_extension_names(&ext_names)
        .push_next(&mut e12)
        .push_next(&mut edr);
    // SAFETY: `info`, its queue infos, extension names and feature chain live until the call
    // returns;
    // the features enabled were queried as supported above.
    let device = unsafe { instance.create_device(pd, &info, None)? };
    let dr = if is13 {
        DynamicRendering::Core
    } else {
        DynamicRendering::Khr(ash::khr::dynamic_rendering::Device::new(instance, &device))
    };
    Ok((device, family, dr))
}
