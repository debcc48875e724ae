//! Compute pipelines built from the SPIR-V that `build.rs` wrote.

use std::ffi::CString;

use ash::vk;

use super::{Context, GpuError, VkCall, fault, storage_window::Window};

/// SPIR-V of one entry point of one shader file, embedded at build time.
macro_rules! spirv {
    ($file:literal, $entry:literal) => {
        (
            $entry,
            include_bytes!(concat!(env!("OUT_DIR"), "/", $file, ".", $entry, ".spv")).as_slice(),
        )
    };
}
pub(crate) use spirv;

/// A descriptor-set layout of `storage_buffers` storage buffers (bindings
/// 0..n) plus `push_constant_bytes` of push constants, shared by several
/// compute pipelines.
pub struct ComputeLayout {
    pub set_layout: vk::DescriptorSetLayout,
    pub layout: vk::PipelineLayout,
    pub push_constant_bytes: u32,
}

impl ComputeLayout {
    /// No objects yet: a placeholder for a struct filled in step by step
    /// (destroying null handles does nothing).
    pub fn null() -> ComputeLayout {
        ComputeLayout {
            set_layout: vk::DescriptorSetLayout::null(),
            layout: vk::PipelineLayout::null(),
            push_constant_bytes: 0,
        }
    }
}

impl Context {
    pub fn create_compute_layout(
        &self,
        name: &str,
        storage_buffers: u32,
        push_constant_bytes: u32,
    ) -> Result<ComputeLayout, GpuError> {
        self.create_windowed_layout(name, storage_buffers, &[], push_constant_bytes)
    }

    /// [`create_compute_layout`](Self::create_compute_layout) whose bindings
    /// listed in `windowed` are dynamic storage buffers (bound through a
    /// [`Window`](super::storage_window::Window), their offsets given per dispatch).
    pub fn create_windowed_layout(
        &self,
        name: &str,
        storage_buffers: u32,
        windowed: &[u32],
        push_constant_bytes: u32,
    ) -> Result<ComputeLayout, GpuError> {
        let bindings: Vec<_> = (0..storage_buffers)
            .map(|b| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(b)
                    .descriptor_type(binding_type(windowed.contains(&b)))
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&bindings);
        fault::check("vkCreateDescriptorSetLayout")?;
        // SAFETY: valid device and create info.
        let set_layout = unsafe { self.device.create_descriptor_set_layout(&info, None) }
            .call("vkCreateDescriptorSetLayout")?;
        // Destroyed if the pipeline layout fails.
        let set_layout = super::Guard::new(self, set_layout);
        self.set_name(*set_layout, name);
        let ranges = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::COMPUTE)
            .size(push_constant_bytes)];
        let set_layouts = [*set_layout];
        let mut info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        if push_constant_bytes > 0 {
            info = info.push_constant_ranges(&ranges);
        }
        // SAFETY: valid device and create info.
        let layout = fault::vk("vkCreatePipelineLayout")
            .and_then(|()| unsafe { self.device.create_pipeline_layout(&info, None) })
            .call("vkCreatePipelineLayout")?;
        self.set_name(layout, name);
        Ok(ComputeLayout {
            set_layout: set_layout.release(),
            layout,
            push_constant_bytes,
        })
    }

    pub fn destroy_compute_layout(&self, layout: ComputeLayout) {
        // SAFETY: no pipeline built on the layout is in use any more.
        unsafe {
            self.device.destroy_pipeline_layout(layout.layout, None);
            self.device
                .destroy_descriptor_set_layout(layout.set_layout, None);
        }
    }

    /// A compute pipeline for `(entry point, SPIR-V bytes)` on `layout`.
    pub fn create_compute_pipeline(
        &self,
        layout: &ComputeLayout,
        (entry, spirv): (&str, &[u8]),
    ) -> Result<vk::Pipeline, GpuError> {
        let words = ash::util::read_spv(&mut std::io::Cursor::new(spirv))
            .expect("build.rs wrote whole SPIR-V words");
        let info = vk::ShaderModuleCreateInfo::default().code(&words);
        fault::check("vkCreateShaderModule")?;
        // SAFETY: valid SPIR-V produced and validated by naga.
        let module = unsafe { self.device.create_shader_module(&info, None) }
            .call("vkCreateShaderModule")?;
        let entry_c = CString::new(entry).expect("entry point names have no NUL");
        let stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module)
            .name(&entry_c);
        let info = [vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(layout.layout)];
        // SAFETY: valid module and layout.
        let result = match fault::vk("vkCreateComputePipelines") {
            Ok(()) => unsafe {
                self.device
                    .create_compute_pipelines(vk::PipelineCache::null(), &info, None)
            },
            Err(r) => Err((vec![], r)),
        };
        // SAFETY: the module is no longer needed once the pipeline exists.
        unsafe { self.device.destroy_shader_module(module, None) };
        let pipeline = result
            .map_err(|(_, r)| r)
            .call("vkCreateComputePipelines")?[0];
        self.set_name(pipeline, entry);
        Ok(pipeline)
    }

    pub fn destroy_pipeline(&self, pipeline: vk::Pipeline) {
        // SAFETY: the pipeline is not in use (every submission is waited for).
        unsafe { self.device.destroy_pipeline(pipeline, None) };
    }
}

