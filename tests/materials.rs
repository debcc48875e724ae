//! glTF materials as drawn (`--shading pbr`, the default): a hand-written
//! file (`tests/data/materials/materials.gltf`, made by `make.py` beside
//! it: ten quads facing an orthographic camera) whose every quad is one
//! case — metallic-roughness dielectric and metal, emissive (factor,
//! texture and `KHR_materials_emissive_strength`), `KHR_materials_unlit`,
//! MASK, BLEND over an opaque quad, two BLEND quads listed near-first, a
//! normal map, an occlusion map and a double-sided quad seen from behind;
//! below them, normal maps framed by `TANGENT`s, one morphed.
//! Each quad's centre pixel is checked against the glTF specification's
//! BRDF (Appendix B) evaluated here in f64 under orrery's light, and the
//! blends against hand-computed compositing; `--shading flat` keeps the
//! old look.

mod common;

use glam::DVec3;
use orrery::mesh::{AlphaMode, Model};

const FILE: &str = "tests/data/materials/materials.gltf";
const SIZE: (u32, u32) = (400, 100);

/// The draw shader's light (direction towards it, ambient share) and
/// radiance (`shaders/draw.wgsl` LIGHT, RADIANCE).
const LIGHT: [f64; 4] = [0.45, 0.8, 0.35, 0.3];
const RADIANCE: f64 = 0.7 * std::f64::consts::PI;

fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(c: f64) -> f64 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.0031308 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

struct Surface {
    n: DVec3,
    base: DVec3,
    metallic: f64,
    roughness: f64,
    occlusion: f64,
    emitted: DVec3,
}

impl Surface {
    fn dielectric(base: [f64; 3], roughness: f64) -> Surface {
        Surface {
            n: DVec3::Z,
            base: DVec3::from(base),
            metallic: 0.0,
            roughness,
            occlusion: 1.0,
            emitted: DVec3::ZERO,
        }
    }
}

/// glTF metallic-roughness seen from the unit direction `v` (towards the
/// viewer: under the files' orthographic cameras, +Z at every point), in
/// linear RGB: Schlick Fresnel, GGX, height-correlated Smith visibility
/// under the directional light; the sky ambient with Karis's analytic
/// environment BRDF, times occlusion; plus emission.
fn pbr(s: &Surface, v: DVec3) -> DVec3 {
    let pi = std::f64::consts::PI;
    let l = DVec3::new(LIGHT[0], LIGHT[1], LIGHT[2]).normalize();
    let h = (l + v).normalize();
    let n = s.n;
    let (nl, nv, nh, vh) = (
        n.dot(l).max(0.0),
        n.dot(v).max(1e-4),
        n.dot(h).max(0.0),
        v.dot(h).max(0.0),
    );
    let c_diff = s.base * (1.0 - s.metallic);
    let f0 = DVec3::splat(0.04).lerp(s.base, s.metallic);
    let fresnel = f0 + (DVec3::ONE - f0) * (1.0 - vh).powi(5);
    let a = (s.roughness * s.roughness).max(1e-3);
    let a2 = a * a;
    let dd = nh * nh * (a2 - 1.0) + 1.0;
    let d = a2 / (pi * dd * dd);
    let smith = nl * (nv * nv * (1.0 - a2) + a2).sqrt() + nv * (nl * nl * (1.0 - a2) + a2).sqrt();
    let vis = if smith > 0.0 { 0.5 / smith } else { 0.0 };
    let brdf = (DVec3::ONE - fresnel) * c_diff / pi + fresnel * (d * vis);
    // Karis 2014: the environment BRDF's scale and bias.
    let r = s.roughness;
    let (c0, c1) = ([-1.0, -0.0275, -0.572, 0.022], [1.0, 0.0425, 1.04, -0.04]);
    let rv: [f64; 4] = std::array::from_fn(|i| r * c0[i] + c1[i]);
    let a004 = (rv[0] * rv[0]).min((-9.28 * nv).exp2()) * rv[0] + rv[1];
    let (scale, bias) = (-1.04 * a004 + rv[2], 1.04 * a004 + rv[3]);
    let env = f0 * scale + DVec3::splat(bias);
    let ambient = LIGHT[3] * (0.6 + 0.4 * (0.5 + 0.5 * n.y));
    brdf * (RADIANCE * nl) + (c_diff + env) * (ambient * s.occlusion) + s.emitted
}

