//! Vulkan instance, validation, device choice, device, queue and allocator.
//!
//! Destruction order (in [`Drop`]): wait idle → command pool → allocator
//! (it frees its memory blocks and reports leaks) → device → debug messenger
//! → instance. Every buffer and pipeline must be destroyed by its owner
//! before the context drops; the validation layer reports any that are not.

use std::{
    ffi::{CStr, CString, c_void},
    mem::ManuallyDrop,
    sync::{
        Arc, Mutex,
        atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering},
    },
};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};

use super::{GpuError, VkCall, fault};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// How to create a [`Context`].
#[derive(Debug, Clone, Default)]
pub struct ContextDesc {
    /// Enable the Khronos validation layer (when installed) and count its messages.
    pub validation: bool,
    /// Fail instead of warning when validation is asked for but the layer is missing.
    pub require_validation: bool,
    /// Use the first device whose name contains this (case-insensitive).
    pub device: Option<String>,
    /// Instance extensions a window surface needs (from `ash-window`); when
    /// given, the device also gets VK_KHR_swapchain.
    pub surface_extensions: Vec<&'static CStr>,
}

/// The printed opt-out: with `ORRERY_SKIP_VALIDATION_LAYER=1`, validation
/// that was asked for runs without the layer when it is missing (a warning
/// names the variable) instead of failing.
pub const SKIP_VALIDATION_LAYER_ENV: &str = "ORRERY_SKIP_VALIDATION_LAYER";

/// Whether [`SKIP_VALIDATION_LAYER_ENV`] is set to 1.
pub fn validation_layer_optional() -> bool {
    std::env::var(SKIP_VALIDATION_LAYER_ENV).is_ok_and(|v| v == "1")
}

impl ContextDesc {
    /// Validation on when `ORRERY_VALIDATION=1` is set or `flag` is true;
    /// asked for, the layer is required (a missing one is an error) unless
    /// [`SKIP_VALIDATION_LAYER_ENV`] opts out.
    pub fn from_env(validation_flag: bool, device: Option<String>) -> ContextDesc {
        let env = std::env::var("ORRERY_VALIDATION").is_ok_and(|v| v == "1");
        let validation = validation_flag || env;
        ContextDesc {
            validation,
            require_validation: validation && !validation_layer_optional(),
            device,
            surface_extensions: Vec::new(),
        }
    }
}

#[derive(Debug, Clone)]
pub struct DeviceInfo {
    pub name: String,
    /// "discrete GPU", "integrated GPU", "virtual GPU", "CPU" or "other".
    pub kind: &'static str,
    pub api_version: String,
    pub driver: String,
    pub max_storage_buffer_range: u64,
    pub max_workgroup_count: [u32; 3],
    /// Nanoseconds per timestamp tick; `None` when the queue has no timestamps.
    pub timestamp_period_ns: Option<f64>,
    /// Dynamic rendering (Vulkan 1.3) is available and enabled: drawing works.
    pub rendering: bool,
    /// VK_KHR_swapchain is enabled: a window can be presented to.
    pub swapchain: bool,
    /// Sample counts that colour and depth attachments both support
    /// (bits of `VkSampleCountFlags`); see [`DeviceInfo::samples`].
    pub sample_counts: u32,
    /// `sampleRateShading` is available and enabled: under MSAA the
    /// ray-cast impostors cast one ray per sample (antialiased edges).
    pub sample_shading: bool,
    pub queue_family: u32,
    /// Bytes of device-local memory a scene may use, and where the figure
    /// comes from (`VK_EXT_memory_budget`'s budget, or the heap's size).
    pub device_memory: (u64, &'static str),
}

impl DeviceInfo {
    /// The largest supported MSAA sample count not above `wanted` (at least 1).
    pub fn samples(&self, wanted: u32) -> u32 {
        [8, 4, 2]
            .into_iter()
            .find(|&n| n <= wanted && self.sample_counts & n != 0)
            .unwrap_or(1)
    }

    /// The sample count drawing uses unless told: 4× MSAA, except in a
    /// window on a CPU implementation (lavapipe), where 4× costs more than
    /// half the frame rate (38 → 15 fps, default crowd) and the window
    /// should stay interactive; `--msaa` overrides either.
    pub fn default_samples(&self, window: bool) -> u32 {
        if window && self.kind == "CPU" {
            1
        } else {
            self.samples(4)
        }
    }
}

impl std::fmt::Display for DeviceInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, Vulkan {}, driver {})",
            self.name, self.kind, self.api_version, self.driver
        )
    }
}