fn binding_type(windowed: bool) -> vk::DescriptorType {
    if windowed {
        vk::DescriptorType::STORAGE_BUFFER_DYNAMIC
    } else {
        vk::DescriptorType::STORAGE_BUFFER
    }
}

/// What one binding of a [`StorageSet`] sees.
#[derive(Clone, Copy)]
pub enum Bound<'a> {
    /// The whole buffer.
    Whole(&'a super::Buffer),
    /// A window of the buffer (a dynamic storage buffer of the window's range).
    Window(&'a super::Buffer, Window),
}

/// A descriptor pool holding one set whose bindings 0..n are storage buffers.
pub struct StorageSet {
    pub pool: vk::DescriptorPool,
    pub set: vk::DescriptorSet,
}

impl StorageSet {
    /// No pool yet (see [`ComputeLayout::null`]).
    pub fn null() -> StorageSet {
        StorageSet {
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
        }
    }
}

impl Context {
    /// Allocates a set of `layout` and points binding `i` at `buffers[i]` (whole buffer).
    pub fn create_storage_set(
        &self,
        layout: vk::DescriptorSetLayout,
        buffers: &[&super::Buffer],
    ) -> Result<StorageSet, GpuError> {
        let bound: Vec<_> = buffers.iter().map(|b| Bound::Whole(b)).collect();
        self.create_windowed_set(layout, &bound)
    }

    /// A set of `layout` (from [`create_windowed_layout`](Self::create_windowed_layout))
    /// whose binding `i` sees `bound[i]`.
    pub fn create_windowed_set(
        &self,
        layout: vk::DescriptorSetLayout,
        bound: &[Bound],
    ) -> Result<StorageSet, GpuError> {
        let windows = bound
            .iter()
            .filter(|b| matches!(b, Bound::Window(..)))
            .count() as u32;
        let sizes = [
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::STORAGE_BUFFER)
                .descriptor_count((bound.len() as u32 - windows).max(1)),
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::STORAGE_BUFFER_DYNAMIC)
                .descriptor_count(windows.max(1)),
        ];
        let pool_info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(1)
            .pool_sizes(&sizes);
        fault::check("vkCreateDescriptorPool")?;
        // SAFETY: valid device and create info.
        let pool = unsafe { self.device.create_descriptor_pool(&pool_info, None) }
            .call("vkCreateDescriptorPool")?;
        let set_layouts = [layout];
        let alloc = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(pool)
            .set_layouts(&set_layouts);
        // SAFETY: the pool has room for one set of this layout.
        let set = match fault::vk("vkAllocateDescriptorSets")
            .and_then(|()| unsafe { self.device.allocate_descriptor_sets(&alloc) })
        {
            Ok(s) => s[0],
            Err(result) => {
                // SAFETY: the pool is unused.
                unsafe { self.device.destroy_descriptor_pool(pool, None) };
                return Err(GpuError::Vk {
                    call: "vkAllocateDescriptorSets",
                    result,
                });
            }
        };
        let infos: Vec<[vk::DescriptorBufferInfo; 1]> = bound
            .iter()
            .map(|b| {
                let (buffer, range) = match *b {
                    Bound::Whole(b) => (b, vk::WHOLE_SIZE),
                    Bound::Window(b, w) => (b, w.range()),
                };
                [vk::DescriptorBufferInfo::default()
                    .buffer(buffer.raw)
                    .offset(0)
                    .range(range)]
            })
            .collect();
        let writes: Vec<_> = infos
            .iter()
            .zip(bound)
            .enumerate()
            .map(|(i, (info, b))| {
                vk::WriteDescriptorSet::default()
                    .dst_set(set)
                    .dst_binding(i as u32)
                    .descriptor_type(binding_type(matches!(b, Bound::Window(..))))
                    .buffer_info(info)
            })
            .collect();
        // SAFETY: the set and buffers are alive.
        unsafe { self.device.update_descriptor_sets(&writes, &[]) };
        Ok(StorageSet { pool, set })
    }

    pub fn destroy_storage_set(&self, set: StorageSet) {
        // SAFETY: no pending submission uses the set.
        unsafe { self.device.destroy_descriptor_pool(set.pool, None) };
    }
}

