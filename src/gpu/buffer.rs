//! Named buffers in gpu-allocator memory, with upload and readback that go
//! through a staging buffer only when the memory is not host-visible.

use ash::vk;
use gpu_allocator::{
    MemoryLocation,
    vulkan::{Allocation, AllocationCreateDesc, AllocationScheme},
};

use super::{Context, GpuError, VkCall, fault};

/// Creation parameters of a [`Buffer`].
#[derive(Debug, Clone)]
pub struct BufferDesc<'a> {
    pub name: &'a str,
    pub size: u64,
    pub usage: vk::BufferUsageFlags,
    pub location: MemoryLocation,
}

impl<'a> BufferDesc<'a> {
    /// A device-local storage buffer that can be uploaded to and read back.
    pub fn storage(name: &'a str, size: u64) -> BufferDesc<'a> {
        BufferDesc {
            name,
            size,
            usage: vk::BufferUsageFlags::STORAGE_BUFFER
                | vk::BufferUsageFlags::TRANSFER_DST
                | vk::BufferUsageFlags::TRANSFER_SRC,
            location: MemoryLocation::GpuOnly,
        }
    }
}

/// A buffer and its memory. Destroy with [`Context::destroy_buffer`].
pub struct Buffer {
    pub raw: vk::Buffer,
    allocation: Allocation,
    pub size: u64,
    pub name: String,
}

impl Buffer {
    /// Host pointer when the memory is mapped and coherent (no flush needed).
    fn coherent_slice_mut(&mut self) -> Option<&mut [u8]> {
        if self
            .allocation
            .memory_properties()
            .contains(vk::MemoryPropertyFlags::HOST_COHERENT)
        {
            self.allocation.mapped_slice_mut()
        } else {
            None
        }
    }

    pub(crate) fn coherent_slice(&self) -> Option<&[u8]> {
        if self
            .allocation
            .memory_properties()
            .contains(vk::MemoryPropertyFlags::HOST_COHERENT)
        {
            self.allocation.mapped_slice()
        } else {
            None
        }
    }
}

impl Context {
    pub fn create_buffer(&self, desc: &BufferDesc) -> Result<Buffer, GpuError> {
        // Zero-sized buffers are invalid in Vulkan; an empty scene gets 16 bytes.
        let size = desc.size.max(16);
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        fault::check("vkCreateBuffer")?;
        // SAFETY: valid device and create info.
        let raw = unsafe { self.device.create_buffer(&info, None) }.call("vkCreateBuffer")?;
        // SAFETY: `raw` was just created on this device.
        let requirements = unsafe { self.device.get_buffer_memory_requirements(raw) };
        let allocation = if fault::injected("gpu_allocator::Allocator::allocate") {
            Err(gpu_allocator::AllocationError::OutOfMemory)
        } else {
            self.allocator
                .lock()
                .expect("allocator lock")
                .allocate(&AllocationCreateDesc {
                    name: desc.name,
                    requirements,
                    location: desc.location,
                    linear: true,
                    allocation_scheme: AllocationScheme::GpuAllocatorManaged,
                })
        };
        let allocation = match allocation {
            Ok(a) => a,
            Err(source) => {
                // SAFETY: the buffer is unused.
                unsafe { self.device.destroy_buffer(raw, None) };
                return Err(GpuError::Alloc {
                    name: desc.name.to_string(),
                    source,
                });
            }
        };
        // SAFETY: memory and offset come from an allocation sized for `raw`.
        if let Err(result) = unsafe {
            self.device
                .bind_buffer_memory(raw, allocation.memory(), allocation.offset())
        } {
            // SAFETY: nothing uses the buffer yet.
            unsafe { self.device.destroy_buffer(raw, None) };
            let _ = self
                .allocator
                .lock()
                .expect("allocator lock")
                .free(allocation);
            return Err(GpuError::Vk {
                call: "vkBindBufferMemory",
                result,
            });
        }
        self.set_name(raw, desc.name);
        Ok(Buffer {
            raw,
            allocation,
            size,
            name: desc.name.to_string(),
        })
    }

    pub fn destroy_buffer(&self, buffer: Buffer) {
        // SAFETY: callers destroy buffers only after the GPU is done with them
        // (every submission here is waited for).
        unsafe { self.device.destroy_buffer(buffer.raw, None) };
        let _ = self
            .allocator
            .lock()
            .expect("allocator lock")
            .free(buffer.allocation);
    }

