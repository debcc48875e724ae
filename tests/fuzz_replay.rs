//! Replays every input that ever crashed a fuzz target (`tests/data/fuzz/`,
//! see its README) through what the target runs: loading, graph
//! validation, flattening, clip binding and CPU propagation. Each must load
//! or be refused with an error that names the file, never panic.

mod common;

use std::path::Path;

use orrery::{
    bind::Binding,
    cpu, flat,
    scene::{self, Format, LoadOptions, graph},
    skin,
};

/// As the fuzz crate's `check` (fuzz/src/lib.rs).
fn check(data: &[u8], format: Format, name: &str) {
    let file = Path::new(name);
    let s = match scene::load_bytes(
        file,
        data,
        format,
        &LoadOptions {
            // As the fuzz crate's TEXTURE_BUDGET.
            texture_budget: 64 << 20,
            ..LoadOptions::default()
        },
    ) {
        Ok(s) => s,
        Err(e) => {
            assert!(e.to_string().contains(name), "{name}: {e}");
            return;
        }
    };
    let size = graph::validate(&s).expect("a scene that loaded validates");
    if size > 1 << 16 {
        return;
    }
    let f = flat::flatten(&s);
    assert_eq!(f.len() as u64, size, "{name}");
    let _ = skin::drawn_primitives(&s, &f);
    if let Some(Ok((b, _))) = (!s.clips.is_empty()).then(|| Binding::new(&s, &f, 0, None)) {
        let w = cpu::propagate_f64(&f.parent, &b.locals_f64(&s.clips, &f, 0.37));
        assert_eq!(w.len(), f.len());
    }
}

#[test]
fn every_input_that_crashed_a_fuzz_target_is_refused_or_loads() {
    let root = common::repo("tests/data/fuzz");
    let mut replayed = 0;
    for target in ["gltf", "ron", "propagate"] {
        let Ok(dir) = std::fs::read_dir(root.join(target)) else {
            continue;
        };
        for entry in dir {
            let path = entry.unwrap().path();
            if path.file_name().is_some_and(|n| n == ".gitkeep") {
                continue;
            }
            let bytes = std::fs::read(&path).unwrap();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            match target {
                "gltf" => check(&bytes, Format::Gltf, &name),
                "ron" => check(&bytes, Format::Ron, &name),
                _ => {
                    if let Some((&first, rest)) = bytes.split_first() {
                        let format = if first & 1 == 0 {
                            Format::Ron
                        } else {
                            Format::Gltf
                        };
                        check(rest, format, &name);
                    }
                }
            }
            replayed += 1;
        }
    }
    eprintln!("replayed {replayed} fuzz inputs");
}
