//! Materials of the draw pass (descriptor set 1 of the mesh pipelines, one
//! set per distinct material of the draws): five textures, each with its
//! sampler — base colour, metallic-roughness, normal, occlusion, emissive;
//! colour ones as sRGB images, data ones as UNORM; mipmaps made at upload,
//! each level a triangle-filtered half of the one above — and the
//! material's factors in a uniform buffer. A slot without a texture reads a
//! 1×1 white one (1.0 in either encoding).

use std::collections::HashMap;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::{
    gpu::{
        Buffer, BufferDesc, Context, GpuError, VkCall, fault,
        image::{Image, ImageDesc},
    },
    mesh::{AlphaMode, Material, Model, Sampler, TexWrap, Texture},
};

/// Bytes between materials in the uniform buffer: at least
/// `minUniformBufferOffsetAlignment`, which is at most 256.
const STRIDE: u64 = 256;

/// One draw material: the base-colour texture, the rest, and what its
/// uniform buffer holds at first.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct DrawMaterial {
    pub(super) texture: Option<u32>,
    pub(super) material: Material,
    pub(super) gpu: GpuMaterial,
}

impl Default for DrawMaterial {
    fn default() -> DrawMaterial {
        let material = Material::default();
        DrawMaterial {
            texture: None,
            gpu: GpuMaterial::of(&material, [1.0; 4]),
            material,
        }
    }
}

impl GpuMaterial {
    /// The uniform buffer's record of draw material `m` in `state` (its
    /// glTF material's animation at one time).
    pub(super) fn animated(m: &Material, state: &crate::mesh::MaterialState) -> GpuMaterial {
        let mut g = GpuMaterial::of(m, state.base_color);
        g.emissive = [
            state.emissive[0],
            state.emissive[1],
            state.emissive[2],
            state.cutoff,
        ];
        let [r0, r1] = state.uv;
        g.uv = [[r0[0], r0[1], r0[2], 0.0], [r1[0], r1[1], r1[2], 0.0]];
        g
    }
}

impl std::fmt::Debug for GpuMaterial {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuMaterial")
            .field("base", &self.base)
            .field("emissive", &self.emissive)
            .finish_non_exhaustive()
    }
}

impl PartialEq for GpuMaterial {
    fn eq(&self, other: &GpuMaterial) -> bool {
        bytemuck::bytes_of(self) == bytemuck::bytes_of(other)
    }
}

/// `draw.wgsl`'s `Material`, std140.
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct GpuMaterial {
    /// A factor of the base colour (the animated base colour where the
    /// glTF material's is animated, whose draws then push white; else 1).
    base: [f32; 4],
    /// Rows of the 2×3 map from the coordinates as loaded to the animated
    /// texture transform's (the identity where none is).
    uv: [[f32; 4]; 2],
    /// Emitted radiance (rgb) and the alpha cutoff.
    emissive: [f32; 4],
    /// Metalness, roughness, normal scale, occlusion strength.
    factors: [f32; 4],
    /// Model (0 flat, 1 PBR, 2 unlit), alpha mode (0 opaque, 1 mask, 2
    /// blend), 1 where it has a normal map, 0.
    flags: [u32; 4],
}

impl GpuMaterial {
    /// `m` at its static values, `base` factoring its base colour.
    pub(super) fn of(m: &Material, base: [f32; 4]) -> GpuMaterial {
        let (mode, cutoff) = match m.alpha {
            AlphaMode::Opaque => (0, 0.0),
            AlphaMode::Mask(c) => (1, c),
            AlphaMode::Blend => (2, 0.0),
        };
        GpuMaterial {
            base,
            uv: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]],
            emissive: [m.emissive[0], m.emissive[1], m.emissive[2], cutoff],
            factors: [
                m.metallic,
                m.roughness,
                m.normal.map_or(1.0, |n| n.1),
                m.occlusion.map_or(1.0, |o| o.1),
            ],
            flags: [
                match m.model {
                    Model::Flat => 0,
                    Model::Pbr => 1,
                    Model::Unlit => 2,
                },
                mode,
                m.normal.is_some() as u32,
                0,
            ],
        }
    }
}

