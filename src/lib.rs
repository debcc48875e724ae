//! orrery: a scene-graph hierarchy animator whose transforms are composed by
//! Vulkan compute shaders and checked against a CPU reference.
//!
//! Data flows one way (see `ARCHITECTURE.md`):
//! source file → [`scene::Scene`] → [`flat::Flat`] (level-ordered arrays) →
//! [`cpu`] (f64 truth, f32 fast path) and [`gpu`] (compute) → [`compare`].
//!
//! Only [`gpu`] imports `ash`; everything else is plain Rust + glam.

pub mod anim;
pub mod bench;
pub mod bind;
pub mod camera;
pub mod cli;
pub mod compare;
pub mod cpu;
pub mod flat;
pub mod gpu;
pub mod headless;
pub mod math;
pub mod mesh;
pub mod output;
pub mod pick;
pub mod plot;
pub mod scene;
pub mod skin;
pub mod view;
