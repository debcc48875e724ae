//! Deep chains through the command a user runs: `orrery validate FILE
//! --json` on RON and glTF files written here, at the depths around the
//! boundaries where GPU loops and grids change shape (2¹⁶ levels: llvmpipe
//! ends a shader loop after 65,535 iterations; `gpu::plan::MAX_LOOP_LEVELS`),
//! with the validation layer on.
//!
//! The chain is the one a user reported: every node translates 0.01 up and
//! turns 0.5° about +Y, so the tolerance stays small against the whole
//! position deep down, and a world that is never written (NaN: the readback
//! frame poisons the worlds buffer first) fails whatever the tolerance.

mod common;

use std::{io::Write, path::PathBuf, process::Command};

use orrery::gpu::plan::MAX_LOOP_LEVELS;

const DEGREES: f64 = 0.5;

fn out_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("deep_chains");
    std::fs::create_dir_all(&dir).expect("create the test's output folder");
    dir
}

fn write_ron(n: usize) -> PathBuf {
    let path = out_dir().join(format!("chain_{n}.ron"));
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).expect("create RON"));
    writeln!(f, "(nodes: [").unwrap();
    for i in 0..n {
        let children = if i + 1 < n {
            format!("[{}]", i + 1)
        } else {
            "[]".into()
        };
        writeln!(
            f,
            "(translation: (0, 0.01, 0), rotation: AxisAngle(axis: (0, 1, 0), degrees: {DEGREES}), children: {children}),"
        )
        .unwrap();
    }
    writeln!(f, "])").unwrap();
    f.flush().unwrap();
    path
}

fn write_gltf(n: usize) -> PathBuf {
    let path = out_dir().join(format!("chain_{n}.gltf"));
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).expect("create glTF"));
    let half = (DEGREES.to_radians() / 2.0).sin_cos();
    write!(
        f,
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":["#
    )
    .unwrap();
    for i in 0..n {
        let sep = if i == 0 { "" } else { "," };
        let children = if i + 1 < n {
            format!(r#","children":[{}]"#, i + 1)
        } else {
            String::new()
        };
        write!(
            f,
            r#"{sep}{{"translation":[0,0.01,0],"rotation":[0,{:.17e},0,{:.17e}]{children}}}"#,
            half.0, half.1
        )
        .unwrap();
    }
    writeln!(f, "]}}").unwrap();
    f.flush().unwrap();
    path
}

/// Runs `orrery --validation validate FILE --json` and checks the verdict,
/// the node and level counts, and how many column steps the GPU took.
fn validate(file: PathBuf, n: usize) {
    let o = Command::new(env!("CARGO_BIN_EXE_orrery"))
        .args(["--validation", "validate"])
        .arg(&file)
        .arg("--json")
        .output()
        .expect("run orrery");
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    let brief = |s: &str| s.chars().take(4000).collect::<String>();
    assert_eq!(
        o.status.code(),
        Some(0),
        "validate {}: status {:?}\nstdout:\n{}\nstderr:\n{}",
        file.display(),
        o.status,
        brief(&out),
        brief(&err)
    );
    let doc: serde_json::Value = serde_json::from_str(&out).expect("validate --json output");
    assert_eq!(doc["nodes"], n, "{}: nodes", file.display());
    assert_eq!(doc["levels"], n, "{}: levels", file.display());
    assert_eq!(doc["pass"], true, "{}: verdict", file.display());
    let gpu = &doc["reports"][1];
    assert_eq!(gpu["backend"], "gpu");
    let ratio = gpu["worst_ratio"].as_f64().expect("a finite worst ratio");
    assert!(
        ratio <= 1.0,
        "{}: GPU worst error/tolerance {ratio} at slot {}",
        file.display(),
        gpu["worst_slot"]
    );
    // Every level's worst error is finite: a slot left unwritten reads NaN.
    for level in gpu["levels"].as_array().expect("levels") {
        assert!(
            level["worst_ratio"].as_f64().is_some_and(|r| r <= 1.0),
            "{}: level {} has error/tolerance {}",
            file.display(),
            level["level"],
            level["worst_ratio"]
        );
    }
    assert_eq!(
        doc["gpu_steps"],
        n.div_ceil(MAX_LOOP_LEVELS as usize),
        "{}: a chain is one column in pieces of at most {MAX_LOOP_LEVELS} levels",
        file.display()
    );
}

fn both_formats(n: usize) {
    if common::gpu_skipped(&format!("deep chain of {n}")) {
        return;
    }
    validate(write_ron(n), n);
    validate(write_gltf(n), n);
}

#[test]
fn chain_of_65535() {
    both_formats(65_535);
}

#[test]
fn chain_of_65536() {
    both_formats(65_536);
}

#[test]
fn chain_of_65537() {
    both_formats(65_537);
}

#[test]
fn chain_of_131072() {
    both_formats(131_072);
}

#[test]
fn chain_of_1_000_000() {
    both_formats(1_000_000);
}

#[test]
fn a_200000_deep_chain_dumps_in_linear_size() {
    if common::gpu_skipped("dump of a 200,000-deep chain") {
        return;
    }
    let n = 200_000;
    let file = write_ron(n);
    for format in ["json", "csv"] {
        let o = Command::new(env!("CARGO_BIN_EXE_orrery"))
            .args(["dump", "--format", format])
            .arg(&file)
            .output()
            .expect("run orrery");
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        // Whole paths would take ~1.3 MB per row at this depth (~250 GB);
        // elided, a row is a few hundred bytes.
        let bytes = o.stdout.len();
        assert!(bytes < 100_000_000, "{format}: {bytes} bytes for {n} nodes");
        assert!(
            bytes > n * 100,
            "{format}: {bytes} bytes: every node is there"
        );
        let text = String::from_utf8_lossy(&o.stdout);
        let last = text.lines().rev().find(|l| l.contains("199999")).unwrap();
        assert!(
            last.contains("…/#199996/#199997/#199998/#199999"),
            "{format}: {last}"
        );
    }
}
