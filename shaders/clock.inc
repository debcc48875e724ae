// A clip time folded by its wrap mode (0 loop, 1 clamp, 2 ping-pong) into
// [0, d], as src/bind/mod.rs wrap_f32 computes it; shared by sample.wgsl
// and skin.wgsl's morph weights.
fn wrap_time(t: f32, d: f32, wrap: f32) -> f32 {
    if d <= 0.0 {
        return 0.0;
    }
    if wrap == 0.0 {
        return t - floor(t / d) * d;
    }
    if wrap == 1.0 {
        return clamp(t, 0.0, d);
    }
    let m = t - floor(t / (2.0 * d)) * (2.0 * d);
    return select(m, 2.0 * d - m, m > d);
}