/// What the validation layer said during a context's life so far.
#[derive(Debug, Clone, Default)]
pub struct ValidationReport {
    /// Whether validation was asked for.
    pub requested: bool,
    pub layer_loaded: bool,
    pub errors: u64,
    pub warnings: u64,
    /// The first error messages, verbatim.
    pub messages: Vec<String>,
}

/// See [`Context::validation_watch`].
#[derive(Clone)]
pub struct ValidationWatch {
    messages: Arc<Messages>,
    requested: bool,
    layer_loaded: bool,
}

impl ValidationWatch {
    pub fn report(&self) -> ValidationReport {
        ValidationReport {
            requested: self.requested,
            layer_loaded: self.layer_loaded,
            errors: self.messages.errors.load(Ordering::Relaxed),
            warnings: self.messages.warnings.load(Ordering::Relaxed),
            messages: self
                .messages
                .first
                .lock()
                .map(|m| m.clone())
                .unwrap_or_default(),
        }
    }
}

#[derive(Default)]
struct Messages {
    errors: AtomicU64,
    warnings: AtomicU64,
    first: Mutex<Vec<String>>,
}

const KEPT_MESSAGES: usize = 32;

unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: `user` is the `Messages` the Context holds an Arc of, which
    // outlives the messenger; `data` and its message are valid for this call.
    let (messages, text) = unsafe {
        let messages = &*(user as *const Messages);
        let p = (*data).p_message;
        let text = if p.is_null() {
            String::from("(no message)")
        } else {
            CStr::from_ptr(p).to_string_lossy().into_owned()
        };
        (messages, text)
    };
    if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        messages.errors.fetch_add(1, Ordering::Relaxed);
        log::error!("validation: {text}");
        if let Ok(mut first) = messages.first.lock()
            && first.len() < KEPT_MESSAGES
        {
            first.push(text);
        }
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
        messages.warnings.fetch_add(1, Ordering::Relaxed);
        log::warn!("validation: {text}");
    }
    vk::FALSE
}

pub struct Context {
    _entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    debug_device: Option<ash::ext::debug_utils::Device>,
    #[allow(
        dead_code,
        reason = "kept for surface and format queries of the viewer"
    )]
    pub(crate) physical: vk::PhysicalDevice,
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    command_pool: Mutex<vk::CommandPool>,
    pub(crate) allocator: ManuallyDrop<Mutex<Allocator>>,
    messages: Arc<Messages>,
    validation_requested: bool,
    layer_loaded: bool,
    force_staging: AtomicBool,
    workgroups_x_cap: AtomicU32,
    storage_range_cap: AtomicU64,
    pub info: DeviceInfo,
}

fn device_kind(t: vk::PhysicalDeviceType) -> (u32, &'static str) {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => (0, "discrete GPU"),
        vk::PhysicalDeviceType::INTEGRATED_GPU => (1, "integrated GPU"),
        vk::PhysicalDeviceType::VIRTUAL_GPU => (2, "virtual GPU"),
        vk::PhysicalDeviceType::CPU => (3, "CPU"),
        _ => (4, "other"),
    }
}

fn version_string(v: u32) -> String {
    format!(
        "{}.{}.{}",
        vk::api_version_major(v),
        vk::api_version_minor(v),
        vk::api_version_patch(v)
    )
}

/// Whether the validation layer is loaded: asked for and installed. Asked
/// for but missing, it is an error where required, else a warning.
fn validation_layer(entry: &ash::Entry, desc: &ContextDesc) -> Result<bool, GpuError> {
    // SAFETY: plain queries on a loaded entry.
    let layers = unsafe { entry.enumerate_instance_layer_properties() }
        .call("vkEnumerateInstanceLayerProperties")?;
    let layer_available = layers
        .iter()
        .any(|l| l.layer_name_as_c_str() == Ok(VALIDATION_LAYER));
    let layer_loaded = desc.validation && layer_available;
    if desc.validation && !layer_available {
        if desc.require_validation {
            return Err(GpuError::NoValidationLayer);
        }
        eprintln!(
            "warning: running WITHOUT the validation layer: VK_LAYER_KHRONOS_validation is \
             not installed (`apt-get install vulkan-validationlayers`){}",
            if validation_layer_optional() {
                format!("; {SKIP_VALIDATION_LAYER_ENV}=1 allows it")
            } else {
                String::new()
            }
        );
    }
    Ok(layer_loaded)
}