/// Renders the file through its orthographic camera (1× MSAA, the
/// validation layer on) with `extra` arguments: RGBA8 pixels.
fn render(extra: &[&str], name: &str) -> Vec<u8> {
    render_file(FILE, extra, name)
}

fn render_file(file: &str, extra: &[&str], name: &str) -> Vec<u8> {
    let dir = std::env::temp_dir().join(format!("orrery-materials-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join(format!("{name}.png"));
    let size = format!("{}x{}", SIZE.0, SIZE.1);
    let mut args = vec![
        "render",
        file,
        "--camera",
        "gltf:front",
        "--size",
        &size,
        "--msaa",
        "1",
        "-o",
        png.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = common::orrery_output(&args, true);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}{err}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(common::validated(&err), "{err}");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), SIZE);
    assert_eq!(info.color_type.samples(), 4);
    std::fs::remove_file(&png).ok();
    buf
}

/// Pixel `x` of row 50 (the first row of quads' centre row).
fn pixel(img: &[u8], x: u32) -> [u8; 3] {
    pixel_in(img, x, 50)
}

/// Pixel `x` of row `row`; row 84 is the second row of quads' centre row.
fn pixel_in(img: &[u8], x: u32, row: u32) -> [u8; 3] {
    let i = 4 * (row * SIZE.0 + x) as usize;
    [img[i], img[i + 1], img[i + 2]]
}

/// A background pixel of column `x`: row 5, above every quad.
fn background(img: &[u8], x: u32) -> [u8; 3] {
    let i = 4 * (5 * SIZE.0 + x) as usize;
    [img[i], img[i + 1], img[i + 2]]
}

/// The centre pixel's column of quad `k` (at x = −4.5 + k).
fn column(k: u32) -> u32 {
    20 + 40 * k
}

#[track_caller]
fn matches(got: [u8; 3], linear: DVec3, what: &str) {
    let want = linear
        .to_array()
        .map(|c| (linear_to_srgb(c) * 255.0).round() as i32);
    let off = (0..3)
        .map(|i| (got[i] as i32 - want[i]).abs())
        .max()
        .unwrap();
    assert!(
        off <= 2,
        "{what}: expected sRGB {want:?} (linear {linear:.4}), actual {got:?}"
    );
}

fn decode(p: [u8; 3]) -> DVec3 {
    DVec3::from_array(p.map(|c| srgb_to_linear(c as f64 / 255.0)))
}

#[test]
fn materials_load_as_the_file_writes_them() {
    let s = common::load(FILE);
    let by_name = |name: &str| {
        let m = s
            .meshes
            .iter()
            .find(|m| m.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("mesh {name}"));
        &m.primitives[0]
    };
    let d = by_name("dielectric");
    assert_eq!(d.material.model, Model::Pbr);
    assert_eq!((d.material.metallic, d.material.roughness), (0.0, 0.5));
    assert_eq!(d.material.alpha, AlphaMode::Opaque);
    let e = by_name("emissive");
    assert_eq!(
        e.material.emissive,
        [0.8, 0.4, 0.2],
        "strength 0.8 folded in"
    );
    assert!(e.material.emissive_texture.is_some());
    assert_eq!(by_name("unlit").material.model, Model::Unlit);
    assert_eq!(by_name("mask").material.alpha, AlphaMode::Mask(0.5));
    assert!(by_name("mask").texture.is_some());
    assert_eq!(by_name("blend red").material.alpha, AlphaMode::Blend);
    assert_eq!(
        by_name("normal map").material.normal.map(|n| n.1),
        Some(1.0)
    );
    assert_eq!(
        by_name("occlusion").material.occlusion.map(|o| o.1),
        Some(0.5)
    );
    assert!(by_name("double sided").double_sided);
    assert!(!d.double_sided);
    // Every textured primitive has the shared coordinates.
    for m in &s.meshes {
        let p = &m.primitives[0];
        let textured = p.texture.is_some() || p.material.textures().next().is_some();
        assert_eq!(
            p.uvs.len(),
            if textured { 4 } else { 0 },
            "{:?}: coordinates",
            m.name
        );
    }
}

