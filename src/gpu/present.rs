//! Presenting to a window: surface, swapchain (recreated when out of date,
//! suboptimal or resized; skipped while minimised), frames in flight with
//! fences, and one command buffer per frame holding the compute passes and
//! the draw. Timestamps per frame in flight give the GPU time of each pass.

use ash::vk;
use raw_window_handle::{RawDisplayHandle, RawWindowHandle};

use gpu_allocator::MemoryLocation;

use super::{
    Context, GpuError, VkCall,
    buffer::{Buffer, BufferDesc},
    draw::{
        Backdrop, BackdropCounts, DEPTH_FORMAT, Drawn, View, begin_overlay, begin_rendering,
        end_rendering_then,
    },
    fault,
    image::{Image, ImageDesc},
    overlay::OverlayRenderer,
    stage::Stage,
};

pub const FRAMES_IN_FLIGHT: usize = 2;
/// Timestamps per frame (see [`Presenter::frame`]).
const QUERIES: u32 = 5;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum PresentMode {
    /// Vsync, always available.
    #[default]
    Fifo,
    Mailbox,
    Immediate,
}

impl PresentMode {
    fn vk(self) -> vk::PresentModeKHR {
        match self {
            PresentMode::Fifo => vk::PresentModeKHR::FIFO,
            PresentMode::Mailbox => vk::PresentModeKHR::MAILBOX,
            PresentMode::Immediate => vk::PresentModeKHR::IMMEDIATE,
        }
    }
}

/// GPU times of one presented frame, milliseconds.
#[derive(Debug, Clone, Copy, Default)]
pub struct PassTimes {
    pub sample_ms: f64,
    pub propagate_ms: f64,
    pub draw_ms: f64,
    /// The overlay UI's pass, when it was drawn.
    pub ui_ms: Option<f64>,
}

struct Targets {
    swapchain: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    views: Vec<vk::ImageView>,
    /// Signalled when an image's rendering is done; one per image.
    rendered: Vec<vk::Semaphore>,
    extent: vk::Extent2D,
    /// Always there once the targets are stored in the presenter (made
    /// last, so a failure part-way can destroy what exists).
    depth: Option<Image>,
    msaa: Option<Image>,
    /// Where the swapchain's images can be copied into (`TRANSFER_DST`);
    /// otherwise every frame draws its grid.
    backdrop: Option<Backdrop>,
}

struct Frame {
    cmd: vk::CommandBuffer,
    acquired: vk::Semaphore,
    fence: vk::Fence,
    queries: vk::QueryPool,
    submitted: bool,
    /// Whether that submission drew the overlay (timestamp 4).
    overlaid: bool,
    /// Host-visible: the cull's counters as that submission left them.
    counts: Option<Buffer>,
}

pub struct Presenter {
    surface_loader: ash::khr::surface::Instance,
    swapchain_loader: ash::khr::swapchain::Device,
    surface: vk::SurfaceKHR,
    pub format: vk::Format,
    color_space: vk::ColorSpaceKHR,
    present_mode: vk::PresentModeKHR,
    /// The surface's present modes (of FIFO, MAILBOX, IMMEDIATE).
    modes: Vec<PresentMode>,
    pool: vk::CommandPool,
    frames: Vec<Frame>,
    current: usize,
    targets: Option<Targets>,
    /// How the frames used the backdrop (all zero where the swapchain
    /// cannot be copied into).
    pub backdrop: BackdropCounts,
    /// MSAA samples of the window's colour and depth targets.
    pub samples: u32,
    /// What the last finished frame drew (its cull's counters, copied out
    /// with the frame: reading them waits for nothing).
    pub last_drawn: Option<Drawn>,
}

/// Instance extensions a surface on this display needs.
pub fn surface_extensions(
    display: RawDisplayHandle,
) -> Result<Vec<&'static std::ffi::CStr>, GpuError> {
    let names =
        ash_window::enumerate_required_extensions(display).call("enumerate_required_extensions")?;
    // SAFETY: ash-window returns pointers to static NUL-terminated names.
    Ok(names
        .iter()
        .map(|&p| unsafe { std::ffi::CStr::from_ptr(p) })
        .collect())
}

