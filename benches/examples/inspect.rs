//! Loads a glTF/GLB scene on the CPU alone (no GPU) and prints what it found.
//!
//! `cargo run --release --example inspect -- [--scene-index N] PATH`
//!
//! Exit status: 0 when the scene is usable (warnings allowed), 1 with the error on stderr when
//! it is not, 2 for bad flags.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use dpsm_bench::scene::{load, LoadOptions};

const USAGE: &str = "usage: inspect [--scene-index N] PATH   (a .gltf or .glb file)";

fn main() -> ExitCode {
    let mut path: Option<PathBuf> = None;
    let mut options = LoadOptions::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "-h" | "--help" => {
                println!("{USAGE}");
                return ExitCode::SUCCESS;
            }
            "--scene-index" => match args.next().and_then(|v| v.parse().ok()) {
                Some(i) => options.scene_index = Some(i),
                None => {
                    eprintln!("error: --scene-index needs a whole number\n{USAGE}");
                    return ExitCode::from(2);
                }
            },
            _ if a.starts_with("--") => {
                eprintln!("error: unknown flag {a}\n{USAGE}");
                return ExitCode::from(2);
            }
            _ if path.is_none() => path = Some(PathBuf::from(a)),
            _ => {
                eprintln!("error: one PATH only\n{USAGE}");
                return ExitCode::from(2);
            }
        }
    }
    let Some(path) = path else {
        eprintln!("error: no PATH given\n{USAGE}");
        return ExitCode::from(2);
    };
    let t = Instant::now();
    let (scene, report) = match load(&path, &options) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let elapsed = t.elapsed();
    println!("file: {}", path.display());
    println!("loaded in {:.2} ms", elapsed.as_secs_f64() * 1e3);
    println!(
        "scenes: {} (loaded: {})",
        report.scenes,
        report
            .scene_index
            .map_or("root nodes".to_string(), |i| i.to_string())
    );
    println!("nodes: {}", report.nodes);
    println!("primitives: {}", report.primitives);
    println!(
        "triangles: {} (drawn per view: {})",
        report.triangles,
        scene.triangle_count()
    );
    println!("instances: {}", report.instances);
    println!(
        "materials: {} ({} textures decoded)",
        report.materials,
        scene.textures.len()
    );
    println!(
        "cameras: {} ({})",
        report.cameras,
        if report.file_camera {
            "using the file's"
        } else {
            "framed on the bounds"
        }
    );
    println!("lights: {}", report.lights);
    for (i, l) in scene.lights.iter().enumerate() {
        println!(
            "  light {i}: position {:?}, colour {:?}, intensity {}, range {}",
            l.position.to_array(),
            l.color.to_array(),
            l.intensity,
            l.range
        );
    }
    if let Some(b) = scene.bounds() {
        println!("bounds: min {:?} max {:?}", b.min.to_array(), b.max.to_array());
    }
    println!(
        "dropped triangles: {} non-finite, {} zero-area",
        report.dropped_non_finite, report.dropped_degenerate
    );
    println!("warnings: {}", report.warnings.len());
    for w in &report.warnings {
        println!("  warning: {w}");
    }
    ExitCode::SUCCESS
}
