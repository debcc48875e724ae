//! Reading skinned vertices back: the vertex mirror's dispatches split to
//! fit its output window, and one frame's vertices for `dump --vertices`.

use super::{DrawnPrimitive, GpuError, Params, Scene, Skinner, Skinning};
use crate::{
    gpu::{Context, storage_window::Window},
    math::Affine32,
};

/// Splits each vertex dispatch (`b` vertices for each of `d` placements,
/// written from `e` on) into dispatches whose writes fit one window of
/// `out`, each with that window's first vertex and `e` counted from it.
pub(super) fn split_vertex_steps(
    steps: &[Params],
    out: Window,
) -> Result<Vec<(Params, u32)>, GpuError> {
    let span = out.span();
    let mut split = Vec::new();
    for p in steps {
        if p.b > span {
            return Err(GpuError::TooLarge {
                buffer: "skinned (one placement's vertices)",
                unit: "vertices",
                nodes: p.b as usize,
                per_node: 16,
                bytes: p.b as u64 * 16,
                limit: span as u64 * 16,
                max_nodes: span as u64,
            });
        }
        let per = (span / p.b).max(1);
        let mut first = 0;
        while first < p.d {
            let count = per.min(p.d - first);
            let lo = p.e + first * p.b;
            let base = out.base(lo, lo + count * p.b);
            split.push((
                Params {
                    c: p.c + first,
                    d: count,
                    e: lo - base,
                    ..*p
                },
                base,
            ));
            first += count;
        }
    }
    Ok(split)
}

/// The world positions of every drawn primitive from one GPU frame at
/// `anim.1` (skinned ones by the skinning pass; rigid ones the GPU's world
/// applied on the host, as `skin::positions_f32` does), for `dump
/// --vertices`.
pub fn vertices_once(
    ctx: &Context,
    scene: &Scene,
    flat: &crate::flat::Flat,
    rest: &[Affine32],
    anim: Option<(&crate::bind::Binding, f32)>,
    (drawn, morphs): (&[DrawnPrimitive], &crate::bind::morph::Morphs),
    mode: Skinning,
) -> Result<Vec<Vec<glam::Vec3>>, GpuError> {
    use crate::gpu::Guard;
    use crate::gpu::{Propagator, animate::Animator};
    let p = Guard::new(
        ctx,
        Propagator::new(ctx, &flat.parent, &flat.level_offsets, rest)?,
    );
    let animator = Guard::new(
        ctx,
        anim.map(|(b, _)| Animator::new(ctx, b, p.locals_buffer()))
            .transpose()?,
    );
    let skinner = Guard::new(
        ctx,
        Skinner::new(ctx, scene, (drawn, morphs), p.worlds_buffer(), mode, true)?,
    );
    let frame = animator.as_ref().zip(anim.map(|a| a.1));
    let time = anim.map_or(0.0, |a| a.1);
    p.run_checked_frame_then(ctx, frame, |cmd| {
        if let Some(s) = &*skinner {
            s.record(ctx, cmd, time);
        }
    })
    .and_then(|(_, worlds)| {
        let read = skinner.as_ref().map(|s| s.read(ctx)).transpose()?;
        Ok(drawn
            .iter()
            .enumerate()
            .map(|(i, d)| match (&*skinner, &read) {
                (Some(s), Some(r)) if d.skin.is_some() => s
                    .output(r, i)
                    .unwrap_or_default()
                    .iter()
                    .map(|v| glam::Vec3::new(v[0], v[1], v[2]))
                    .collect(),
                _ => crate::skin::positions_f32(scene, d, &worlds, crate::skin::Skinning::Linear),
            })
            .collect())
    })
}