/// Textures per slot of a material: base colour, metallic-roughness,
/// normal, occlusion, emissive; and whether each is colour (sRGB).
fn slots(m: &DrawMaterial) -> [(Option<u32>, bool); 5] {
    let d = &m.material;
    [
        (m.texture, true),
        (d.metallic_roughness, false),
        (d.normal.map(|n| n.0), false),
        (d.occlusion.map(|o| o.0), false),
        (d.emissive_texture, true),
    ]
}

pub(super) struct Textures {
    pub(super) set_layout: vk::DescriptorSetLayout,
    pool: vk::DescriptorPool,
    /// One set per draw material.
    sets: Vec<vk::DescriptorSet>,
    /// The white image first, then each (texture, encoding) in use, with
    /// a sampler each.
    images: Vec<Image>,
    samplers: Vec<vk::Sampler>,
    uniforms: Option<Buffer>,
}

impl Textures {
    /// A layout and no textures yet: every handle null, so `destroy` after
    /// a failure at any step frees what exists.
    pub(super) fn null() -> Textures {
        Textures {
            set_layout: vk::DescriptorSetLayout::null(),
            pool: vk::DescriptorPool::null(),
            sets: Vec::new(),
            images: Vec::new(),
            samplers: Vec::new(),
            uniforms: None,
        }
    }

