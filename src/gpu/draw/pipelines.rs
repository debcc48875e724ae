//! Shader modules and pipelines of the draw pass: the mesh, impostor and
//! grid graphics pipelines (dynamic rendering, dynamic cull mode) and the
//! cull pass's two compute pipelines, with their layouts and sets.

use std::ffi::CString;

use ash::vk;

use super::{
    COUNTERS, DEPTH_FORMAT, DRAW_COUNTER, DRAWN, DRAWN_ARGS, INDIRECT, INSTANCES, Push, Renderer,
    VISIBLE, batch::Vertex, cull::CullPush,
};
use crate::gpu::{
    Buffer, Context, GpuError, Guard, VkCall, fault,
    image::sample_flags,
    pipeline::{Bound, spirv},
    propagate::Windowed,
};

pub(super) fn shader(ctx: &Context, spirv: &[u8]) -> Result<vk::ShaderModule, GpuError> {
    let words = ash::util::read_spv(&mut std::io::Cursor::new(spirv)).expect("whole SPIR-V words");
    fault::check("vkCreateShaderModule")?;
    // SAFETY: SPIR-V produced and validated by naga at build time.
    unsafe {
        ctx.device
            .create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None)
    }
    .call("vkCreateShaderModule")
}

/// The graphics pipelines of `draw.wgsl`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Pass {
    Mesh,
    Skinned,
    /// Skinned levels drawn from the skin-drawn pass's positions.
    SkinnedDrawn,
    Solid,
    Grid,
}

/// Which fragment shader a mesh pipeline runs: `fs_mesh_plain` (no
/// texture but the base colour's), `fs_mesh`, or `fs_mesh_tangent` (with the
/// tangents a normal map is framed by; its vertex stage reads them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Fragment {
    Plain,
    Full,
    Tangents,
}

/// A mesh pipeline: its vertex stage (`Mesh`, `Skinned` or
/// `SkinnedDrawn`), alpha-blended or not (depth tested, not written), and
/// its fragment shader.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct MeshKey {
    pub pass: Pass,
    pub blended: bool,
    pub fragment: Fragment,
}

/// The mesh vertex's attributes (`Vertex`): position, normal, colour,
/// tint index, uv, the source index that only skinned draws read, the
/// distinct index that only skin-drawn ones read and, from binding 1, the
/// tangent that only the tangent pipelines read.
fn vertex_attributes() -> [vk::VertexInputAttributeDescription; 8] {
    [
        vk::VertexInputAttributeDescription::default()
            .location(0)
            .format(vk::Format::R32G32B32_SFLOAT)
            .offset(0),
        vk::VertexInputAttributeDescription::default()
            .location(1)
            .format(vk::Format::R32G32B32_SFLOAT)
            .offset(12),
        vk::VertexInputAttributeDescription::default()
            .location(2)
            .format(vk::Format::R32G32B32A32_SFLOAT)
            .offset(24),
        vk::VertexInputAttributeDescription::default()
            .location(3)
            .format(vk::Format::R32_UINT)
            .offset(40),
        vk::VertexInputAttributeDescription::default()
            .location(5)
            .format(vk::Format::R32G32_SFLOAT)
            .offset(48),
        // Only skinned draws read the vertex's source index.
        vk::VertexInputAttributeDescription::default()
            .location(4)
            .format(vk::Format::R32_UINT)
            .offset(44),
        vk::VertexInputAttributeDescription::default()
            .location(7)
            .format(vk::Format::R32_UINT)
            .offset(56),
        vk::VertexInputAttributeDescription::default()
            .binding(1)
            .location(6)
            .format(vk::Format::R32G32B32A32_SFLOAT)
            .offset(0),
    ]
}

/// Opaque passes write colour; the grid and blended meshes blend by alpha.
fn blend_attachment(opaque: bool) -> vk::PipelineColorBlendAttachmentState {
    if opaque {
        vk::PipelineColorBlendAttachmentState::default()
            .color_write_mask(vk::ColorComponentFlags::RGBA)
    } else {
        vk::PipelineColorBlendAttachmentState::default()
            .blend_enable(true)
            .src_color_blend_factor(vk::BlendFactor::SRC_ALPHA)
            .dst_color_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
            .color_blend_op(vk::BlendOp::ADD)
            .src_alpha_blend_factor(vk::BlendFactor::ZERO)
            .dst_alpha_blend_factor(vk::BlendFactor::ONE)
            .alpha_blend_op(vk::BlendOp::ADD)
            .color_write_mask(vk::ColorComponentFlags::RGBA)
    }
}