/// The instance extensions to enable: debug utils (with validation), the
/// surface's, and portability enumeration where offered (MoltenVK); with
/// whether debug utils is among them and the instance flags.
fn instance_extensions(
    entry: &ash::Entry,
    desc: &ContextDesc,
) -> Result<(bool, Vec<*const std::ffi::c_char>, vk::InstanceCreateFlags), GpuError> {
    // SAFETY: a plain query on a loaded entry.
    let extensions = unsafe { entry.enumerate_instance_extension_properties(None) }
        .call("vkEnumerateInstanceExtensionProperties")?;
    let has_ext = |name: &CStr| {
        extensions
            .iter()
            .any(|e| e.extension_name_as_c_str() == Ok(name))
    };
    let debug_utils = desc.validation && has_ext(ash::ext::debug_utils::NAME);
    let mut ext_names = Vec::new();
    let mut flags = vk::InstanceCreateFlags::empty();
    if debug_utils {
        ext_names.push(ash::ext::debug_utils::NAME.as_ptr());
    }
    for e in &desc.surface_extensions {
        ext_names.push(e.as_ptr());
    }
    if has_ext(ash::khr::portability_enumeration::NAME) {
        // Lets portability drivers (MoltenVK) be enumerated.
        ext_names.push(ash::khr::portability_enumeration::NAME.as_ptr());
        flags |= vk::InstanceCreateFlags::ENUMERATE_PORTABILITY_KHR;
    }
    Ok((debug_utils, ext_names, flags))
}

/// What the device offers that orrery enables: Vulkan 1.3 dynamic
/// rendering (drawing), the swapchain (with a surface), per-sample shading
/// and the memory budget; recorded in `info` with the device's memory.
fn device_features(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    desc: &ContextDesc,
    info: DeviceInfo,
) -> (DeviceInfo, Offered) {
    // SAFETY: plain queries on a valid physical device.
    let (props, dev_exts) = unsafe {
        (
            instance.get_physical_device_properties(physical),
            instance
                .enumerate_device_extension_properties(physical)
                .unwrap_or_default(),
        )
    };
    let mut f13 = vk::PhysicalDeviceVulkan13Features::default();
    let api13 = props.api_version >= vk::API_VERSION_1_3;
    if api13 {
        let mut f2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut f13);
        // SAFETY: valid physical device; the chain lives for the call.
        unsafe { instance.get_physical_device_features2(physical, &mut f2) };
    }
    let rendering = api13 && f13.dynamic_rendering == vk::TRUE;
    let swapchain = !desc.surface_extensions.is_empty()
        && dev_exts
            .iter()
            .any(|e| e.extension_name_as_c_str() == Ok(ash::khr::swapchain::NAME));
    // SAFETY: a plain query on a valid physical device.
    let sample_shading =
        unsafe { instance.get_physical_device_features(physical) }.sample_rate_shading == vk::TRUE;
    let mut info = info;
    info.rendering = rendering;
    info.swapchain = swapchain;
    info.sample_shading = sample_shading;
    let has = |name: &CStr| {
        dev_exts
            .iter()
            .any(|e| e.extension_name_as_c_str() == Ok(name))
    };
    let budget_ext = has(ash::ext::memory_budget::NAME);
    info.device_memory = device_memory(instance, physical, budget_ext);
    // The tests' hook, as `ORRERY_HOST_MEMORY` is for host memory.
    if let Some(v) = std::env::var("ORRERY_DEVICE_MEMORY")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        info.device_memory = (v, "ORRERY_DEVICE_MEMORY");
    }
    (
        info,
        Offered {
            api13,
            rendering,
            swapchain,
            sample_shading,
            budget_ext,
        },
    )
}

