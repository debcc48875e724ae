//! Colour targets the draw pass renders into besides a swapchain image:
//! the headless [`Offscreen`] image (resolved and read back) and the
//! window's [`Backdrop`] (clear colour and grid, copied in while the view
//! holds still).

use ash::vk;

use gpu_allocator::MemoryLocation;

use super::{
    DEPTH_FORMAT, OFFSCREEN_FORMAT, Renderer, View, begin_rendering, end_rendering_then,
    pass::COPY_SOURCE,
};
use crate::gpu::{
    Buffer, BufferDesc, Context, GpuError, Guard,
    image::{Image, ImageDesc, color_layers, whole},
};

/// What a frame starts from while the view holds still: the clear colour
/// and the ground grid, rendered when the view comes to rest and copied into
/// each frame's colour target ([`Renderer::record_backdrop`],
/// [`begin_rendering`]). On
/// lavapipe the grid's pixels cost ~5 ms of a 1280×720 frame and the copy
/// ~0.3 ms; a still camera watching the crowd is the common case.
pub struct Backdrop {
    pub(super) image: Image,
    /// [`View::backdrop_key`] of the view last rendered into `image`.
    pub(super) drawn_for: Option<[u32; 22]>,
    /// [`View::backdrop_key`] of the last frame's view.
    pub(super) last_view: Option<[u32; 22]>,
}

/// What [`Renderer::record_backdrop`] did for a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackdropUse {
    /// The view moved since the last frame: the frame draws its own grid.
    Bypassed,
    /// The view held still: the backdrop was rendered for it and is copied in.
    Redrawn,
    /// The backdrop was up to date: copied in.
    Copied,
}

impl BackdropUse {
    /// Whether the frame starts from the backdrop (and draws no grid).
    pub fn starts_frame(self) -> bool {
        self != BackdropUse::Bypassed
    }
}

/// How a window's frames used its backdrop, counted by [`BackdropCounts::count`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BackdropCounts {
    /// Frames that started from the backdrop (`Redrawn` or `Copied`).
    pub started: u64,
    /// Of those, the frames that rendered it first (the view came to rest).
    pub rendered: u64,
    /// Frames that drew their own grid (the view moved).
    pub bypassed: u64,
}

impl BackdropCounts {
    pub fn count(&mut self, used: BackdropUse) {
        match used {
            BackdropUse::Bypassed => self.bypassed += 1,
            BackdropUse::Redrawn => {
                self.started += 1;
                self.rendered += 1;
            }
            BackdropUse::Copied => self.started += 1,
        }
    }

    /// Frames counted.
    pub fn frames(&self) -> u64 {
        self.started + self.bypassed
    }
}

impl Backdrop {
    /// A backdrop for colour targets of this size, format and sample count
    /// (the targets need `TRANSFER_DST` usage).
    pub fn new(
        ctx: &Context,
        width: u32,
        height: u32,
        format: vk::Format,
        samples: u32,
    ) -> Result<Backdrop, GpuError> {
        let image = ctx.create_image(&ImageDesc {
            name: "backdrop",
            width,
            height,
            format,
            usage: vk::ImageUsageFlags::COLOR_ATTACHMENT | vk::ImageUsageFlags::TRANSFER_SRC,
            samples,
            mip_levels: 1,
        })?;
        Ok(Backdrop {
            image,
            drawn_for: None,
            last_view: None,
        })
    }

    pub fn destroy(self, ctx: &Context) {
        ctx.destroy_image(self.image);
    }
}

/// Colour (MSAA + resolve), depth and readback for offscreen frames.
pub struct Offscreen {
    msaa: Option<Image>,
    pub color: Image,
    depth: Image,
    readback: Buffer,
}

crate::gpu::guard::destroy_by_method!(Offscreen);

