//! Base-colour textures: images from data URIs and files decoded to RGBA8
//! with their samplers, `KHR_texture_transform` applied to the coordinates,
//! a missing image warned about once and drawn with its factor, and the
//! texels on screen where the coordinates put them.

mod common;

use orrery::{camera::Camera, flat, headless, mesh::TexWrap, scene::LoadOptions};

use common::load;

/// The 2×2 checker of the test files: red, green / blue, white.
const CHECKER: [u8; 16] = [
    255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 255,
];
const UVS: [[f32; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];

#[test]
fn images_from_data_uris_and_files_decode_with_their_samplers() {
    for file in [
        "tests/data/textures/checker_quad.gltf",
        "tests/data/textures/checker_quad_external.gltf",
    ] {
        let s = load(file);
        assert_eq!(s.textures.len(), 1, "{file}");
        let t = &s.textures[0];
        assert_eq!((t.width, t.height), (2, 2), "{file}");
        assert_eq!(t.rgba, CHECKER, "{file}: texels");
        assert_eq!(t.sampler.wrap, [TexWrap::ClampToEdge; 2], "{file}");
        assert!(!t.sampler.mag_linear && !t.sampler.min_linear && !t.sampler.mipmaps);
        let p = &s.meshes[0].primitives[0];
        assert_eq!(p.texture, Some(0), "{file}");
        assert_eq!(p.uvs, UVS, "{file}");
        assert!(s.warnings.is_empty(), "{file}: {:?}", s.warnings);
    }
}

#[test]
fn khr_texture_transform_moves_the_coordinates() {
    let s = load("tests/data/textures/texture_transform.gltf");
    let got = &s.meshes[0].primitives[0].uvs;
    // offset (0.5, 0.25), rotation π/2, scale (2, 3): the extension's
    // T · R · S with R = [[cos, sin], [−sin, cos]].
    let (o, r, sc) = ([0.5f64, 0.25], std::f64::consts::FRAC_PI_2, [2.0f64, 3.0]);
    for (k, ([u, v], g)) in UVS.iter().zip(got).enumerate() {
        let (u, v) = (*u as f64 * sc[0], *v as f64 * sc[1]);
        let want = [
            r.cos() * u + r.sin() * v + o[0],
            -r.sin() * u + r.cos() * v + o[1],
        ];
        for c in 0..2 {
            assert!(
                (g[c] as f64 - want[c]).abs() < 1e-6,
                "vertex {k}: expected {want:?}, actual {g:?}"
            );
        }
    }
}

#[test]
fn a_missing_image_warns_once_and_draws_the_factor() {
    let s = load("tests/data/textures/missing_image.gltf");
    assert!(s.textures.is_empty());
    assert_eq!(s.meshes[0].primitives[0].texture, None);
    let image_warnings: Vec<&String> = s
        .warnings
        .iter()
        .filter(|w| w.contains("image 0"))
        .collect();
    assert_eq!(image_warnings.len(), 1, "{:?}", s.warnings);
    assert!(
        image_warnings[0].contains("missing_image.gltf")
            && image_warnings[0].contains("cannot be read"),
        "{}",
        image_warnings[0]
    );
}

#[test]
fn an_image_too_large_is_refused_before_it_is_decoded() {
    // Image 0's PNG header claims 20000×20000 (1.5 GiB of RGBA8) in a
    // 70-byte file; textures 1 and 2 share image 1, the 2×2 checker.
    let file = "tests/data/textures/huge_image_header.gltf";
    let s = load(file);
    assert_eq!(s.textures.len(), 2, "{file}: {:?}", s.warnings);
    for t in &s.textures {
        assert_eq!(
            (t.width, t.height, &t.rgba[..]),
            (2, 2, &CHECKER[..]),
            "{file}"
        );
    }
    assert_eq!(
        s.meshes[0].primitives[0].texture, None,
        "texture 0 is not drawn"
    );
    let want = "image 0: its header says 20000×20000, which is 1525 MiB of RGBA8: past the 16384 texels a side";
    assert!(
        s.warnings.len() == 1 && s.warnings[0].contains(file) && s.warnings[0].contains(want),
        "expected one warning with {want:?}, actual {:?}",
        s.warnings
    );

    // A budget of 20 bytes holds one copy of the checker (16), not two.
    let options = LoadOptions {
        texture_budget: 20,
        ..Default::default()
    };
    let s = orrery::scene::load(&common::repo(file), &options).unwrap();
    assert_eq!(s.textures.len(), 1, "{:?}", s.warnings);
    let want = "texture 2: its image 1 (2×2) would take the file's textures past 20 bytes of RGBA8";
    assert!(
        s.warnings.iter().any(|w| w.contains(want)),
        "expected a warning with {want:?}, actual {:?}",
        s.warnings
    );
}

#[test]
fn texels_land_where_the_coordinates_put_them() {
    common::with_gpu("textured quad", |ctx| {
        let s = load("tests/data/textures/checker_quad.gltf");
        let f = flat::flatten(&s);
        let camera = Camera::parse("eye=0,0,3;target=0,0,0").unwrap();
        let size = (64u32, 64u32);
        let shot = headless::Shot {
            samples: 1,
            impostors_below: 0.0,
            lod_error: 0.0,
            ..headless::Shot::new(&camera, size)
        };
        let (pixels, _) = headless::render_pixels(ctx, &s, &f, None, &shot).unwrap();
        let at = |x: u32, y: u32| {
            let i = 4 * (y * size.0 + x) as usize;
            [pixels[i], pixels[i + 1], pixels[i + 2]]
        };
        // Quadrants of the screen: uv (0, 0) is the quad's top left.
        let dominant = |p: [u8; 3]| (0..3).max_by_key(|&c| p[c]).unwrap();
        for ((x, y), channel, name) in [
            ((24, 24), 0, "red, top left"),
            ((40, 24), 1, "green, top right"),
            ((24, 40), 2, "blue, bottom left"),
        ] {
            let p = at(x, y);
            assert_eq!(dominant(p), channel, "{name}: pixel ({x}, {y}) is {p:?}");
            assert!(
                p[channel] > 2 * p[(channel + 1) % 3].max(p[(channel + 2) % 3]),
                "{name}: {p:?}"
            );
        }
        let w = at(40, 40);
        assert!(w.iter().all(|&c| c > 150), "white, bottom right: {w:?}");
    });
}