/// Ends `frame`'s command buffer (its last timestamp, 4 after an overlay
/// or 3) and submits it: waiting for the image's acquisition, signalling
/// `rendered`, fencing the slot.
fn submit(
    ctx: &Context,
    frame: &Frame,
    rendered: vk::Semaphore,
    (queries, overlaid): (Option<vk::QueryPool>, bool),
) -> Result<(), GpuError> {
    let d = &ctx.device;
    let waits = [frame.acquired];
    let stages =
        [vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT | vk::PipelineStageFlags::TRANSFER];
    let signals = [rendered];
    let cmds = [frame.cmd];
    let submit = [vk::SubmitInfo::default()
        .wait_semaphores(&waits)
        .wait_dst_stage_mask(&stages)
        .command_buffers(&cmds)
        .signal_semaphores(&signals)];
    // SAFETY: recorded buffer, semaphores and fence as required by the
    // spec; the queue is externally synchronised by `with_queue`.
    unsafe {
        if let Some(q) = queries {
            let last = if overlaid { 4 } else { 3 };
            d.cmd_write_timestamp(frame.cmd, vk::PipelineStageFlags::BOTTOM_OF_PIPE, q, last);
        }
        d.end_command_buffer(frame.cmd).call("vkEndCommandBuffer")?;
        ctx.with_queue(|queue| d.queue_submit(queue, &submit, frame.fence))
            .call("vkQueueSubmit")?;
    }
    Ok(())
}

/// The pass times of `frame`'s last submission (done), from its
/// timestamps: 0–3 before sampling, propagation and drawing and after
/// drawing; 4 after the overlay (the frame's last).
fn frame_times(ctx: &Context, frame: &Frame) -> Option<PassTimes> {
    let d = &ctx.device;
    let mut times = None;
    if frame.submitted
        && let Some(period) = ctx.info.timestamp_period_ns
    {
        let mut stamps = [0u64; QUERIES as usize];
        // SAFETY: the slot's submission has completed.
        let ok = unsafe {
            d.get_query_pool_results(frame.queries, 0, &mut stamps, vk::QueryResultFlags::TYPE_64)
        };
        if ok.is_ok() {
            let ms = |a: u64, b: u64| b.wrapping_sub(a) as f64 * period / 1e6;
            times = Some(PassTimes {
                sample_ms: ms(stamps[0], stamps[1]),
                propagate_ms: ms(stamps[1], stamps[2]),
                draw_ms: ms(stamps[2], stamps[3]),
                ui_ms: frame.overlaid.then(|| ms(stamps[3], stamps[4])),
            });
        }
    }
    times
}

super::guard::destroy_by_method!(Presenter);

/// A surface not yet owned by its presenter, destroyed by its loader.
struct OwnedSurface<'a> {
    loader: &'a ash::khr::surface::Instance,
    surface: vk::SurfaceKHR,
}

impl super::guard::Destroy for OwnedSurface<'_> {
    fn destroy(self, _: &Context) {
        // SAFETY: a guarded surface has no swapchain yet.
        unsafe { self.loader.destroy_surface(self.surface, None) };
    }
}