impl Offscreen {
    pub fn new(
        ctx: &Context,
        width: u32,
        height: u32,
        samples: u32,
    ) -> Result<Offscreen, GpuError> {
        // Guards in creation order: a failure destroys what was made.
        let color = Guard::new(
            ctx,
            ctx.create_image(&ImageDesc {
                name: "offscreen color",
                width,
                height,
                format: OFFSCREEN_FORMAT,
                usage: vk::ImageUsageFlags::COLOR_ATTACHMENT
                    | vk::ImageUsageFlags::TRANSFER_SRC
                    | vk::ImageUsageFlags::TRANSFER_DST,
                samples: 1,
                mip_levels: 1,
            })?,
        );
        let msaa = Guard::new(
            ctx,
            (samples > 1)
                .then(|| {
                    ctx.create_image(&ImageDesc {
                        name: "offscreen msaa",
                        width,
                        height,
                        format: OFFSCREEN_FORMAT,
                        // Not transient: a backdrop may be copied in.
                        usage: vk::ImageUsageFlags::COLOR_ATTACHMENT
                            | vk::ImageUsageFlags::TRANSFER_DST,
                        samples,
                        mip_levels: 1,
                    })
                })
                .transpose()?,
        );
        let depth = Guard::new(
            ctx,
            ctx.create_image(&ImageDesc {
                name: "offscreen depth",
                width,
                height,
                format: DEPTH_FORMAT,
                usage: vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT
                    | vk::ImageUsageFlags::TRANSIENT_ATTACHMENT,
                samples,
                mip_levels: 1,
            })?,
        );
        let readback = ctx.create_buffer(&BufferDesc {
            name: "offscreen readback",
            size: width as u64 * height as u64 * 4,
            usage: vk::BufferUsageFlags::TRANSFER_DST,
            location: MemoryLocation::GpuToCpu,
        })?;
        Ok(Offscreen {
            readback,
            depth: depth.release(),
            msaa: msaa.release(),
            color: color.release(),
        })
    }

    /// Records: cull, clear (or copy `backdrop`, where
    /// [`Renderer::record_backdrop`] says so), draw, resolve, copy to the
    /// readback buffer. Returns what was done with `backdrop`.
    pub fn record(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        renderer: &Renderer,
        view: &View,
        backdrop: Option<&mut Backdrop>,
    ) -> Option<BackdropUse> {
        let d = &ctx.device;
        let extent = vk::Extent2D {
            width: self.color.width,
            height: self.color.height,
        };
        renderer.record_cull(ctx, cmd, view, extent);
        let (backdrop, used) = match backdrop {
            Some(b) => {
                let used = renderer.record_backdrop(ctx, cmd, view, b, &self.depth);
                (used.starts_frame().then_some(&*b), Some(used))
            }
            None => (None, None),
        };
        begin_rendering(
            ctx,
            cmd,
            self.msaa.as_ref().map(|m| (m.raw, m.view)),
            (self.color.raw, self.color.view),
            &self.depth,
            extent,
            backdrop,
        );
        renderer.record_draws(ctx, cmd, view, extent, backdrop.is_none());
        end_rendering_then(d, cmd, self.color.raw, COPY_SOURCE);
        let region = [vk::BufferImageCopy::default()
            .image_subresource(color_layers())
            .image_extent(whole(extent))];
        // SAFETY: as above; the barrier makes the copy visible to the host.
        unsafe {
            d.cmd_copy_image_to_buffer(
                cmd,
                self.color.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                self.readback.raw,
                &region,
            );
            crate::gpu::buffer::transfer_to_host_barrier(d, cmd);
        }
        used
    }

    /// The RGBA8 (sRGB) pixels of the last recorded frame, row by row.
    pub fn pixels(&self, ctx: &Context) -> Result<Vec<u8>, GpuError> {
        ctx.read_buffer(
            &self.readback,
            self.color.width as u64 * self.color.height as u64 * 4,
        )
    }

    pub fn destroy(self, ctx: &Context) {
        ctx.destroy_buffer(self.readback);
        ctx.destroy_image(self.depth);
        if let Some(m) = self.msaa {
            ctx.destroy_image(m);
        }
        ctx.destroy_image(self.color);
    }
}
