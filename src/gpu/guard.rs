//! One ownership rule for Vulkan objects made in sequence. A [`Guard`]
//! destroys what it holds when it is dropped, whether by an error's `?` or
//! at the end of its scope. [`build`] hands a value whose handles start
//! null to a closure that creates them, and on an error destroys whatever
//! was made. Destroying a null handle is a no-op.
//!
//! Locals drop in reverse order of declaration, so guards declared in
//! creation order destroy in the order `ARCHITECTURE.md` gives: what reads
//! a buffer goes before the buffer's owner.

use std::ops::{Deref, DerefMut};

use super::Context;

/// A value owning Vulkan objects, destroyed against its context.
pub trait Destroy {
    fn destroy(self, ctx: &Context);
}

impl<T: Destroy> Destroy for Option<T> {
    fn destroy(self, ctx: &Context) {
        if let Some(v) = self {
            v.destroy(ctx);
        }
    }
}

impl<T: Destroy> Destroy for Vec<T> {
    fn destroy(self, ctx: &Context) {
        for v in self {
            v.destroy(ctx);
        }
    }
}

impl Destroy for super::Buffer {
    fn destroy(self, ctx: &Context) {
        ctx.destroy_buffer(self);
    }
}

impl Destroy for super::image::Image {
    fn destroy(self, ctx: &Context) {
        ctx.destroy_image(self);
    }
}

impl Destroy for ash::vk::ShaderModule {
    fn destroy(self, ctx: &Context) {
        // SAFETY: a guarded module is used only while its guard lives (by
        // pipeline creation, which no longer needs it after).
        unsafe { ctx.device.destroy_shader_module(self, None) };
    }
}

impl Destroy for ash::vk::DescriptorSetLayout {
    fn destroy(self, ctx: &Context) {
        // SAFETY: a guarded layout has no set or pipeline layout using it
        // until its guard releases it.
        unsafe { ctx.device.destroy_descriptor_set_layout(self, None) };
    }
}

/// Owns `T` until dropped (destroying it) or [`release`](Guard::release)d.
pub struct Guard<'c, T: Destroy> {
    ctx: &'c Context,
    /// `Some` until `release` or `drop` takes it.
    value: Option<T>,
}

impl<'c, T: Destroy> Guard<'c, T> {
    pub fn new(ctx: &'c Context, value: T) -> Guard<'c, T> {
        Guard {
            ctx,
            value: Some(value),
        }
    }

    /// The value, no longer destroyed by this guard.
    pub fn release(mut self) -> T {
        self.value
            .take()
            .expect("a guard holds its value until released")
    }
}

impl<T: Destroy> Deref for Guard<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.value
            .as_ref()
            .expect("a guard holds its value until released")
    }
}

impl<T: Destroy> DerefMut for Guard<'_, T> {
    fn deref_mut(&mut self) -> &mut T {
        self.value
            .as_mut()
            .expect("a guard holds its value until released")
    }
}

impl<T: Destroy> Drop for Guard<'_, T> {
    fn drop(&mut self) {
        if let Some(v) = self.value.take() {
            v.destroy(self.ctx);
        }
    }
}

/// `value` after `fill` has created its objects, or `fill`'s error after
/// destroying whatever it had created (each object is stored in `value`
/// as soon as it exists).
pub fn build<T: Destroy, E>(
    ctx: &Context,
    value: T,
    fill: impl FnOnce(&mut T) -> Result<(), E>,
) -> Result<T, E> {
    let mut g = Guard::new(ctx, value);
    fill(&mut g)?;
    Ok(g.release())
}

/// `impl Destroy` by each type's own `destroy(self, &Context)`.
macro_rules! destroy_by_method {
    ($($t:ty),* $(,)?) => {
        $(impl $crate::gpu::guard::Destroy for $t {
            fn destroy(self, ctx: &$crate::gpu::Context) {
                <$t>::destroy(self, ctx)
            }
        })*
    };
}
pub(crate) use destroy_by_method;
