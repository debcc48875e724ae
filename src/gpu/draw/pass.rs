//! Recording a draw pass: beginning it on a colour target (cleared, or
//! loaded from the backdrop), the grid, the meshes and impostors, and
//! ending it with the colour image moved to its next use.

use ash::vk;

use super::{Backdrop, BackdropUse, CLEAR, INDIRECT, Pass, Push, Renderer, View};
use crate::gpu::{
    Context,
    image::{Image, aspect_of, color_layers, transition, whole},
};

impl Renderer {
    /// Records the draws inside an active dynamic-rendering pass, after
    /// [`record_cull`](Self::record_cull) for the same view: the ground grid
    /// first when `grid` (not when the pass starts from a [`Backdrop`]),
    /// then the opaque meshes and impostors over it, then the blended
    /// meshes, farthest first.
    pub fn record_draws(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        view: &View,
        extent: vk::Extent2D,
        grid: bool,
    ) {
        let d = &ctx.device;
        let mut push = Push::for_view(view);
        push.eye[3] = view.shading.code();
        // SAFETY: handles owned by `self`, a recording command buffer inside
        // a rendering pass with formats matching the pipelines.
        unsafe {
            set_viewport(d, cmd, extent);
            if grid {
                self.record_grid(ctx, cmd, view);
            }
            if !self.draws.is_empty() {
                d.cmd_bind_index_buffer(cmd, self.indices.raw, 0, vk::IndexType::UINT32);
                d.cmd_bind_vertex_buffers(cmd, 0, &[self.vertices.raw], &[0]);
                if let Some(at) = self.tangents_at {
                    d.cmd_bind_vertex_buffers(cmd, 1, &[self.vertices.raw], &[at]);
                }
            }
        }
        // The pipeline bound and the visible-list window set 0 was bound at.
        let mut state = (None, None);
        // All opaque triangle draws, then all impostor draws: one pipeline
        // bind each.
        for pipeline in [Pass::Mesh, Pass::Skinned, Pass::Solid] {
            for (i, draw) in self.draws.iter().enumerate() {
                if draw.pipeline == pipeline && !draw.blended {
                    self.record_draw(ctx, cmd, (&mut push, view.skin_drawn), &mut state, i);
                }
            }
        }
        let mut blended: Vec<(f32, usize)> = (self.draws.iter().enumerate())
            .filter(|(_, d)| d.blended)
            .map(|(i, d)| {
                // Clip z + w grows with view depth under either projection.
                let clip = view.view_proj * glam::Vec3::from(d.centre).extend(1.0);
                (clip.z + clip.w, i)
            })
            .collect();
        blended.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        for (_, i) in blended {
            self.record_draw(ctx, cmd, (&mut push, view.skin_drawn), &mut state, i);
        }
    }

