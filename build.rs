//! Compiles every `shaders/*.wgsl` to SPIR-V with naga, one module per entry
//! point, into `OUT_DIR/<file stem>.<entry>.spv`. A line `//!include NAME`
//! is replaced by the text of `shaders/NAME` (code two shaders share, such
//! as the skinning blend of the draw pass and its compute mirror). A shader
//! error fails the build with naga's own report (file, line, caret).

use std::{fs, path::Path};

fn main() {
    let out_dir = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR");
    println!("cargo:rerun-if-changed=shaders");
    let mut entries: Vec<_> = fs::read_dir("shaders")
        .expect("shaders/ directory")
        .map(|e| e.expect("readable shaders/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "wgsl"))
        .collect();
    entries.sort();
    let mut failed = false;
    for path in entries {
        println!("cargo:rerun-if-changed={}", path.display());
        if let Err(msg) = compile(&path, Path::new(&out_dir)) {
            eprintln!("{msg}");
            failed = true;
        }
    }
    if failed {
        panic!("shader compilation failed (see naga's report above)");
    }
}

fn compile(path: &Path, out_dir: &Path) -> Result<(), String> {
    let shown = path.display().to_string();
    let text = fs::read_to_string(path).map_err(|e| format!("{shown}: {e}"))?;
    let mut source = String::with_capacity(text.len());
    for line in text.lines() {
        match line.trim().strip_prefix("//!include ") {
            Some(name) => {
                let inc = path.with_file_name(name.trim());
                let body = fs::read_to_string(&inc)
                    .map_err(|e| format!("{shown}: include {}: {e}", inc.display()))?;
                source.push_str(&body);
            }
            None => source.push_str(line),
        }
        source.push('\n');
    }
    let module = naga::front::wgsl::parse_str(&source)
        .map_err(|e| e.emit_to_string_with_path(&source, &shown))?;
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        // MULTISAMPLED_SHADING: per-sample interpolation (draw.wgsl's
        // fs_solid_per_sample, used only where the device has sampleRateShading).
        naga::valid::Capabilities::IMMEDIATES | naga::valid::Capabilities::MULTISAMPLED_SHADING,
    )
    .validate(&module)
    .map_err(|e| e.emit_to_string_with_path(&source, &shown))?;
    let options = naga::back::spv::Options {
        lang_version: (1, 3),
        ..Default::default()
    };
    let stem = path.file_stem().unwrap().to_string_lossy();
    for ep in &module.entry_points {
        let pipeline = naga::back::spv::PipelineOptions {
            shader_stage: ep.stage,
            entry_point: ep.name.clone(),
        };
        let words = naga::back::spv::write_vec(&module, &info, &options, Some(&pipeline))
            .map_err(|e| format!("{shown}: entry point {}: {e}", ep.name))?;
        let out = out_dir.join(format!("{stem}.{}.spv", ep.name));
        fs::write(&out, bytemuck_words(&words)).map_err(|e| format!("{}: {e}", out.display()))?;
    }
    Ok(())
}

fn bytemuck_words(words: &[u32]) -> Vec<u8> {
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}