#[test]
fn each_material_shades_as_the_gltf_brdf_gives() {
    if common::gpu_skipped("materials") {
        return;
    }
    let img = render(&[], "pbr");
    // The orthographic camera looks down −Z: every point is seen along +Z.
    let shaded = |s: &Surface| pbr(s, DVec3::Z);
    matches(
        pixel(&img, column(0)),
        shaded(&Surface::dielectric([0.8, 0.2, 0.2], 0.5)),
        "dielectric",
    );
    let metal = Surface {
        metallic: 1.0,
        ..Surface::dielectric([0.9, 0.8, 0.5], 0.3)
    };
    matches(pixel(&img, column(1)), shaded(&metal), "metal");
    // Emission: factor × strength × the sRGB texel (128, 255, 64).
    let texel = DVec3::new(128.0, 255.0, 64.0) / 255.0;
    let glow = DVec3::new(1.0, 0.5, 0.25)
        * 0.8
        * DVec3::new(
            srgb_to_linear(texel.x),
            srgb_to_linear(texel.y),
            srgb_to_linear(texel.z),
        );
    let emissive = Surface {
        emitted: glow,
        ..Surface::dielectric([0.0; 3], 1.0)
    };
    matches(pixel(&img, column(2)), shaded(&emissive), "emissive");
    let unlit = DVec3::new(0.2, 0.6, 0.9);
    matches(
        pixel(&img, column(3)),
        unlit,
        "unlit: the base colour as it is",
    );
    // MASK: the texture's left texel (alpha 0.2) is cut, the right (0.9)
    // drawn opaque.
    let behind = background(&img, column(4) - 10);
    assert_eq!(
        pixel(&img, column(4) - 10),
        behind,
        "mask: the cut half shows what is behind"
    );
    matches(
        pixel(&img, column(4) + 10),
        unlit,
        "mask: the kept half, opaque",
    );
    // BLEND: red at alpha 0.5 over the opaque green quad behind it.
    matches(
        pixel(&img, column(5)),
        DVec3::new(0.5, 0.5, 0.0),
        "blend over an opaque quad",
    );
    // Two blended quads, the near red one listed first: drawn far first,
    // red over (blue over the background).
    let under = decode(behind);
    let far_first = DVec3::X * 0.5 + (DVec3::Z * 0.5 + under * 0.5) * 0.5;
    matches(
        pixel(&img, column(6)),
        far_first,
        "blend: farthest drawn first",
    );
    // The normal map tilts the normal towards +u = +x by 0.5 rad (the
    // texel as stored: 8 bits a channel).
    let texel = tilt_texel();
    let tilted = Surface {
        n: texel.normalize(),
        ..Surface::dielectric([0.8, 0.8, 0.8], 1.0)
    };
    matches(pixel(&img, column(7)), shaded(&tilted), "normal map");
    let flat_normal = shaded(&Surface::dielectric([0.8, 0.8, 0.8], 1.0));
    let got = decode(pixel(&img, column(7)));
    assert!(
        (got - flat_normal).abs().max_element() > 0.02,
        "the normal map changes the shading: {got} against {flat_normal} unmapped"
    );
    let occluded = Surface {
        occlusion: 0.5,
        ..Surface::dielectric([0.8, 0.8, 0.8], 1.0)
    };
    matches(
        pixel(&img, column(8)),
        shaded(&occluded),
        "occlusion 0 at strength 0.5",
    );
    // Seen from behind, double-sided: the normal flips to face the eye.
    matches(
        pixel(&img, column(9)),
        shaded(&Surface::dielectric([0.8, 0.2, 0.2], 0.5)),
        "double sided, from behind",
    );
}