/// The logical device with one queue of `queue_family` and what
/// [`device_features`] found enabled.
fn create_device(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    queue_family: u32,
    offered: &Offered,
) -> Result<ash::Device, GpuError> {
    let Offered {
        api13,
        rendering,
        swapchain,
        sample_shading,
        budget_ext,
    } = *offered;
    let priorities = [1.0f32];
    let queue_info = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(queue_family)
        .queue_priorities(&priorities)];
    let mut device_exts: Vec<*const std::ffi::c_char> = Vec::new();
    if swapchain {
        device_exts.push(ash::khr::swapchain::NAME.as_ptr());
    }
    if budget_ext {
        device_exts.push(ash::ext::memory_budget::NAME.as_ptr());
    }
    let mut enable13 = vk::PhysicalDeviceVulkan13Features::default().dynamic_rendering(rendering);
    let features = vk::PhysicalDeviceFeatures::default().sample_rate_shading(sample_shading);
    let mut device_info = vk::DeviceCreateInfo::default()
        .queue_create_infos(&queue_info)
        .enabled_extension_names(&device_exts)
        .enabled_features(&features);
    if api13 {
        device_info = device_info.push_next(&mut enable13);
    }
    fault::check("vkCreateDevice")?;
    // SAFETY: valid physical device and create info.
    let device =
        unsafe { instance.create_device(physical, &device_info, None) }.call("vkCreateDevice")?;
    Ok(device)
}

/// The optional features [`device_features`] found.
#[derive(Clone, Copy)]
struct Offered {
    api13: bool,
    rendering: bool,
    swapchain: bool,
    sample_shading: bool,
    budget_ext: bool,
}

impl Context {
    pub fn new(desc: &ContextDesc) -> Result<Context, GpuError> {
        fault::from_env();
        // SAFETY: loading the system Vulkan library; ash checks the symbols.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| GpuError::NoLoader(e.to_string()))?;

        let layer_loaded = validation_layer(&entry, desc)?;
        let (debug_utils, ext_names, flags) = instance_extensions(&entry, desc)?;
        let layer_names = if layer_loaded {
            vec![VALIDATION_LAYER.as_ptr()]
        } else {
            vec![]
        };

        let messages = Arc::<Messages>::default();
        let mut messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(
                vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                    | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
            )
            .message_type(
                vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                    | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                    | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
            )
            .pfn_user_callback(Some(debug_callback))
            .user_data(&*messages as *const Messages as *mut c_void);

        let app_name = CString::new("orrery").unwrap();
        let app = vk::ApplicationInfo::default()
            .application_name(&app_name)
            .application_version(vk::make_api_version(0, 0, 1, 0))
            .engine_name(&app_name)
            .api_version(vk::API_VERSION_1_3);
        let mut create = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layer_names)
            .enabled_extension_names(&ext_names)
            .flags(flags);
        if debug_utils {
            // Also reports problems in vkCreateInstance / vkDestroyInstance.
            create = create.push_next(&mut messenger_info);
        }
        fault::check("vkCreateInstance")?;
        // SAFETY: every pointer in `create` outlives the call.
        let instance = match unsafe { entry.create_instance(&create, None) } {
            Ok(i) => i,
            Err(vk::Result::ERROR_INCOMPATIBLE_DRIVER) => return Err(GpuError::NoDevice),
            Err(result) => {
                return Err(GpuError::Vk {
                    call: "vkCreateInstance",
                    result,
                });
            }
        };
        // From here on everything made is held by `partial`, whose `Drop`
        // destroys it if a later step fails.
        let mut partial = Partial {
            instance: Some(instance),
            debug: None,
            device: None,
            command_pool: vk::CommandPool::null(),
        };
        let instance = partial.instance.clone().expect("just set");
        if debug_utils {
            let loader = ash::ext::debug_utils::Instance::new(&entry, &instance);
            fault::check("vkCreateDebugUtilsMessengerEXT")?;
            // SAFETY: valid instance; the info's user data outlives the messenger.
            let messenger = unsafe { loader.create_debug_utils_messenger(&messenger_info, None) }
                .call("vkCreateDebugUtilsMessengerEXT")?;
            partial.debug = Some((loader, messenger));
        }
        let chosen = choose_device(&instance, desc.device.as_deref())?;
        let (physical, queue_family, info) = chosen;