pub(super) fn create_pipeline(
    ctx: &Context,
    layout: vk::PipelineLayout,
    color_format: vk::Format,
    samples: u32,
    MeshKey {
        pass,
        blended,
        fragment,
    }: MeshKey,
) -> Result<vk::Pipeline, GpuError> {
    let tangents = fragment == Fragment::Tangents;
    let fs_mesh = match fragment {
        Fragment::Plain => spirv!("draw", "fs_mesh_plain"),
        Fragment::Full => spirv!("draw", "fs_mesh"),
        Fragment::Tangents => spirv!("draw", "fs_mesh_tangent"),
    };
    let ((vs_name, vs), (fs_name, fs)) = match (pass, tangents) {
        (Pass::Mesh, false) => (spirv!("draw", "vs_mesh"), fs_mesh),
        (Pass::Skinned, false) => (spirv!("draw", "vs_skinned"), fs_mesh),
        (Pass::SkinnedDrawn, _) => (spirv!("draw", "vs_skinned_drawn"), fs_mesh),
        (Pass::Mesh, true) => (spirv!("draw", "vs_mesh_tangent"), fs_mesh),
        (Pass::Skinned, true) => (spirv!("draw", "vs_skinned_tangent"), fs_mesh),
        // Under MSAA one ray per sample, where the device can shade per sample.
        (Pass::Solid, _) if samples > 1 && ctx.info.sample_shading => (
            spirv!("draw", "vs_solid"),
            spirv!("draw", "fs_solid_per_sample"),
        ),
        (Pass::Solid, _) => (spirv!("draw", "vs_solid"), spirv!("draw", "fs_solid")),
        (Pass::Grid, _) => (spirv!("draw", "vs_grid"), spirv!("draw", "fs_grid")),
    };
    let mesh = !matches!(pass, Pass::Solid | Pass::Grid);
    let opaque = pass != Pass::Grid && !blended;
    // The modules are destroyed when their guards drop: once the pipeline
    // exists (or failed), nothing needs them.
    let vs_module = Guard::new(ctx, shader(ctx, vs)?);
    let fs_module = Guard::new(ctx, shader(ctx, fs)?);
    let (vs_c, fs_c) = (
        CString::new(vs_name).unwrap(),
        CString::new(fs_name).unwrap(),
    );
    let stages = [
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::VERTEX)
            .module(*vs_module)
            .name(&vs_c),
        vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::FRAGMENT)
            .module(*fs_module)
            .name(&fs_c),
    ];
    let bindings = [
        vk::VertexInputBindingDescription::default()
            .binding(0)
            .stride(std::mem::size_of::<Vertex>() as u32)
            .input_rate(vk::VertexInputRate::VERTEX),
        vk::VertexInputBindingDescription::default()
            .binding(1)
            .stride(16)
            .input_rate(vk::VertexInputRate::VERTEX),
    ];
    // The locations the pass's vertex shader reads.
    let read: &[u32] = match pass {
        Pass::Skinned => &[0, 1, 2, 3, 4, 5],
        Pass::SkinnedDrawn => &[2, 3, 5, 7],
        _ => &[0, 1, 2, 3, 5],
    };
    let attributes: Vec<_> = (vertex_attributes().into_iter())
        .filter(|a| read.contains(&a.location) || (a.location == 6 && tangents))
        .collect();
    let vertex_input = if mesh {
        vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&bindings[..1 + usize::from(tangents)])
            .vertex_attribute_descriptions(&attributes)
    } else {
        vk::PipelineVertexInputStateCreateInfo::default()
    };
    let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
        .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
    let viewport = vk::PipelineViewportStateCreateInfo::default()
        .viewport_count(1)
        .scissor_count(1);
    // The cull mode is set per draw (dynamic state); where nothing is culled
    // the fragment shader flips back-facing normals (see draw.wgsl).
    let raster = vk::PipelineRasterizationStateCreateInfo::default()
        .polygon_mode(vk::PolygonMode::FILL)
        .cull_mode(vk::CullModeFlags::NONE)
        .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
        .line_width(1.0);
    let multisample = vk::PipelineMultisampleStateCreateInfo::default()
        .rasterization_samples(sample_flags(samples));
    // The grid is drawn first, on a cleared depth target, so testing its
    // depth would only read the buffer for nothing; blended meshes test
    // against the opaque ones but do not hide each other.
    let depth = vk::PipelineDepthStencilStateCreateInfo::default()
        .depth_test_enable(pass != Pass::Grid)
        .depth_write_enable(opaque)
        .depth_compare_op(vk::CompareOp::LESS_OR_EQUAL);
    let blend = [blend_attachment(opaque)];
    let blend_state = vk::PipelineColorBlendStateCreateInfo::default().attachments(&blend);
    let dynamic = [
        vk::DynamicState::VIEWPORT,
        vk::DynamicState::SCISSOR,
        vk::DynamicState::CULL_MODE,
    ];
    let dynamic_state = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic);
    let formats = [color_format];
    let mut rendering = vk::PipelineRenderingCreateInfo::default()
        .color_attachment_formats(&formats)
        .depth_attachment_format(DEPTH_FORMAT);
    let info = [vk::GraphicsPipelineCreateInfo::default()
        .stages(&stages)
        .vertex_input_state(&vertex_input)
        .input_assembly_state(&assembly)
        .viewport_state(&viewport)
        .rasterization_state(&raster)
        .multisample_state(&multisample)
        .depth_stencil_state(&depth)
        .color_blend_state(&blend_state)
        .dynamic_state(&dynamic_state)
        .layout(layout)
        .push_next(&mut rendering)];
    // SAFETY: every pointer in `info` lives for the call.
    let result = match fault::vk("vkCreateGraphicsPipelines") {
        Ok(()) => unsafe {
            ctx.device
                .create_graphics_pipelines(vk::PipelineCache::null(), &info, None)
        },
        Err(r) => Err((vec![], r)),
    };
    Ok(result
        .map_err(|(_, r)| r)
        .call("vkCreateGraphicsPipelines")?[0])
}