/// The normal map's texel (tangent-space (sin 0.5, 0, cos 0.5) as stored:
/// 8 bits a channel), unpacked to [−1, 1].
fn tilt_texel() -> DVec3 {
    DVec3::new(
        (((0.5 + 0.5 * 0.5f64.sin()) * 255.0).round()) / 255.0,
        128.0 / 255.0,
        (((0.5 + 0.5 * 0.5f64.cos()) * 255.0).round()) / 255.0,
    ) * 2.0
        - DVec3::ONE
}

/// `TANGENT`s give the normal map its frame, not the coordinates'
/// derivatives: the second row's quads map the same texel as quad 7 of the
/// first, with the tangent +Y (not the coordinates' +u = +X), and, morphed
/// at weight 0.5 by a target whose tangent delta is (−1, 1, 0), (½, ½, 0).
#[test]
fn tangents_give_the_normal_map_its_frame_and_morph_with_their_targets() {
    if common::gpu_skipped("tangents") {
        return;
    }
    let img = render(&[], "tangents");
    let m = tilt_texel();
    // n = m.x·T + m.y·B + m.z·N, B = w·N×T (w = 1), N = +Z.
    let mapped = |t: DVec3| {
        let t = t.normalize();
        let b = DVec3::Z.cross(t);
        Surface {
            n: (t * m.x + b * m.y + DVec3::Z * m.z).normalize(),
            ..Surface::dielectric([0.8, 0.8, 0.8], 1.0)
        }
    };
    let by_derivatives = pbr(&mapped(DVec3::X), DVec3::Z);
    for (k, tangent, what) in [
        (0, DVec3::Y, "TANGENT +Y"),
        (
            1,
            DVec3::new(0.5, 0.5, 0.0),
            "TANGENT +X morphed by (-1, 1, 0) at 0.5",
        ),
    ] {
        let want = pbr(&mapped(tangent), DVec3::Z);
        let got = pixel_in(&img, column(k), 84);
        matches(got, want, what);
        assert!(
            (decode(got) - by_derivatives).abs().max_element() > 0.02,
            "{what}: {got:?} is not the derivatives' frame's {by_derivatives}"
        );
    }
}

/// Under an orthographic camera every point is seen along its axis: the
/// second row's third quad, glossy and turned to face the half vector of
/// the light and +Z, shows its highlight's peak all across (a view vector
/// towards the camera's position, 2.7 units to the side, would lose it).
#[test]
fn an_orthographic_camera_sees_every_point_along_its_axis() {
    if common::gpu_skipped("orthographic view") {
        return;
    }
    let img = render(&[], "orthographic");
    let l = DVec3::new(LIGHT[0], LIGHT[1], LIGHT[2]).normalize();
    let glossy = Surface {
        n: (l + DVec3::Z).normalize(),
        ..Surface::dielectric([0.1, 0.1, 0.1], 0.4)
    };
    let want = pbr(&glossy, DVec3::Z);
    for x in [column(2) - 8, column(2), column(2) + 8] {
        matches(
            pixel_in(&img, x, 84),
            want,
            &format!("the highlight at column {x}"),
        );
    }
}

#[test]
fn flat_shading_keeps_the_look_from_before_materials() {
    if common::gpu_skipped("materials, flat") {
        return;
    }
    let pbr = render(&[], "pbr-for-flat");
    let flat = render(&["--shading", "flat"], "flat");
    // Flat: no emission (the emissive quad's base colour is black), and an
    // unlit material lit like the rest.
    let dark = pixel(&flat, column(2));
    assert!(
        dark.iter().all(|&c| c < 40),
        "emissive under flat: {dark:?}"
    );
    let glowing = pixel(&pbr, column(2));
    assert!(glowing[1] > 150, "emissive under pbr: {glowing:?}");
    assert_ne!(
        pixel(&flat, column(3)),
        pixel(&pbr, column(3)),
        "unlit is lit under flat"
    );
    // Alpha modes hold in both.
    assert_eq!(
        pixel(&flat, column(4) - 10),
        background(&flat, column(4) - 10),
        "mask under flat"
    );
    let mixed = pixel(&flat, column(5));
    assert!(
        mixed[0] > 60 && mixed[1] > 60 && mixed[2] < 30,
        "blend under flat: red over green gives {mixed:?}"
    );
}