impl Presenter {
    /// A swapchain presenter for the window behind `display` and `window`.
    ///
    /// # Safety
    /// `display` and `window` must be the handles of a live window that
    /// outlives the presenter (destroy the presenter first): the surface
    /// made from them is used until [`Presenter::destroy`].
    pub unsafe fn new(
        ctx: &Context,
        display: RawDisplayHandle,
        window: RawWindowHandle,
        mode: PresentMode,
        samples: u32,
    ) -> Result<Presenter, GpuError> {
        if !ctx.info.swapchain {
            return Err(GpuError::NoSwapchain);
        }
        let surface_loader = ash::khr::surface::Instance::new(ctx.entry(), &ctx.instance);
        fault::check("vkCreateSurfaceKHR")?;
        // SAFETY: the caller's contract: the handles are a live window's that
        // outlives the presenter.
        let surface = unsafe {
            ash_window::create_surface(ctx.entry(), &ctx.instance, display, window, None)
        }
        .call("vkCreateSurfaceKHR")?;
        // Destroyed if anything below fails, until the presenter owns it.
        let owned = super::Guard::new(
            ctx,
            OwnedSurface {
                loader: &surface_loader,
                surface,
            },
        );
        // SAFETY: valid physical device, queue family and surface.
        let queried = unsafe {
            let support = surface_loader
                .get_physical_device_surface_support(ctx.physical, ctx.info.queue_family, surface)
                .call("vkGetPhysicalDeviceSurfaceSupportKHR");
            let formats = surface_loader
                .get_physical_device_surface_formats(ctx.physical, surface)
                .call("vkGetPhysicalDeviceSurfaceFormatsKHR");
            let modes = surface_loader
                .get_physical_device_surface_present_modes(ctx.physical, surface)
                .call("vkGetPhysicalDeviceSurfacePresentModesKHR");
            support.and_then(|a| Ok((a, formats?, modes?)))
        };
        let (supported, formats, modes) = queried?;
        if !supported || formats.is_empty() {
            return Err(GpuError::NoSwapchain);
        }
        let chosen = formats
            .iter()
            .find(|f| {
                f.format == vk::Format::B8G8R8A8_SRGB || f.format == vk::Format::R8G8B8A8_SRGB
            })
            .unwrap_or(&formats[0]);
        let present_mode = if modes.contains(&mode.vk()) {
            mode.vk()
        } else {
            log::warn!("present mode {mode:?} is not supported here; using FIFO");
            vk::PresentModeKHR::FIFO
        };
        let swapchain_loader = ash::khr::swapchain::Device::new(&ctx.instance, &ctx.device);
        let surface = owned.release().surface;
        let presenter = Presenter {
            surface_loader,
            swapchain_loader,
            surface,
            format: chosen.format,
            color_space: chosen.color_space,
            present_mode,
            modes: [
                PresentMode::Fifo,
                PresentMode::Mailbox,
                PresentMode::Immediate,
            ]
            .into_iter()
            .filter(|m| modes.contains(&m.vk()))
            .collect(),
            pool: vk::CommandPool::null(),
            frames: Vec::new(),
            current: 0,
            targets: None,
            backdrop: BackdropCounts::default(),
            samples,
            last_drawn: None,
        };
        // Each object is stored as soon as it exists, so one `destroy`
        // cleans up after a failure at any point (null handles are no-ops).
        super::build(ctx, presenter, |p| p.create_frames(ctx))
    }