    /// Writes `data` at the start of `buffer` (directly when mapped, else
    /// through a staging buffer and a transfer).
    pub fn upload(&self, buffer: &mut Buffer, data: &[u8]) -> Result<(), GpuError> {
        assert!(
            data.len() as u64 <= buffer.size,
            "upload larger than {}",
            buffer.name
        );
        if !self.staging_forced()
            && let Some(dst) = buffer.coherent_slice_mut()
        {
            dst[..data.len()].copy_from_slice(data);
            return Ok(());
        }
        if data.is_empty() {
            return Ok(());
        }
        let staging_name = format!("{} (staging)", buffer.name);
        let mut staging = self.create_buffer(&BufferDesc {
            name: &staging_name,
            size: data.len() as u64,
            usage: vk::BufferUsageFlags::TRANSFER_SRC,
            location: MemoryLocation::CpuToGpu,
        })?;
        staging
            .coherent_slice_mut()
            .expect("CpuToGpu memory is host-visible and coherent")[..data.len()]
            .copy_from_slice(data);
        let region = [vk::BufferCopy::default().size(data.len() as u64)];
        let result = self.submit_and_wait("upload", |cmd| {
            // SAFETY: both buffers are alive and large enough.
            unsafe {
                self.device
                    .cmd_copy_buffer(cmd, staging.raw, buffer.raw, &region)
            };
        });
        self.destroy_buffer(staging);
        result
    }

    /// Reads the first `len` bytes of `buffer`. The caller has waited for the
    /// writes (every submission here is waited for) and made them available
    /// to the host or to transfers with a barrier.
    pub fn read_buffer(&self, buffer: &Buffer, len: u64) -> Result<Vec<u8>, GpuError> {
        self.read_buffer_at(buffer, 0, len)
    }

    /// Reads `len` bytes of `buffer` from `offset`, as [`Self::read_buffer`].
    pub fn read_buffer_at(
        &self,
        buffer: &Buffer,
        offset: u64,
        len: u64,
    ) -> Result<Vec<u8>, GpuError> {
        assert!(
            offset + len <= buffer.size,
            "readback larger than {}",
            buffer.name
        );
        if !self.staging_forced()
            && let Some(src) = buffer.coherent_slice()
        {
            return Ok(src[offset as usize..(offset + len) as usize].to_vec());
        }
        let staging_name = format!("{} (readback)", buffer.name);
        let staging = self.create_buffer(&BufferDesc {
            name: &staging_name,
            size: len,
            usage: vk::BufferUsageFlags::TRANSFER_DST,
            location: MemoryLocation::GpuToCpu,
        })?;
        let region = [vk::BufferCopy::default().src_offset(offset).size(len)];
        let result = self.submit_and_wait("readback", |cmd| {
            // SAFETY: both buffers are alive and large enough; the copy is
            // followed by a barrier making it visible to the host.
            unsafe {
                self.device
                    .cmd_copy_buffer(cmd, buffer.raw, staging.raw, &region);
                transfer_to_host_barrier(&self.device, cmd);
            }
        });
        let out = result.map(|_| {
            staging
                .coherent_slice()
                .expect("GpuToCpu memory is host-visible and coherent")[..len as usize]
                .to_vec()
        });
        self.destroy_buffer(staging);
        out
    }
}

impl Context {
    /// Creates storage buffers `(name, size, contents)` in order, uploading
    /// the contents given; on any failure destroys the ones already made.
    pub fn create_storage_buffers(
        &self,
        specs: &[(&str, u64, Option<&[u8]>)],
    ) -> Result<Vec<Buffer>, GpuError> {
        let specs: Vec<_> = specs
            .iter()
            .map(|&(name, size, data)| (BufferDesc::storage(name, size), data))
            .collect();
        self.create_buffers(&specs)
    }

    /// Creates buffers in order, uploading the contents given; on any
    /// failure destroys the ones already made.
    pub fn create_buffers(
        &self,
        specs: &[(BufferDesc<'_>, Option<&[u8]>)],
    ) -> Result<Vec<Buffer>, GpuError> {
        super::build(self, Vec::with_capacity(specs.len()), |out| {
            for (desc, data) in specs {
                let mut b = super::Guard::new(self, self.create_buffer(desc)?);
                if let Some(bytes) = data {
                    self.upload(&mut b, bytes)?;
                }
                out.push(b.release());
            }
            Ok(())
        })
    }
}

/// Records a barrier that makes the transfers recorded before it visible to
/// host reads once the command buffer's fence has signalled.
///
/// # Safety
/// `cmd` must be a command buffer of `device` in the recording state.
pub(crate) unsafe fn transfer_to_host_barrier(device: &ash::Device, cmd: vk::CommandBuffer) {
    let barrier = [vk::MemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
        .dst_access_mask(vk::AccessFlags::HOST_READ)];
    // SAFETY: the caller's contract.
    unsafe {
        device.cmd_pipeline_barrier(
            cmd,
            vk::PipelineStageFlags::TRANSFER,
            vk::PipelineStageFlags::HOST,
            vk::DependencyFlags::empty(),
            &barrier,
            &[],
            &[],
        )
    };
}
