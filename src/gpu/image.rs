//! Named 2-D images (render targets) in gpu-allocator memory, with a view.

use ash::vk;
use gpu_allocator::{
    MemoryLocation,
    vulkan::{Allocation, AllocationCreateDesc, AllocationScheme},
};

use super::{Context, GpuError, VkCall, fault};

#[derive(Debug, Clone, Copy)]
pub struct ImageDesc<'a> {
    pub name: &'a str,
    pub width: u32,
    pub height: u32,
    pub format: vk::Format,
    pub usage: vk::ImageUsageFlags,
    pub samples: u32,
    /// Mip levels (1 for render targets).
    pub mip_levels: u32,
}

/// An image, its memory and a whole-image view. Destroy with
/// [`Context::destroy_image`].
pub struct Image {
    pub raw: vk::Image,
    pub view: vk::ImageView,
    allocation: Allocation,
    pub format: vk::Format,
    pub width: u32,
    pub height: u32,
}

pub fn sample_flags(samples: u32) -> vk::SampleCountFlags {
    match samples {
        4 => vk::SampleCountFlags::TYPE_4,
        2 => vk::SampleCountFlags::TYPE_2,
        _ => vk::SampleCountFlags::TYPE_1,
    }
}

pub fn aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    match format {
        vk::Format::D32_SFLOAT | vk::Format::D16_UNORM => vk::ImageAspectFlags::DEPTH,
        _ => vk::ImageAspectFlags::COLOR,
    }
}

impl Context {
    pub fn create_image(&self, desc: &ImageDesc) -> Result<Image, GpuError> {
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(desc.format)
            .extent(vk::Extent3D {
                width: desc.width.max(1),
                height: desc.height.max(1),
                depth: 1,
            })
            .mip_levels(desc.mip_levels.max(1))
            .array_layers(1)
            .samples(sample_flags(desc.samples))
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        fault::check("vkCreateImage")?;
        // SAFETY: valid device and create info.
        let raw = unsafe { self.device.create_image(&info, None) }.call("vkCreateImage")?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { self.device.get_image_memory_requirements(raw) };
        let allocation = if fault::injected("gpu_allocator::Allocator::allocate") {
            Err(gpu_allocator::AllocationError::OutOfMemory)
        } else {
            self.allocator
                .lock()
                .expect("allocator lock")
                .allocate(&AllocationCreateDesc {
                    name: desc.name,
                    requirements,
                    location: MemoryLocation::GpuOnly,
                    linear: false,
                    allocation_scheme: AllocationScheme::GpuAllocatorManaged,
                })
        };
        let allocation = match allocation {
            Ok(a) => a,
            Err(source) => {
                // SAFETY: the image is unused.
                unsafe { self.device.destroy_image(raw, None) };
                return Err(GpuError::Alloc {
                    name: desc.name.to_string(),
                    source,
                });
            }
        };
        // SAFETY: memory sized for `raw`; the view covers the single mip and layer.
        let view = unsafe {
            self.device
                .bind_image_memory(raw, allocation.memory(), allocation.offset())
                .call("vkBindImageMemory")
                .and_then(|()| {
                    let view_info = vk::ImageViewCreateInfo::default()
                        .image(raw)
                        .view_type(vk::ImageViewType::TYPE_2D)
                        .format(desc.format)
                        .subresource_range(
                            range(aspect_of(desc.format)).level_count(desc.mip_levels.max(1)),
                        );
                    fault::check("vkCreateImageView")?;
                    self.device
                        .create_image_view(&view_info, None)
                        .call("vkCreateImageView")
                })
        };
        let view = match view {
            Ok(v) => v,
            Err(e) => {
                // A failed bind or view leaves the image and its memory
                // unused: free both before returning the error.
                // SAFETY: nothing refers to the image.
                unsafe { self.device.destroy_image(raw, None) };
                let _ = self
                    .allocator
                    .lock()
                    .expect("allocator lock")
                    .free(allocation);
                return Err(e);
            }
        };
        self.set_name(raw, desc.name);
        self.set_name(view, desc.name);
        Ok(Image {
            raw,
            view,
            allocation,
            format: desc.format,
            width: desc.width.max(1),
            height: desc.height.max(1),
        })
    }

    pub fn destroy_image(&self, image: Image) {
        // SAFETY: the image is no longer used by any pending submission.
        unsafe {
            self.device.destroy_image_view(image.view, None);
            self.device.destroy_image(image.raw, None);
        }
        let _ = self
            .allocator
            .lock()
            .expect("allocator lock")
            .free(image.allocation);
    }
}

pub fn range(aspect: vk::ImageAspectFlags) -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange::default()
        .aspect_mask(aspect)
        .level_count(1)
        .layer_count(1)
}

/// The colour aspect of mip level 0, layer 0, for copies.
pub fn color_layers() -> vk::ImageSubresourceLayers {
    vk::ImageSubresourceLayers::default()
        .aspect_mask(vk::ImageAspectFlags::COLOR)
        .layer_count(1)
}

/// A whole 2-D image's extent, for copies.
pub fn whole(extent: vk::Extent2D) -> vk::Extent3D {
    vk::Extent3D {
        width: extent.width,
        height: extent.height,
        depth: 1,
    }
}

/// Records a layout transition with the given access and stages.
#[allow(clippy::too_many_arguments)]
pub fn transition(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    image: vk::Image,
    aspect: vk::ImageAspectFlags,
    (old, src_access, src_stage): (vk::ImageLayout, vk::AccessFlags, vk::PipelineStageFlags),
    (new, dst_access, dst_stage): (vk::ImageLayout, vk::AccessFlags, vk::PipelineStageFlags),
) {
    let barrier = [vk::ImageMemoryBarrier::default()
        .old_layout(old)
        .new_layout(new)
        .src_access_mask(src_access)
        .dst_access_mask(dst_access)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image)
        .subresource_range(range(aspect))];
    // SAFETY: a recording command buffer and a live image.
    unsafe {
        device.cmd_pipeline_barrier(
            cmd,
            src_stage,
            dst_stage,
            vk::DependencyFlags::empty(),
            &[],
            &[],
            &barrier,
        )
    };
}