    /// Uploads the textures `materials` read (and the white one) and makes
    /// a set per material, into `self`, which must be [`null`](Self::null).
    pub(super) fn create(
        &mut self,
        ctx: &Context,
        textures: &[Texture],
        materials: &[DrawMaterial],
    ) -> Result<(), GpuError> {
        let d = &ctx.device;
        let fragment = vk::ShaderStageFlags::FRAGMENT;
        let mut bindings: Vec<vk::DescriptorSetLayoutBinding> = (0..10)
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(if b % 2 == 0 {
                        vk::DescriptorType::SAMPLED_IMAGE
                    } else {
                        vk::DescriptorType::SAMPLER
                    })
                    .descriptor_count(1)
                    .stage_flags(fragment)
            })
            .collect();
        bindings.push(
            vk::DescriptorSetLayoutBinding::default()
                .binding(10)
                .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                .descriptor_count(1)
                .stage_flags(fragment),
        );
        let count = materials.len().max(1) as u32;
        let sizes = [
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::SAMPLED_IMAGE)
                .descriptor_count(5 * count),
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::SAMPLER)
                .descriptor_count(5 * count),
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::UNIFORM_BUFFER)
                .descriptor_count(count),
        ];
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
            fault::check("vkCreateDescriptorPool")?;
            self.pool = d
                .create_descriptor_pool(
                    &vk::DescriptorPoolCreateInfo::default()
                        .max_sets(count)
                        .pool_sizes(&sizes),
                    None,
                )
                .call("vkCreateDescriptorPool")?;
            let layouts = vec![self.set_layout; count as usize];
            fault::check("vkAllocateDescriptorSets")?;
            self.sets = d
                .allocate_descriptor_sets(
                    &vk::DescriptorSetAllocateInfo::default()
                        .descriptor_pool(self.pool)
                        .set_layouts(&layouts),
                )
                .call("vkAllocateDescriptorSets")?;
        }
        let white = Texture {
            name: Some("white".into()),
            width: 1,
            height: 1,
            rgba: vec![255; 4],
            sampler: Sampler::default(),
        };
        // Images by (scene texture, sRGB); the white one for `None`.
        let mut image_of: HashMap<(Option<u32>, bool), usize> = HashMap::new();
        let wanted = std::iter::once((None, true)).chain(
            materials
                .iter()
                .flat_map(slots)
                .filter(|(t, _)| t.is_some_and(|t| (t as usize) < textures.len())),
        );
        for (t, srgb) in wanted {
            if image_of.contains_key(&(t, srgb)) {
                continue;
            }
            let tex = t.map_or(&white, |t| &textures[t as usize]);
            self.upload_texture(ctx, tex, srgb)?;
            image_of.insert((t, srgb), self.images.len() - 1);
        }
        let list: Vec<GpuMaterial> = materials.iter().map(|m| m.gpu).collect();
        let mut bytes = vec![0u8; (STRIDE as usize) * list.len().max(1)];
        for (i, m) in list.iter().enumerate() {
            let at = i * STRIDE as usize;
            bytes[at..at + std::mem::size_of::<GpuMaterial>()]
                .copy_from_slice(bytemuck::bytes_of(m));
        }
        let uniforms = ctx
            .create_buffers(&[(
                BufferDesc {
                    name: "materials",
                    size: bytes.len() as u64,
                    usage: vk::BufferUsageFlags::UNIFORM_BUFFER
                        | vk::BufferUsageFlags::TRANSFER_DST,
                    location: MemoryLocation::GpuOnly,
                },
                Some(&bytes),
            )])?
            .pop()
            .expect("one buffer made");
        let raw = uniforms.raw;
        self.uniforms = Some(uniforms);
        let default = [DrawMaterial::default()];
        let all = if materials.is_empty() {
            &default[..]
        } else {
            materials
        };
        for (i, m) in all.iter().enumerate() {
            let images: Vec<usize> = slots(m)
                .iter()
                .map(|&(t, srgb)| {
                    let t = t.filter(|&t| (t as usize) < textures.len());
                    image_of.get(&(t, srgb)).copied().unwrap_or(0)
                })
                .collect();
            self.write_set(ctx, i, &images, (raw, i as u64 * STRIDE));
        }
        Ok(())
    }

    /// Points set `i` at its five images (indices into `self.images`, each
    /// with its sampler) and its material's range of the uniform buffer.
    fn write_set(
        &self,
        ctx: &Context,
        i: usize,
        images: &[usize],
        (raw, offset): (vk::Buffer, u64),
    ) {
        let infos: Vec<[vk::DescriptorImageInfo; 2]> = images
            .iter()
            .map(|&k| {
                [
                    vk::DescriptorImageInfo::default()
                        .image_view(self.images[k].view)
                        .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL),
                    vk::DescriptorImageInfo::default().sampler(self.samplers[k]),
                ]
            })
            .collect();
        let buffer = [vk::DescriptorBufferInfo::default()
            .buffer(raw)
            .offset(offset)
            .range(std::mem::size_of::<GpuMaterial>() as u64)];
        let mut writes: Vec<vk::WriteDescriptorSet> = Vec::with_capacity(11);
        for (slot, info) in infos.iter().enumerate() {
            for (k, ty) in [
                vk::DescriptorType::SAMPLED_IMAGE,
                vk::DescriptorType::SAMPLER,
            ]
            .into_iter()
            .enumerate()
            {
                writes.push(
                    vk::WriteDescriptorSet::default()
                        .dst_set(self.sets[i])
                        .dst_binding(2 * slot as u32 + k as u32)
                        .descriptor_type(ty)
                        .image_info(&info[k..k + 1]),
                );
            }
        }
        writes.push(
            vk::WriteDescriptorSet::default()
                .dst_set(self.sets[i])
                .dst_binding(10)
                .descriptor_type(vk::DescriptorType::UNIFORM_BUFFER)
                .buffer_info(&buffer),
        );
        // SAFETY: the set, views, samplers and buffer are alive.
        unsafe { ctx.device.update_descriptor_sets(&writes, &[]) };
    }

    /// Uploads one texture as an sRGB or UNORM image with its mipmaps, and
    /// makes its sampler.
    fn upload_texture(&mut self, ctx: &Context, t: &Texture, srgb: bool) -> Result<(), GpuError> {
        let name = format!("texture {}", t.name.as_deref().unwrap_or("(unnamed)"));
        let levels = mip_chain(t);
        let image = ctx.create_image(&ImageDesc {
            name: &name,
            width: t.width,
            height: t.height,
            format: if srgb {
                vk::Format::R8G8B8A8_SRGB
            } else {
                vk::Format::R8G8B8A8_UNORM
            },
            usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
            samples: 1,
            mip_levels: levels.len() as u32,
        })?;
        self.images.push(image);
        upload(ctx, self.images.last().expect("just pushed"), &levels)?;
        let sampler = sampler_info(&t.sampler, levels.len() as u32);
        fault::check("vkCreateSampler")?;
        // SAFETY: valid device and create info; stored and destroyed in `self`.
        self.samplers
            .push(unsafe { ctx.device.create_sampler(&sampler, None) }.call("vkCreateSampler")?);
        Ok(())
    }

    /// Records, outside a rendering pass, the uniform records of `updates`
    /// (draw material, record) between barriers: after the draws before
    /// have read them, before the fragment shaders after read them.
    pub(super) fn record_updates(
        &self,
        ctx: &Context,
        cmd: vk::CommandBuffer,
        updates: &[(u32, GpuMaterial)],
    ) {
        let Some(buffer) = self.uniforms.as_ref().filter(|_| !updates.is_empty()) else {
            return;
        };
        let d = &ctx.device;
        crate::gpu::pipeline::memory_barrier(
            d,
            cmd,
            (
                vk::PipelineStageFlags::FRAGMENT_SHADER,
                vk::AccessFlags::empty(),
            ),
            (vk::PipelineStageFlags::TRANSFER, vk::AccessFlags::empty()),
        );
        for (i, g) in updates {
            // SAFETY: a recording command buffer outside a pass; the
            // buffer is alive, TRANSFER_DST, and the range inside it.
            unsafe {
                d.cmd_update_buffer(cmd, buffer.raw, *i as u64 * STRIDE, bytemuck::bytes_of(g));
            }
        }
        crate::gpu::pipeline::memory_barrier(
            d,
            cmd,
            (
                vk::PipelineStageFlags::TRANSFER,
                vk::AccessFlags::TRANSFER_WRITE,
            ),
            (
                vk::PipelineStageFlags::FRAGMENT_SHADER,
                vk::AccessFlags::UNIFORM_READ,
            ),
        );
    }

    /// The set of draw material `material`.
    pub(super) fn set(&self, material: u32) -> vk::DescriptorSet {
        self.sets[(material as usize).min(self.sets.len() - 1)]
    }

    pub(super) fn destroy(self, ctx: &Context) {
        // SAFETY: no pending submission uses these objects (null handles
        // are ignored; the pool frees its sets).
        unsafe {
            for s in self.samplers {
                ctx.device.destroy_sampler(s, None);
            }
            ctx.device.destroy_descriptor_pool(self.pool, None);
            ctx.device
                .destroy_descriptor_set_layout(self.set_layout, None);
        }
        for i in self.images {
            ctx.destroy_image(i);
        }
        if let Some(b) = self.uniforms {
            ctx.destroy_buffer(b);
        }
    }
}