    /// The command pool and, per frame in flight, its command buffer,
    /// acquire semaphore, fence and timestamp pool.
    fn create_frames(&mut self, ctx: &Context) -> Result<(), GpuError> {
        let d = &ctx.device;
        // SAFETY: valid device; everything created is stored in `self` and
        // destroyed in `destroy`.
        unsafe {
            fault::check("vkCreateCommandPool")?;
            self.pool = d
                .create_command_pool(
                    &vk::CommandPoolCreateInfo::default()
                        .queue_family_index(ctx.info.queue_family)
                        .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER),
                    None,
                )
                .call("vkCreateCommandPool")?;
            fault::check("vkAllocateCommandBuffers")?;
            let cmds = d
                .allocate_command_buffers(
                    &vk::CommandBufferAllocateInfo::default()
                        .command_pool(self.pool)
                        .level(vk::CommandBufferLevel::PRIMARY)
                        .command_buffer_count(FRAMES_IN_FLIGHT as u32),
                )
                .call("vkAllocateCommandBuffers")?;
            for cmd in cmds {
                self.frames.push(Frame {
                    cmd,
                    acquired: vk::Semaphore::null(),
                    fence: vk::Fence::null(),
                    queries: vk::QueryPool::null(),
                    submitted: false,
                    overlaid: false,
                    counts: None,
                });
                let frame = self.frames.last_mut().expect("just pushed");
                fault::check("vkCreateSemaphore")?;
                frame.acquired = d
                    .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
                    .call("vkCreateSemaphore")?;
                fault::check("vkCreateFence")?;
                frame.fence = d
                    .create_fence(
                        &vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED),
                        None,
                    )
                    .call("vkCreateFence")?;
                fault::check("vkCreateQueryPool")?;
                frame.queries = d
                    .create_query_pool(
                        &vk::QueryPoolCreateInfo::default()
                            .query_type(vk::QueryType::TIMESTAMP)
                            .query_count(QUERIES),
                        None,
                    )
                    .call("vkCreateQueryPool")?;
            }
        }
        Ok(())
    }

    fn destroy_targets(&mut self, ctx: &Context) {
        if let Some(t) = self.targets.take() {
            self.destroy_parts(ctx, t);
        }
    }

    /// Destroys whatever `t` holds, complete or not.
    fn destroy_parts(&self, ctx: &Context, t: Targets) {
        // SAFETY: the device is idle (callers wait) and nothing uses these.
        unsafe {
            for &s in &t.rendered {
                ctx.device.destroy_semaphore(s, None);
            }
            for &v in &t.views {
                ctx.device.destroy_image_view(v, None);
            }
            self.swapchain_loader.destroy_swapchain(t.swapchain, None);
        }
        for image in [t.depth, t.msaa].into_iter().flatten() {
            ctx.destroy_image(image);
        }
        if let Some(b) = t.backdrop {
            b.destroy(ctx);
        }
    }

    /// Switches to the next present mode the surface supports (FIFO →
    /// mailbox → immediate → FIFO) and recreates the swapchain for a
    /// `width × height` window; returns the mode now used.
    pub fn cycle_present_mode(
        &mut self,
        ctx: &Context,
        width: u32,
        height: u32,
    ) -> Result<PresentMode, GpuError> {
        let now = self
            .modes
            .iter()
            .position(|m| m.vk() == self.present_mode)
            .unwrap_or(0);
        let next = self
            .modes
            .get((now + 1) % self.modes.len().max(1))
            .copied()
            .unwrap_or_default();
        self.present_mode = next.vk();
        self.resize(ctx, width, height)?;
        Ok(next)
    }

    /// (Re)creates the swapchain for a `width × height` window; a zero size
    /// (minimised) leaves none, and frames are skipped until it returns.
    pub fn resize(&mut self, ctx: &Context, width: u32, height: u32) -> Result<(), GpuError> {
        // SAFETY: waiting for idle before destroying in-use targets.
        unsafe { ctx.device.device_wait_idle() }.call("vkDeviceWaitIdle")?;
        let old = self
            .targets
            .as_ref()
            .map(|t| t.swapchain)
            .unwrap_or_default();
        // SAFETY: valid physical device and surface.
        let caps = unsafe {
            self.surface_loader
                .get_physical_device_surface_capabilities(ctx.physical, self.surface)
        }
        .call("vkGetPhysicalDeviceSurfaceCapabilitiesKHR")?;
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: width.clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: height.clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        if extent.width == 0 || extent.height == 0 {
            self.destroy_targets(ctx);
            return Ok(());
        }
        let copyable = caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_DST);
        let usage = if copyable {
            vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_DST
        } else {
            vk::ImageUsageFlags::COLOR_ATTACHMENT
        };
        let mut count = caps.min_image_count + 1;
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(self.surface)
            .min_image_count(count)
            .image_format(self.format)
            .image_color_space(self.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(usage)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(self.present_mode)
            .clipped(true)
            .old_swapchain(old);
        fault::check("vkCreateSwapchainKHR")?;
        // SAFETY: valid create info; the old swapchain is retired here and destroyed below.
        let swapchain = unsafe { self.swapchain_loader.create_swapchain(&info, None) }
            .call("vkCreateSwapchainKHR")?;
        self.destroy_targets(ctx);
        let mut t = Targets {
            swapchain,
            images: Vec::new(),
            views: Vec::new(),
            rendered: Vec::new(),
            extent,
            depth: None,
            msaa: None,
            backdrop: None,
        };
        match self.fill_targets(ctx, &mut t, copyable) {
            Ok(()) => {
                self.targets = Some(t);
                Ok(())
            }
            Err(e) => {
                self.destroy_parts(ctx, t);
                Err(e)
            }
        }
    }

    /// The swapchain's images, their views and "rendered" semaphores, the
    /// depth and MSAA targets, and the backdrop where the images can be
    /// copied into, each stored in `t` as it is made.
    fn fill_targets(&self, ctx: &Context, t: &mut Targets, copyable: bool) -> Result<(), GpuError> {
        // SAFETY: images of the swapchain just created.
        t.images = unsafe { self.swapchain_loader.get_swapchain_images(t.swapchain) }
            .call("vkGetSwapchainImagesKHR")?;
        for &image in &t.images {
            let vi = vk::ImageViewCreateInfo::default()
                .image(image)
                .view_type(vk::ImageViewType::TYPE_2D)
                .format(self.format)
                .subresource_range(super::image::range(vk::ImageAspectFlags::COLOR));
            // SAFETY: valid image and create info.
            unsafe {
                fault::check("vkCreateImageView")?;
                t.views.push(
                    ctx.device
                        .create_image_view(&vi, None)
                        .call("vkCreateImageView")?,
                );
                fault::check("vkCreateSemaphore")?;
                t.rendered.push(
                    ctx.device
                        .create_semaphore(&vk::SemaphoreCreateInfo::default(), None)
                        .call("vkCreateSemaphore")?,
                );
            }
        }
        t.depth = Some(ctx.create_image(&ImageDesc {
            name: "window depth",
            width: t.extent.width,
            height: t.extent.height,
            format: DEPTH_FORMAT,
            usage: vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT
                | vk::ImageUsageFlags::TRANSIENT_ATTACHMENT,
            samples: self.samples,
            mip_levels: 1,
        })?);
        if self.samples > 1 {
            t.msaa = Some(ctx.create_image(&ImageDesc {
                name: "window msaa",
                width: t.extent.width,
                height: t.extent.height,
                format: self.format,
                // Not transient: the backdrop is copied in.
                usage: vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_DST,
                samples: self.samples,
                mip_levels: 1,
            })?);
        }
        if copyable {
            t.backdrop = Some(Backdrop::new(
                ctx,
                t.extent.width,
                t.extent.height,
                self.format,
                self.samples,
            )?);
        }
        Ok(())
    }

    pub fn extent(&self) -> Option<vk::Extent2D> {
        self.targets.as_ref().map(|t| t.extent)
    }

    /// Renders and presents one frame, and, with `overlay`, its draws in a
    /// second pass over the finished picture (loaded, not cleared). Returns the GPU
    /// times of the frame that last used this frame slot, when timestamps
    /// exist. An out-of-date or suboptimal swapchain is recreated at the
    /// window's current size.
    pub fn frame(
        &mut self,
        ctx: &Context,
        stage: &Stage,
        view_of: &dyn Fn(f64) -> View,
        time: f32,
        window_size: (u32, u32),
        overlay: Option<&mut OverlayRenderer>,
    ) -> Result<Option<PassTimes>, GpuError> {
        if self.targets.is_none() {
            if window_size.0 == 0 || window_size.1 == 0 {
                return Ok(None);
            }
            self.resize(ctx, window_size.0, window_size.1)?;
            if self.targets.is_none() {
                return Ok(None);
            }
        }
        let d = &ctx.device;
        let frame = &self.frames[self.current];
        // SAFETY: waiting for this slot's previous submission before reusing it.
        unsafe { d.wait_for_fences(&[frame.fence], true, u64::MAX) }.call("vkWaitForFences")?;
        let times = frame_times(ctx, frame);
        self.fit_counts(ctx, stage)?;
        let frame = &self.frames[self.current];
        let targets = self.targets.as_mut().unwrap();
        // SAFETY: the acquire semaphore of this slot is unsignalled (its last wait completed).
        let acquired = unsafe {
            self.swapchain_loader.acquire_next_image(
                targets.swapchain,
                u64::MAX,
                frame.acquired,
                vk::Fence::null(),
            )
        };
        let index = match acquired {
            Ok((i, _suboptimal)) => i,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                self.resize(ctx, window_size.0, window_size.1)?;
                return Ok(times);
            }
            Err(result) => {
                return Err(GpuError::Vk {
                    call: "vkAcquireNextImageKHR",
                    result,
                });
            }
        };
        let image = targets.images[index as usize];
        let view_handle = targets.views[index as usize];
        let rendered = targets.rendered[index as usize];
        let extent = targets.extent;
        let view = view_of(extent.width as f64 / extent.height.max(1) as f64);
        // SAFETY: the slot's command buffer is no longer in use (fence waited).
        unsafe {
            d.reset_fences(&[frame.fence]).call("vkResetFences")?;
            d.reset_command_buffer(frame.cmd, vk::CommandBufferResetFlags::empty())
                .call("vkResetCommandBuffer")?;
            d.begin_command_buffer(
                frame.cmd,
                &vk::CommandBufferBeginInfo::default()
                    .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )
            .call("vkBeginCommandBuffer")?;
            d.cmd_reset_query_pool(frame.cmd, frame.queries, 0, QUERIES);
        }
        let cmd = frame.cmd;
        let queries = ctx.info.timestamp_period_ns.map(|_| frame.queries);
        stage.record_compute(ctx, cmd, time, queries);
        stage.renderer.record_cull(ctx, cmd, &view, extent);
        if let Some(b) = &frame.counts {
            stage.renderer.record_counter_copy(ctx, cmd, b);
        }
        let depth = targets.depth.as_ref().expect("stored targets are complete");
        let backdrop = targets.backdrop.as_mut().and_then(|b| {
            let used = stage.renderer.record_backdrop(ctx, cmd, &view, b, depth);
            self.backdrop.count(used);
            used.starts_frame().then_some(&*b)
        });
        begin_rendering(
            ctx,
            cmd,
            targets.msaa.as_ref().map(|m| (m.raw, m.view)),
            (image, view_handle),
            depth,
            extent,
            backdrop,
        );
        stage
            .renderer
            .record_draws(ctx, cmd, &view, extent, backdrop.is_none());
        let overlaid = overlay.is_some();
        if let Some(ui) = overlay {
            // SAFETY: a recording command buffer inside the pass begun above.
            unsafe {
                d.cmd_end_rendering(cmd);
                if let Some(q) = queries {
                    d.cmd_write_timestamp(cmd, vk::PipelineStageFlags::BOTTOM_OF_PIPE, q, 3);
                }
            }
            begin_overlay(d, cmd, (image, view_handle), extent);
            if let Err(e) = ui.record(cmd, extent) {
                // SAFETY: inside the overlay pass; the buffer is abandoned
                // (reset before its next use) and the frame not submitted.
                unsafe {
                    d.cmd_end_rendering(cmd);
                    let _ = d.end_command_buffer(cmd);
                }
                return Err(e);
            }
        }
        end_rendering_then(
            d,
            cmd,
            image,
            (
                vk::ImageLayout::PRESENT_SRC_KHR,
                vk::AccessFlags::empty(),
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
            ),
        );
        submit(ctx, frame, rendered, (queries, overlaid))?;
        let signals = [rendered];
        self.frames[self.current].submitted = true;
        self.frames[self.current].overlaid = overlaid;
        let swapchains = [targets.swapchain];
        let indices = [index];
        let present = vk::PresentInfoKHR::default()
            .wait_semaphores(&signals)
            .swapchains(&swapchains)
            .image_indices(&indices);
        // SAFETY: the image was acquired and its rendering is signalled; the
        // queue is externally synchronised by `with_queue`.
        let presented =
            ctx.with_queue(|queue| unsafe { self.swapchain_loader.queue_present(queue, &present) });
        self.current = (self.current + 1) % FRAMES_IN_FLIGHT;
        match presented {
            Ok(false) => Ok(times),
            Ok(true) | Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => {
                self.resize(ctx, window_size.0, window_size.1)?;
                Ok(times)
            }
            Err(result) => Err(GpuError::Vk {
                call: "vkQueuePresentKHR",
                result,
            }),
        }
    }

    /// The current slot's counters buffer: read (its submission is done),
    /// then made to fit `stage`'s counters for this submission.
    fn fit_counts(&mut self, ctx: &Context, stage: &Stage) -> Result<(), GpuError> {
        let count_bytes = stage.renderer.counter_bytes();
        let frame = &self.frames[self.current];
        if frame.submitted
            && let Some(b) = &frame.counts
            && b.size >= count_bytes
            && let Some(bytes) = b.coherent_slice()
        {
            self.last_drawn = Some(stage.renderer.drawn_from(bytes));
        }
        if self.frames[self.current]
            .counts
            .as_ref()
            .is_none_or(|b| b.size < count_bytes)
        {
            if let Some(old) = self.frames[self.current].counts.take() {
                ctx.destroy_buffer(old);
            }
            self.frames[self.current].counts = Some(ctx.create_buffer(&BufferDesc {
                name: "window draw counts",
                size: count_bytes.max(4),
                usage: vk::BufferUsageFlags::TRANSFER_DST,
                location: MemoryLocation::GpuToCpu,
            })?);
        }
        Ok(())
    }

    pub fn destroy(mut self, ctx: &Context) {
        // SAFETY: wait for everything before destroying.
        unsafe {
            let _ = ctx.device.device_wait_idle();
        }
        self.destroy_targets(ctx);
        for f in &mut self.frames {
            if let Some(b) = f.counts.take() {
                ctx.destroy_buffer(b);
            }
        }
        // SAFETY: the device is idle.
        unsafe {
            for f in &self.frames {
                ctx.device.destroy_query_pool(f.queries, None);
                ctx.device.destroy_fence(f.fence, None);
                ctx.device.destroy_semaphore(f.acquired, None);
            }
            ctx.device.destroy_command_pool(self.pool, None);
            self.surface_loader.destroy_surface(self.surface, None);
        }
    }
}