        let (info, offered) = device_features(&instance, physical, desc, info);
        let device = create_device(&instance, physical, queue_family, &offered)?;
        partial.device = Some(device.clone());
        // SAFETY: the queue family and index 0 were requested above.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(queue_family)
            .flags(vk::CommandPoolCreateFlags::TRANSIENT);
        fault::check("vkCreateCommandPool")?;
        // SAFETY: valid device.
        let command_pool =
            unsafe { device.create_command_pool(&pool_info, None) }.call("vkCreateCommandPool")?;
        partial.command_pool = command_pool;
        fault::check("gpu_allocator::Allocator::new")?;
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: gpu_allocator::AllocationSizes::new(64 << 20, 64 << 20),
        })
        .map_err(|source| GpuError::Alloc {
            name: "allocator".into(),
            source,
        })?;
        let debug = partial.debug.take();
        let debug_device = debug
            .as_ref()
            .map(|_| ash::ext::debug_utils::Device::new(&instance, &device));
        // The context owns everything now.
        std::mem::forget(partial);

        Ok(Context {
            _entry: entry,
            instance,
            debug,
            debug_device,
            physical,
            device,
            queue,
            command_pool: Mutex::new(command_pool),
            allocator: ManuallyDrop::new(Mutex::new(allocator)),
            messages,
            validation_requested: desc.validation,
            layer_loaded,
            force_staging: AtomicBool::new(false),
            workgroups_x_cap: AtomicU32::new(0),
            // A test hook, like `cap_storage_range`, for the commands.
            storage_range_cap: AtomicU64::new(
                std::env::var("ORRERY_MAX_STORAGE_RANGE")
                    .ok()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0),
            ),
            info,
        })
    }

    /// Waits until the device has finished all submitted work.
    pub fn wait_idle(&self) -> Result<(), GpuError> {
        // SAFETY: valid device; external synchronisation of the queue is the
        // caller's (orrery uses one thread per context).
        unsafe { self.device.device_wait_idle() }.call("vkDeviceWaitIdle")
    }

    pub(crate) fn entry(&self) -> &ash::Entry {
        &self._entry
    }

    /// The validation layer's message counts so far.
    pub fn validation_report(&self) -> ValidationReport {
        self.validation_watch().report()
    }

    /// A handle that keeps counting until the context is gone, so that
    /// problems found at teardown (objects not destroyed before
    /// `vkDestroyDevice`) can be read after the context drops.
    pub fn validation_watch(&self) -> ValidationWatch {
        ValidationWatch {
            messages: self.messages.clone(),
            requested: self.validation_requested,
            layer_loaded: self.layer_loaded,
        }
    }

    /// Sends every upload and readback through a staging buffer and a
    /// transfer, as on a GPU whose device-local memory is not host-visible,
    /// even where it is (lavapipe); the tests use it to cover that path.
    pub fn force_staging(&self, on: bool) {
        self.force_staging.store(on, Ordering::Relaxed);
    }

    pub(crate) fn staging_forced(&self) -> bool {
        self.force_staging.load(Ordering::Relaxed)
    }

    /// Dispatches at most `cap` workgroups along x (`None`: the device's
    /// `maxComputeWorkGroupCount[0]`), so the tests reach the 2-D grid path
    /// (past 65,535 × 64 invocations on most devices) with small scenes.
    pub fn cap_workgroups_x(&self, cap: Option<u32>) {
        self.workgroups_x_cap
            .store(cap.unwrap_or(0), Ordering::Relaxed);
    }

    /// Binds at most `cap` bytes of a storage buffer (`None`: the device's
    /// `maxStorageBufferRange`), so the tests split scenes across binding
    /// windows ([`super::window`]) with small scenes. Applies to objects
    /// created afterwards.
    pub fn cap_storage_range(&self, cap: Option<u64>) {
        self.storage_range_cap
            .store(cap.unwrap_or(0), Ordering::Relaxed);
    }

    /// The most bytes one storage-buffer binding may see.
    pub fn max_storage_range(&self) -> u64 {
        let limit = self.info.max_storage_buffer_range;
        match self.storage_range_cap.load(Ordering::Relaxed) {
            0 => limit,
            cap => cap.min(limit),
        }
    }

    /// The most workgroups one dispatch may have along x.
    pub fn max_workgroups_x(&self) -> u32 {
        let limit = self.info.max_workgroup_count[0].max(1);
        match self.workgroups_x_cap.load(Ordering::Relaxed) {
            0 => limit,
            cap => cap.min(limit),
        }
    }

    /// Names a Vulkan object for the validation layer and debuggers.
    pub(crate) fn set_name<H: vk::Handle>(&self, handle: H, name: &str) {
        let Some(dd) = &self.debug_device else {
            return;
        };
        let Ok(cname) = CString::new(name) else {
            return;
        };
        let info = vk::DebugUtilsObjectNameInfoEXT::default()
            .object_handle(handle)
            .object_name(&cname);
        // SAFETY: the handle belongs to this device; naming is best-effort.
        let _ = unsafe { dd.set_debug_utils_object_name(&info) };
    }

    /// Runs `f` with the context's command pool, held for the call (the
    /// window's overlay UI uploads its textures with buffers from it, and
    /// submits them to the queue: the held mutex synchronises that too).
    pub(crate) fn with_command_pool<R>(&self, f: impl FnOnce(vk::CommandPool) -> R) -> R {
        let pool = self.command_pool.lock().expect("command pool lock");
        f(*pool)
    }

    /// Runs `f` with the queue, externally synchronised as `vkQueueSubmit`
    /// and `vkQueuePresentKHR` require: every use of the queue holds the
    /// command pool's mutex (here, in [`with_command_pool`](Self::with_command_pool)
    /// and in [`submit_and_wait`](Self::submit_and_wait)).
    pub(crate) fn with_queue<R>(&self, f: impl FnOnce(vk::Queue) -> R) -> R {
        let _held = self.command_pool.lock().expect("command pool lock");
        f(self.queue)
    }

    /// Records commands with `record`, submits them and waits for completion.
    pub fn submit_and_wait(
        &self,
        name: &str,
        record: impl FnOnce(vk::CommandBuffer),
    ) -> Result<(), GpuError> {
        let pool = self.command_pool.lock().expect("command pool lock");
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(*pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        fault::check("vkAllocateCommandBuffers")?;
        // SAFETY: the pool is externally synchronised by the mutex held here.
        let cmd = unsafe { self.device.allocate_command_buffers(&alloc) }
            .call("vkAllocateCommandBuffers")?[0];
        self.set_name(cmd, name);
        let result = self.record_submit_wait(cmd, record);
        // SAFETY: the submission has completed (or never started).
        unsafe { self.device.free_command_buffers(*pool, &[cmd]) };
        result
    }

    fn record_submit_wait(
        &self,
        cmd: vk::CommandBuffer,
        record: impl FnOnce(vk::CommandBuffer),
    ) -> Result<(), GpuError> {
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: a freshly allocated primary command buffer.
        unsafe { self.device.begin_command_buffer(cmd, &begin) }.call("vkBeginCommandBuffer")?;
        record(cmd);
        // SAFETY: recording was begun above.
        unsafe { self.device.end_command_buffer(cmd) }.call("vkEndCommandBuffer")?;
        fault::check("vkCreateFence")?;
        // SAFETY: valid device.
        let fence = unsafe {
            self.device
                .create_fence(&vk::FenceCreateInfo::default(), None)
        }
        .call("vkCreateFence")?;
        let cmds = [cmd];
        let submit = [vk::SubmitInfo::default().command_buffers(&cmds)];
        // SAFETY: the command buffer is recorded; the queue is externally
        // synchronised by the command pool's mutex, which the caller
        // (`submit_and_wait`) holds, as every use of the queue does.
        let result = unsafe { self.device.queue_submit(self.queue, &submit, fence) }
            .call("vkQueueSubmit")
            .and_then(|_| {
                // SAFETY: the fence was submitted above.
                unsafe { self.device.wait_for_fences(&[fence], true, u64::MAX) }
                    .call("vkWaitForFences")
            });
        // SAFETY: the fence is signalled or was never submitted.
        unsafe { self.device.destroy_fence(fence, None) };
        result
    }
}