impl Renderer {
    pub(super) fn create_pipelines(
        &mut self,
        ctx: &Context,
        worlds: Windowed,
        skinned: Option<[&Buffer; 6]>,
    ) -> Result<(), GpuError> {
        let d = &ctx.device;
        // Binding 0, the visible list, is seen through a window.
        let bindings: Vec<_> = (0..8)
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(if b == 0 {
                        vk::DescriptorType::STORAGE_BUFFER_DYNAMIC
                    } else {
                        vk::DescriptorType::STORAGE_BUFFER
                    })
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::VERTEX)
            })
            .collect();
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT)
            .size(std::mem::size_of::<Push>() as u32)];
        // SAFETY: valid device and create infos; the handles are stored in
        // `self` and destroyed by `destroy`.
        unsafe {
            fault::check("vkCreateDescriptorSetLayout")?;
            self.set_layout = d
                .create_descriptor_set_layout(
                    &vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings),
                    None,
                )
                .call("vkCreateDescriptorSetLayout")?;
            let set_layouts = [self.set_layout, self.textures.set_layout];
            fault::check("vkCreatePipelineLayout")?;
            self.layout = d
                .create_pipeline_layout(
                    &vk::PipelineLayoutCreateInfo::default()
                        .set_layouts(&set_layouts)
                        .push_constant_ranges(&ranges),
                    None,
                )
                .call("vkCreatePipelineLayout")?;
        }
        // Without skinning, bindings 2-6 (and the cull pass's 6) are never
        // read: any buffer will do.
        let any = &self.buffers[VISIBLE];
        let [palette, rigid, records, bounds, deltas, weights] = skinned.unwrap_or([any; 6]);
        self.set = ctx.create_windowed_set(
            self.set_layout,
            &[
                Bound::Window(&self.buffers[VISIBLE], self.entries),
                Bound::Whole(&self.buffers[COUNTERS]),
                Bound::Whole(palette),
                Bound::Whole(rigid),
                Bound::Whole(records),
                Bound::Whole(deltas),
                Bound::Whole(weights),
                Bound::Whole(&self.buffers[DRAWN]),
            ],
        )?;
        let pipeline =
            |kind| create_pipeline(ctx, self.layout, self.color_format, self.samples, kind);
        // The mesh pipelines the draws use, each once.
        for key in self.draws.iter().flat_map(|d| d.mesh_keys()).flatten() {
            if self.mesh_pipelines.iter().any(|&(k, _)| k == key) {
                continue;
            }
            let p = pipeline(key)?;
            self.mesh_pipelines.push((key, p));
            ctx.set_name(p, &format!("draw {key:?}"));
        }
        let drawn = self.skin_drawn_levels() > 0;
        let other = |pass| MeshKey {
            pass,
            blended: false,
            fragment: Fragment::Full,
        };
        self.solid_pipeline = pipeline(other(Pass::Solid))?;
        self.grid_pipeline = pipeline(other(Pass::Grid))?;
        ctx.set_name(self.solid_pipeline, "draw impostors");
        ctx.set_name(self.grid_pipeline, "draw grid");
        self.cull_layout = ctx.create_windowed_layout(
            "cull",
            8,
            &[0, 1, 2],
            std::mem::size_of::<CullPush>() as u32,
        )?;
        self.cull_pipeline =
            ctx.create_compute_pipeline(&self.cull_layout, spirv!("cull", "cull"))?;
        self.finish_pipeline =
            ctx.create_compute_pipeline(&self.cull_layout, spirv!("cull", "finish"))?;
        let b = &self.buffers;
        self.cull_set = ctx.create_windowed_set(
            self.cull_layout.set_layout,
            &[
                Bound::Window(worlds.buffer, worlds.window),
                Bound::Window(&b[INSTANCES], self.placement_window()),
                Bound::Window(&b[VISIBLE], self.entries),
                Bound::Whole(&b[COUNTERS]),
                Bound::Whole(&b[DRAW_COUNTER]),
                Bound::Whole(&b[INDIRECT]),
                Bound::Whole(bounds),
                Bound::Whole(&b[DRAWN_ARGS]),
            ],
        )?;
        // Only a skinner's draws take the skin-drawn pass.
        if let (true, Some([palette, rigid, records, _, deltas, weights])) = (drawn, skinned) {
            self.create_drawn(ctx, [palette, rigid, records, deltas, weights])?;
        }
        Ok(())
    }
}