/// The texture's levels, full size first, each `(width, height, RGBA8)`;
/// one level when the sampler does not minify through mipmaps.
fn mip_chain(t: &Texture) -> Vec<(u32, u32, Vec<u8>)> {
    let mut levels = vec![(t.width, t.height, t.rgba.clone())];
    if !t.sampler.mipmaps {
        return levels;
    }
    let Some(mut img) = image::RgbaImage::from_raw(t.width, t.height, t.rgba.clone()) else {
        return levels;
    };
    while img.width() > 1 || img.height() > 1 {
        let (w, h) = ((img.width() / 2).max(1), (img.height() / 2).max(1));
        img = image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle);
        levels.push((w, h, img.as_raw().clone()));
    }
    levels
}

/// Copies every level through a staging buffer and leaves the image ready
/// for sampling.
fn upload(ctx: &Context, image: &Image, levels: &[(u32, u32, Vec<u8>)]) -> Result<(), GpuError> {
    let bytes: Vec<u8> = levels.iter().flat_map(|l| l.2.iter().copied()).collect();
    let mut staging = ctx.create_buffers(&[(
        BufferDesc {
            name: "texture staging",
            size: bytes.len() as u64,
            usage: vk::BufferUsageFlags::TRANSFER_SRC,
            location: MemoryLocation::CpuToGpu,
        },
        Some(&bytes),
    )])?;
    let staging = staging.pop().expect("one buffer made");
    let range = vk::ImageSubresourceRange::default()
        .aspect_mask(vk::ImageAspectFlags::COLOR)
        .level_count(levels.len() as u32)
        .layer_count(1);
    let barrier = |old, new, src, dst| {
        vk::ImageMemoryBarrier::default()
            .old_layout(old)
            .new_layout(new)
            .src_access_mask(src)
            .dst_access_mask(dst)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image.raw)
            .subresource_range(range)
    };
    let mut offset = 0u64;
    let regions: Vec<vk::BufferImageCopy> = levels
        .iter()
        .enumerate()
        .map(|(level, (w, h, data))| {
            let r = vk::BufferImageCopy::default()
                .buffer_offset(offset)
                .image_subresource(
                    vk::ImageSubresourceLayers::default()
                        .aspect_mask(vk::ImageAspectFlags::COLOR)
                        .mip_level(level as u32)
                        .layer_count(1),
                )
                .image_extent(vk::Extent3D {
                    width: *w,
                    height: *h,
                    depth: 1,
                });
            offset += data.len() as u64;
            r
        })
        .collect();
    let result = ctx.submit_and_wait("texture upload", |cmd| {
        // SAFETY: a recording command buffer, a live image and buffer.
        unsafe {
            ctx.device.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TOP_OF_PIPE,
                vk::PipelineStageFlags::TRANSFER,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[barrier(
                    vk::ImageLayout::UNDEFINED,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    vk::AccessFlags::empty(),
                    vk::AccessFlags::TRANSFER_WRITE,
                )],
            );
            ctx.device.cmd_copy_buffer_to_image(
                cmd,
                staging.raw,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &regions,
            );
            ctx.device.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::FRAGMENT_SHADER,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[barrier(
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                    vk::AccessFlags::TRANSFER_WRITE,
                    vk::AccessFlags::SHADER_READ,
                )],
            );
        }
    });
    ctx.destroy_buffer(staging);
    result
}

fn sampler_info(s: &Sampler, levels: u32) -> vk::SamplerCreateInfo<'static> {
    let filter = |linear| {
        if linear {
            vk::Filter::LINEAR
        } else {
            vk::Filter::NEAREST
        }
    };
    let wrap = |w| match w {
        TexWrap::Repeat => vk::SamplerAddressMode::REPEAT,
        TexWrap::MirroredRepeat => vk::SamplerAddressMode::MIRRORED_REPEAT,
        TexWrap::ClampToEdge => vk::SamplerAddressMode::CLAMP_TO_EDGE,
    };
    vk::SamplerCreateInfo::default()
        .mag_filter(filter(s.mag_linear))
        .min_filter(filter(s.min_linear))
        .mipmap_mode(if s.mip_linear {
            vk::SamplerMipmapMode::LINEAR
        } else {
            vk::SamplerMipmapMode::NEAREST
        })
        .address_mode_u(wrap(s.wrap[0]))
        .address_mode_v(wrap(s.wrap[1]))
        .address_mode_w(vk::SamplerAddressMode::REPEAT)
        .min_lod(0.0)
        .max_lod(if s.mipmaps { levels as f32 } else { 0.25 })
}