    /// Records draw `i` (binding its pipeline and sets where they change),
    /// from the skin-drawn pass's positions where it has them and
    /// `skin_drawn` (the view's) says so.
    fn record_draw(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        (push, skin_drawn): (&mut Push, bool),
        (bound, window): &mut (Option<vk::Pipeline>, Option<u32>),
        i: usize,
    ) {
        let d = &ctx.device;
        let draw = &self.draws[i];
        let once = draw.once.filter(|_| skin_drawn);
        let [key, drawn_key] = draw.mesh_keys();
        let handle = match drawn_key.filter(|_| once.is_some()).or(key) {
            Some(k) => self.mesh_pipeline(k),
            None => self.solid_pipeline,
        };
        // SAFETY: as for `record_draws`.
        unsafe {
            if *bound != Some(handle) {
                d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, handle);
                *bound = Some(handle);
            }
            // Set 0 is rebound where a draw's visible-list window changes.
            if *window != Some(draw.window) {
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::GRAPHICS,
                    self.layout,
                    0,
                    &[self.set.set],
                    &[self.entries.offset(draw.window)],
                );
                *window = Some(draw.window);
            }
            if draw.pipeline != Pass::Solid {
                d.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::GRAPHICS,
                    self.layout,
                    1,
                    &[self.textures.set(draw.material)],
                    &[],
                );
            }
            push.color = draw.color;
            // Entries relative to the window (`end` 0: not an impostor).
            let (first, end) = match draw.end {
                0 => (draw.first - draw.window, 0),
                end => (0, end - draw.window),
            };
            push.batch = [first, draw.copies, draw.counter, end];
            push.solid = match once {
                Some(o) => [f32::from_bits(o.out), f32::from_bits(o.distinct), 0.0, 0.0],
                None => draw.solid,
            };
            d.cmd_set_cull_mode(cmd, draw.cull);
            d.cmd_push_constants(
                cmd,
                self.layout,
                vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
                0,
                bytemuck::bytes_of(push),
            );
            d.cmd_draw_indexed_indirect(cmd, self.buffers[INDIRECT].raw, i as u64 * 20, 1, 20);
        }
    }

    /// Records the alpha-blended ground grid inside an active pass whose
    /// viewport is set.
    fn record_grid(&self, ctx: &Context, cmd: vk::CommandBuffer, view: &View) {
        let d = &ctx.device;
        let push = Push {
            color: [view.grid_cell, view.ground_y, view.grid_radius, 0.0],
            ..Push::for_view(view)
        };
        // SAFETY: the pipeline and layout are owned by `self`; a recording
        // command buffer inside a pass with the pipelines' formats.
        unsafe {
            d.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::GRAPHICS, self.grid_pipeline);
            d.cmd_set_cull_mode(cmd, vk::CullModeFlags::NONE);
            d.cmd_push_constants(
                cmd,
                self.layout,
                vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
                0,
                bytemuck::bytes_of(&push),
            );
            d.cmd_draw(cmd, 6, 1, 0, 0);
        }
    }

    /// Decides, outside a pass, whether this frame starts from `backdrop`,
    /// and brings it up to date for `view` if so. While the view moves
    /// (another view than the last frame's) the frame draws its grid itself:
    /// a backdrop rendered now would be stale by the next frame, and drawing
    /// it then copying it costs more than the grid alone. Once the view
    /// holds still for a second frame the backdrop is rendered for it (clear
    /// colour and grid, using `depth`, the frame's depth target, cleared
    /// again by the frame's own pass) and copied in from then on.
    pub fn record_backdrop(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        view: &View,
        backdrop: &mut Backdrop,
        depth: &Image,
    ) -> BackdropUse {
        let key = view.backdrop_key();
        let moved = backdrop.last_view.replace(key) != Some(key);
        if backdrop.drawn_for == Some(key) {
            return BackdropUse::Copied;
        }
        if moved {
            return BackdropUse::Bypassed;
        }
        let image = &backdrop.image;
        let extent = vk::Extent2D {
            width: image.width,
            height: image.height,
        };
        begin_rendering(ctx, cmd, None, (image.raw, image.view), depth, extent, None);
        // SAFETY: inside the pass begun above.
        unsafe { set_viewport(&ctx.device, cmd, extent) };
        self.record_grid(ctx, cmd, view);
        end_rendering_then(&ctx.device, cmd, image.raw, COPY_SOURCE);
        backdrop.drawn_for = Some(key);
        BackdropUse::Redrawn
    }
}

/// Ends the active pass, then moves `image`, written in it as a colour
/// attachment, to its next use: `(layout, access, stage)`.
pub fn end_rendering_then(
    d: &ash::Device,
    cmd: vk::CommandBuffer,
    image: vk::Image,
    next: (vk::ImageLayout, vk::AccessFlags, vk::PipelineStageFlags),
) {
    // SAFETY: a recording command buffer inside a pass begun by the caller.
    unsafe { d.cmd_end_rendering(cmd) };
    transition(
        d,
        cmd,
        image,
        vk::ImageAspectFlags::COLOR,
        (
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
            vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
        ),
        next,
    );
}

/// After the scene's pass has ended with `color` (a single-sample image)
/// written as a colour attachment: begins a second pass over it that keeps
/// what is there (the window's overlay UI, drawn on top). End it with
/// [`end_rendering_then`].
pub fn begin_overlay(
    d: &ash::Device,
    cmd: vk::CommandBuffer,
    color: (vk::Image, vk::ImageView),
    extent: vk::Extent2D,
) {
    let attachment_use = (
        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
        vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
    );
    let read_write = (
        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        vk::AccessFlags::COLOR_ATTACHMENT_READ | vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
        vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
    );
    transition(
        d,
        cmd,
        color.0,
        vk::ImageAspectFlags::COLOR,
        attachment_use,
        read_write,
    );
    let colors = [vk::RenderingAttachmentInfo::default()
        .image_view(color.1)
        .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
        .load_op(vk::AttachmentLoadOp::LOAD)
        .store_op(vk::AttachmentStoreOp::STORE)];
    let info = vk::RenderingInfo::default()
        .render_area(vk::Rect2D::default().extent(extent))
        .layer_count(1)
        .color_attachments(&colors);
    // SAFETY: a recording command buffer outside a pass; the image is in
    // the layout stated.
    unsafe { d.cmd_begin_rendering(cmd, &info) };
}

/// The use [`end_rendering_then`] gives an image that is copied next.
pub(super) const COPY_SOURCE: (vk::ImageLayout, vk::AccessFlags, vk::PipelineStageFlags) = (
    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
    vk::AccessFlags::TRANSFER_READ,
    vk::PipelineStageFlags::TRANSFER,
);

