//! Base-colour textures of the draw pass: each scene texture as an sRGB
//! image with its mipmaps (made at upload, each level a triangle-filtered
//! half of the one above, in the sRGB bytes), a sampler from its glTF
//! sampler, and a descriptor set (set 1: texture, sampler) bound per draw.
//! Set 0 of the list is a 1×1 white texture for untextured primitives.

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::{
    gpu::{
        BufferDesc, Context, GpuError, VkCall, fault,
        image::{Image, ImageDesc},
    },
    mesh::{Sampler, TexWrap, Texture},
};

const FORMAT: vk::Format = vk::Format::R8G8B8A8_SRGB;

pub(super) struct Textures {
    pub(super) set_layout: vk::DescriptorSetLayout,
    pool: vk::DescriptorPool,
    /// The white texture's set, then one per scene texture.
    sets: Vec<vk::DescriptorSet>,
    images: Vec<Image>,
    samplers: Vec<vk::Sampler>,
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
        }
    }

    /// Uploads `textures` (and the white one) into `self`, which must be
    /// [`null`](Self::null).
    pub(super) fn create(&mut self, ctx: &Context, textures: &[Texture]) -> Result<(), GpuError> {
        let d = &ctx.device;
        let bindings = [
            vk::DescriptorSetLayoutBinding::default()
                .binding(0)
                .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT),
            vk::DescriptorSetLayoutBinding::default()
                .binding(1)
                .descriptor_type(vk::DescriptorType::SAMPLER)
                .descriptor_count(1)
                .stage_flags(vk::ShaderStageFlags::FRAGMENT),
        ];
        let count = textures.len() as u32 + 1;
        let sizes = [
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::SAMPLED_IMAGE)
                .descriptor_count(count),
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::SAMPLER)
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
        for (i, t) in std::iter::once(&white).chain(textures).enumerate() {
            let name = format!("texture {}", t.name.as_deref().unwrap_or("(unnamed)"));
            let levels = mip_chain(t);
            let image = ctx.create_image(&ImageDesc {
                name: &name,
                width: t.width,
                height: t.height,
                format: FORMAT,
                usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
                samples: 1,
                mip_levels: levels.len() as u32,
            })?;
            self.images.push(image);
            upload(ctx, &self.images[i], &levels)?;
            let sampler = sampler_info(&t.sampler, levels.len() as u32);
            fault::check("vkCreateSampler")?;
            // SAFETY: valid device and create info; stored and destroyed in `self`.
            self.samplers
                .push(unsafe { d.create_sampler(&sampler, None) }.call("vkCreateSampler")?);
            let image_info = [vk::DescriptorImageInfo::default()
                .image_view(self.images[i].view)
                .image_layout(vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)];
            let sampler_info = [vk::DescriptorImageInfo::default().sampler(self.samplers[i])];
            let writes = [
                vk::WriteDescriptorSet::default()
                    .dst_set(self.sets[i])
                    .dst_binding(0)
                    .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                    .image_info(&image_info),
                vk::WriteDescriptorSet::default()
                    .dst_set(self.sets[i])
                    .dst_binding(1)
                    .descriptor_type(vk::DescriptorType::SAMPLER)
                    .image_info(&sampler_info),
            ];
            // SAFETY: the set, view and sampler are alive.
            unsafe { d.update_descriptor_sets(&writes, &[]) };
        }
        Ok(())
    }

    /// The set of a primitive's texture (the white one for `None`).
    pub(super) fn set(&self, texture: Option<u32>) -> vk::DescriptorSet {
        self.sets[texture.map_or(0, |t| t as usize + 1)]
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