const ANIMATED: &str = "tests/data/materials/animated.gltf";

#[test]
fn material_pointers_load_as_channels_and_one_is_skipped_with_a_warning() {
    let s = common::load(ANIMATED);
    use orrery::anim::material::MaterialProperty as P;
    let got: Vec<(u32, P)> = s.clips[0]
        .materials
        .iter()
        .map(|m| (m.material, m.property))
        .collect();
    assert_eq!(
        got,
        [
            (0, P::BaseColor),
            (1, P::Emissive),
            (2, P::AlphaCutoff),
            (3, P::UvOffset)
        ]
    );
    let skipped: Vec<&String> = s
        .warnings
        .iter()
        .filter(|w| w.contains("emissiveTexture/extensions/KHR_texture_transform/offset"))
        .collect();
    assert_eq!(skipped.len(), 1, "{:?}", s.warnings);
    // At t = 0.5: half-way along the first key interval of each.
    let state = |m: usize, t: f64| s.material_at(m, Some(0), t).unwrap();
    assert_eq!(state(0, 0.5).base_color, [0.75, 0.0, 0.25, 1.0]);
    assert_eq!(state(1, 0.5).emissive, [0.0; 3], "STEP holds the first key");
    assert_eq!(state(1, 1.5).emissive, [0.0, 1.0, 0.0]);
    assert!((state(2, 0.5).cutoff - 0.35).abs() < 1e-6);
    // The coordinates were loaded with the static offset 0.3: the map
    // takes them to the animated offset's, 0.125 at t = 0.5.
    let uv = state(3, 0.5).uv;
    assert!(
        (uv[0][2] - (0.125 - 0.3)).abs() < 1e-6 && uv[0][0] == 1.0 && uv[1] == [0.0, 1.0, 0.0],
        "{uv:?}"
    );
}

#[test]
fn animated_materials_draw_their_value_at_each_time() {
    if common::gpu_skipped("animated materials") {
        return;
    }
    // 400 × 100 pixels over x ∈ [−2, 2], y ∈ [−0.5, 0.5]; quad k at
    // x = −1.5 + k, its centre at column 50 + 100 k.
    for (t, colour, glow, cut, texel) in [
        (0.5, [0.75, 0.0, 0.25], 0.0, false, DVec3::X),
        (1.5, [0.25, 0.0, 0.75], 1.0, true, DVec3::Y),
    ] {
        let img = render_file(
            ANIMATED,
            &["--time", &t.to_string()],
            &format!("animated-{t}"),
        );
        matches(
            pixel(&img, 50),
            DVec3::from(colour),
            &format!("base colour at t = {t}"),
        );
        let emissive = Surface {
            emitted: DVec3::new(0.0, glow, 0.0),
            ..Surface::dielectric([0.0; 3], 1.0)
        };
        matches(
            pixel(&img, 150),
            pbr(&emissive, DVec3::Z),
            &format!("emission at t = {t}"),
        );
        if cut {
            assert_eq!(
                pixel(&img, 250),
                background(&img, 250),
                "alpha 0.5 under the cutoff at t = {t}"
            );
        } else {
            matches(
                pixel(&img, 250),
                DVec3::ONE,
                &format!("alpha 0.5 over the cutoff at t = {t}"),
            );
        }
        // u = 0.25 of the quad plus the animated offset (0.125, 0.375):
        // the red texel, then the green one.
        matches(
            pixel(&img, 330),
            texel,
            &format!("texture offset at t = {t}"),
        );
    }
}

/// Bad material pointers exit 2 naming the file, the animation and the
/// pointer: a material the file lacks, and keys of the wrong size.
/// Under blended layers an animated material blends as a translation does:
/// the colour quad's base colour at t = 0.5 under `--blend 0:0.5` is half
/// the clip's (0.75, 0, 0.25) and half the file's (1, 0, 0).
#[test]
fn animated_materials_blend_under_layers() {
    if common::gpu_skipped("blended materials") {
        return;
    }
    let img = render_file(ANIMATED, &["--time", "0.5", "--blend", "0:0.5"], "blended");
    matches(
        pixel(&img, 50),
        DVec3::new(0.875, 0.0, 0.125),
        "base colour, half the clip's at t = 0.5",
    );
}