/// Sets the dynamic viewport and scissor to the whole of `extent`.
///
/// # Safety
/// `cmd` must be recording.
pub(super) unsafe fn set_viewport(d: &ash::Device, cmd: vk::CommandBuffer, extent: vk::Extent2D) {
    // SAFETY: the caller's contract.
    unsafe {
        d.cmd_set_viewport(
            cmd,
            0,
            &[vk::Viewport::default()
                .width(extent.width as f32)
                .height(extent.height as f32)
                .max_depth(1.0)],
        );
        d.cmd_set_scissor(cmd, 0, &[vk::Rect2D::default().extent(extent)]);
    }
}

/// Transitions the targets and begins a dynamic-rendering pass that clears
/// depth, and clears colour or, with `backdrop` (an image of the colour
/// target's size, format and samples in `TRANSFER_SRC_OPTIMAL`), starts from
/// a copy of it; with `msaa`, renders there and resolves into `color`.
pub fn begin_rendering(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    msaa: Option<(vk::Image, vk::ImageView)>,
    color: (vk::Image, vk::ImageView),
    depth: &Image,
    extent: vk::Extent2D,
    backdrop: Option<&Backdrop>,
) {
    let d = &ctx.device;
    // The targets may be reused from the previous frame, possibly still in
    // flight (the window's depth and MSAA images): each transition waits
    // for earlier writes at the attachment's own stage, which also chains
    // with the swapchain's acquire semaphore waited at that stage.
    // Earlier uses: attachment writes, and copies from a backdrop
    // re-rendered in place.
    let earlier = (
        vk::ImageLayout::UNDEFINED,
        vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
        vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT | vk::PipelineStageFlags::TRANSFER,
    );
    let attachment_use = (
        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        vk::AccessFlags::COLOR_ATTACHMENT_READ | vk::AccessFlags::COLOR_ATTACHMENT_WRITE,
        vk::PipelineStageFlags::COLOR_ATTACHMENT_OUTPUT,
    );
    let color_aspect = vk::ImageAspectFlags::COLOR;
    // The image the pass draws into: the MSAA image, or `color` itself.
    let target = msaa.map_or(color.0, |(m, _)| m);
    if msaa.is_some() {
        transition(d, cmd, color.0, color_aspect, earlier, attachment_use);
    }
    match backdrop {
        None => transition(d, cmd, target, color_aspect, earlier, attachment_use),
        Some(b) => {
            let copying = (
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                vk::AccessFlags::TRANSFER_WRITE,
                vk::PipelineStageFlags::TRANSFER,
            );
            transition(d, cmd, target, color_aspect, earlier, copying);
            let region = vk::ImageCopy::default()
                .src_subresource(color_layers())
                .dst_subresource(color_layers())
                .extent(whole(extent));
            // SAFETY: both images alive, in the layouts named, of one size,
            // format and sample count (the caller's contract).
            unsafe {
                d.cmd_copy_image(
                    cmd,
                    b.image.raw,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    target,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &[region],
                )
            };
            transition(d, cmd, target, color_aspect, copying, attachment_use);
        }
    }
    transition(
        d,
        cmd,
        depth.raw,
        aspect_of(depth.format),
        (
            vk::ImageLayout::UNDEFINED,
            vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE,
            vk::PipelineStageFlags::EARLY_FRAGMENT_TESTS
                | vk::PipelineStageFlags::LATE_FRAGMENT_TESTS,
        ),
        (
            vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL,
            vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE
                | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_READ,
            vk::PipelineStageFlags::EARLY_FRAGMENT_TESTS
                | vk::PipelineStageFlags::LATE_FRAGMENT_TESTS,
        ),
    );
    let clear = vk::ClearValue {
        color: vk::ClearColorValue { float32: CLEAR },
    };
    let mut attachment = vk::RenderingAttachmentInfo::default()
        .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
        .load_op(if backdrop.is_some() {
            vk::AttachmentLoadOp::LOAD
        } else {
            vk::AttachmentLoadOp::CLEAR
        })
        .clear_value(clear);
    attachment = match msaa {
        Some((_, view)) => attachment
            .image_view(view)
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .resolve_mode(vk::ResolveModeFlags::AVERAGE)
            .resolve_image_view(color.1)
            .resolve_image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL),
        None => attachment
            .image_view(color.1)
            .store_op(vk::AttachmentStoreOp::STORE),
    };
    let colors = [attachment];
    let depth_attachment = vk::RenderingAttachmentInfo::default()
        .image_view(depth.view)
        .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
        .load_op(vk::AttachmentLoadOp::CLEAR)
        .store_op(vk::AttachmentStoreOp::DONT_CARE)
        .clear_value(vk::ClearValue {
            depth_stencil: vk::ClearDepthStencilValue {
                depth: 1.0,
                stencil: 0,
            },
        });
    let info = vk::RenderingInfo::default()
        .render_area(vk::Rect2D::default().extent(extent))
        .layer_count(1)
        .color_attachments(&colors)
        .depth_attachment(&depth_attachment);
    // SAFETY: attachments are in the layouts stated, formats match the pipelines.
    unsafe { d.cmd_begin_rendering(cmd, &info) };
}