/// The largest device-local heap's budget (`VK_EXT_memory_budget`, when
/// the device has it) or size.
fn device_memory(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    budget_ext: bool,
) -> (u64, &'static str) {
    let mut budget = vk::PhysicalDeviceMemoryBudgetPropertiesEXT::default();
    let mut props = vk::PhysicalDeviceMemoryProperties2::default();
    if budget_ext {
        props = props.push_next(&mut budget);
    }
    // SAFETY: a plain query on a valid physical device; the chain lives for the call.
    unsafe { instance.get_physical_device_memory_properties2(physical, &mut props) };
    let heaps = props.memory_properties;
    let local = (0..heaps.memory_heap_count as usize)
        .filter(|&h| {
            heaps.memory_heaps[h]
                .flags
                .contains(vk::MemoryHeapFlags::DEVICE_LOCAL)
        })
        .max_by_key(|&h| heaps.memory_heaps[h].size);
    match local {
        Some(h) if budget_ext => (budget.heap_budget[h], "VK_EXT_memory_budget"),
        Some(h) => (heaps.memory_heaps[h].size, "the device-local heap's size"),
        None => (u64::MAX, "unknown"),
    }
}

/// Picks discrete > integrated > virtual > CPU (or the `--device` match) among
/// devices with a compute queue, and says which on stderr.
fn choose_device(
    instance: &ash::Instance,
    filter: Option<&str>,
) -> Result<(vk::PhysicalDevice, u32, DeviceInfo), GpuError> {
    // SAFETY: valid instance.
    let devices =
        unsafe { instance.enumerate_physical_devices() }.call("vkEnumeratePhysicalDevices")?;
    let mut candidates = Vec::new();
    for pd in devices {
        // SAFETY: `pd` came from this instance.
        let (props, families) = unsafe {
            (
                instance.get_physical_device_properties(pd),
                instance.get_physical_device_queue_family_properties(pd),
            )
        };
        let Some((family, fam)) = families.iter().enumerate().find(|(_, f)| {
            f.queue_flags
                .contains(vk::QueueFlags::COMPUTE | vk::QueueFlags::GRAPHICS)
        }) else {
            continue;
        };
        let name = props
            .device_name_as_c_str()
            .map(|c| c.to_string_lossy().into_owned())
            .unwrap_or_else(|_| "(unnamed device)".into());
        let (rank, kind) = device_kind(props.device_type);
        let limits = props.limits;
        let info = DeviceInfo {
            name,
            kind,
            api_version: version_string(props.api_version),
            driver: version_string(props.driver_version),
            max_storage_buffer_range: limits.max_storage_buffer_range as u64,
            max_workgroup_count: limits.max_compute_work_group_count,
            timestamp_period_ns: (fam.timestamp_valid_bits > 0 && limits.timestamp_period > 0.0)
                .then_some(limits.timestamp_period as f64),
            rendering: false,
            swapchain: false,
            sample_shading: false,
            sample_counts: (limits.framebuffer_color_sample_counts
                & limits.framebuffer_depth_sample_counts)
                .as_raw(),
            queue_family: family as u32,
            device_memory: (u64::MAX, "unknown"),
        };
        candidates.push((rank, pd, family as u32, info));
    }
    if candidates.is_empty() {
        return Err(GpuError::NoDevice);
    }
    candidates.sort_by_key(|c| c.0);
    let pick = match filter {
        Some(f) => {
            let needle = f.to_lowercase();
            candidates
                .iter()
                .position(|c| c.3.name.to_lowercase().contains(&needle))
                .ok_or_else(|| GpuError::NoMatchingDevice {
                    filter: f.to_string(),
                    available: candidates
                        .iter()
                        .map(|c| format!("{:?}", c.3.name))
                        .collect::<Vec<_>>()
                        .join(", "),
                })?
        }
        None => 0,
    };
    let (_, pd, family, info) = candidates.swap_remove(pick);
    Ok((pd, family, info))
}

/// What [`Context::new`] has made so far, destroyed in reverse order if a
/// later step fails.
struct Partial {
    instance: Option<ash::Instance>,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    device: Option<ash::Device>,
    command_pool: vk::CommandPool,
}

impl Drop for Partial {
    fn drop(&mut self) {
        // SAFETY: nothing else was created from these objects; null handles
        // are ignored.
        unsafe {
            if let Some(d) = &self.device {
                d.destroy_command_pool(self.command_pool, None);
                d.destroy_device(None);
            }
            if let Some((loader, m)) = &self.debug {
                loader.destroy_debug_utils_messenger(*m, None);
            }
            if let Some(i) = &self.instance {
                i.destroy_instance(None);
            }
        }
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        // SAFETY: reverse creation order, after the device is idle; the
        // owners of buffers and pipelines destroyed them before this.
        unsafe {
            let _ = self.device.device_wait_idle();
            let pool = self.command_pool.get_mut().map(|p| *p).unwrap_or_default();
            self.device.destroy_command_pool(pool, None);
            ManuallyDrop::drop(&mut self.allocator);
            self.device.destroy_device(None);
            if let Some((loader, m)) = self.debug.take() {
                loader.destroy_debug_utils_messenger(m, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}