/// Workgroup counts covering `items` invocations of a 64-wide kernel, split
/// into a 2-D grid past the device's `maxComputeWorkGroupCount[0]`; the
/// shaders index `gid.x + gid.y · groups.x · 64` and skip indices ≥ `items`.
pub fn dispatch_grid(ctx: &Context, items: u32) -> [u32; 3] {
    grid(items, ctx.max_workgroups_x())
}

/// Workgroups of 64 for `items` invocations, at most `max_x` along x:
/// `[x, y, 1]` with `x · y · 64 ≥ items`; the kernels index
/// `gid.x + gid.y · x · 64` and skip indices past `items`. At least one
/// workgroup, so an empty list still dispatches (and does nothing).
pub fn grid(items: u32, max_x: u32) -> [u32; 3] {
    let n = items.div_ceil(64);
    let x = n.min(max_x.max(1)).max(1);
    [x, n.div_ceil(x).max(1), 1]
}

/// Records a global memory barrier from `(stage, access)` to `(stage,
/// access)` into `cmd`, which must be recording.
pub(crate) fn memory_barrier(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    (src_stage, src): (vk::PipelineStageFlags, vk::AccessFlags),
    (dst_stage, dst): (vk::PipelineStageFlags, vk::AccessFlags),
) {
    let b = [vk::MemoryBarrier::default()
        .src_access_mask(src)
        .dst_access_mask(dst)];
    // SAFETY: a plain execution and memory dependency; the caller's buffer
    // is recording.
    unsafe {
        device.cmd_pipeline_barrier(
            cmd,
            src_stage,
            dst_stage,
            vk::DependencyFlags::empty(),
            &b,
            &[],
            &[],
        )
    };
}

#[cfg(test)]
mod tests {
    use super::grid;

    #[test]
    fn grids_cover_every_item_and_stay_within_the_limits() {
        let max = 65_535u32;
        for items in [
            0,
            1,
            64,
            65,
            max * 64 - 1,
            max * 64,
            max * 64 + 1,
            max * 64 * 2 + 63,
            u32::MAX,
        ] {
            let [x, y, z] = grid(items, max);
            assert!(x <= max && y <= max && z == 1, "{items}: [{x}, {y}, {z}]");
            let covered = x as u64 * y as u64 * 64;
            assert!(covered >= items as u64, "{items}: covers {covered}");
            // No whole row of workgroups is wasted.
            assert!(
                items == 0 || covered - (items as u64) < x as u64 * 64,
                "{items}: [{x}, {y}] covers {covered}"
            );
        }
        assert_eq!(grid(max * 64, max), [max, 1, 1]);
        assert_eq!(grid(max * 64 + 1, max), [max, 2, 1]);
    }
}