#[test]
fn bad_material_pointers_exit_2_naming_the_pointer() {
    let dir = std::env::temp_dir().join(format!("orrery-bad-materials-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(common::repo(ANIMATED)).unwrap();
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 2] = [
        (
            "range",
            |g| {
                g["animations"][0]["channels"][1]["target"]["extensions"]["KHR_animation_pointer"]
                    ["pointer"] = "/materials/9/emissiveFactor".into();
            },
            "animation 0, pointer \"/materials/9/emissiveFactor\": the file has 4 materials",
        ),
        (
            "size",
            |g| {
                // The base colour (4 a key) from the emission's VEC3 keys.
                let emission = g["animations"][0]["samplers"][1]["output"].clone();
                g["animations"][0]["samplers"][0]["output"] = emission;
            },
            "pointer \"/materials/0/pbrMetallicRoughness/baseColorFactor\": accessor",
        ),
    ];
    for (name, edit, want) in cases {
        let mut g: serde_json::Value = serde_json::from_str(&text).unwrap();
        edit(&mut g);
        let file = dir.join(format!("{name}.gltf"));
        std::fs::write(&file, serde_json::to_string(&g).unwrap()).unwrap();
        let (code, out, err) = common::orrery(&["info", file.to_str().unwrap()]);
        assert_eq!(code, Some(2), "{name}: {out}{err}");
        assert!(
            err.contains(&format!("{name}.gltf")) && err.contains(want),
            "{name}: {err}"
        );
        if name == "size" {
            assert!(err.contains("is not FLOAT with 4 component(s)"), "{err}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Tangents load as the file writes them (w as its sign), with the morph
/// target's tangent deltas; a TANGENT accessor of another count than the
/// positions' exits 2 naming the primitive.
#[test]
fn tangents_load_and_a_bad_count_exits_2() {
    let s = common::load(FILE);
    let prim = |name: &str| {
        let m = (s.meshes.iter())
            .find(|m| m.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("mesh {name}"));
        m.primitives[0].clone()
    };
    assert_eq!(prim("tangent").tangents, vec![[0.0, 1.0, 0.0, 1.0]; 4]);
    let morphed = prim("morphed tangent");
    assert_eq!(morphed.tangents, vec![[1.0, 0.0, 0.0, 1.0]; 4]);
    assert_eq!(morphed.targets[0].tangents, vec![[-1.0, 1.0, 0.0]; 4]);
    assert!(prim("dielectric").tangents.is_empty());
    let dir = std::env::temp_dir().join(format!("orrery-bad-tangents-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(common::repo(FILE)).unwrap()).unwrap();
    g["accessors"][4]["count"] = 3.into();
    let file = dir.join("count.gltf");
    std::fs::write(&file, serde_json::to_string(&g).unwrap()).unwrap();
    let (code, out, err) = common::orrery(&["info", file.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(
        err.contains("count.gltf")
            && err.contains("mesh 12 primitive 0: has 3 TANGENTs for 4 vertices"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `info` lists each primitive's material as drawn.
#[test]
fn info_lists_the_materials() {
    let (code, out, err) = common::orrery(&["info", FILE]);
    assert_eq!(code, Some(0), "{err}");
    for want in [
        "primitive 0: material 4 — unlit, base (0.200, 0.600, 0.900, 1.000), metallic 1, roughness 1, emissive [0.0, 0.0, 0.0], mask < 0.5; textures: base colour",
        "primitive 0: material 10 — metallic-roughness, base (0.800, 0.200, 0.200, 1.000), metallic 0, roughness 0.5, emissive [0.0, 0.0, 0.0], opaque, double-sided; textures: none",
        "metallic 0, roughness 1, emissive [0.0, 0.0, 0.0], opaque; textures: normal\n",
        "metallic 0, roughness 1, emissive [0.0, 0.0, 0.0], opaque; textures: normal (framed by TANGENTs)\n",
    ] {
        assert!(out.contains(want), "missing {want:?} in:\n{out}");
    }
}
