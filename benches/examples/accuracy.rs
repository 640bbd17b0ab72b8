//! Measures how often dual-paraboloid shadows are wrong, and where, against a cubemap that
//! stores the same radial depth, the engine cube (hardware perspective depth) at the same face
//! size, and a ray-traced ground truth; the paraboloid also with a 16-bit atlas.
//!
//! `cargo run --release --example accuracy -- [--scene builtin:NAME | PATH]... [--light X,Y,Z[,RANGE]]...
//! [--camera EX,EY,EZ,TX,TY,TZ] [--size WxH] [--tile M] [--match memory|density|both]
//! [--coverage auto|exact|raster] [--guard G] [--axis X,Y,Z] [--light-radius R] [--test texel-ray|biased] [--dump DIR] [--out-dir DIR]`
//!
//! Prints a Markdown table and writes heat maps (false shadow red, false light blue, over the
//! grey image) into `--out-dir` (default `accuracy_out`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use dpsm::ShadowMaps;
use dpsm_bench::accuracy::{Counts, DepthError, GBuffer, Harness};
use dpsm_bench::cli;
use dpsm_bench::gpu::GpuContext;
use dpsm_bench::raytrace::Truth;
use dpsm_bench::scene::{LoadOptions, Scene};
use glam::Vec3;

const USAGE: &str = "usage: accuracy [--scene builtin:NAME | PATH]... [--light X,Y,Z[,RANGE]]... \
[--camera EX,EY,EZ,TX,TY,TZ] [--size WxH] [--tile M] [--match memory|density|both] [--coverage auto|exact|raster] [--guard G] [--axis X,Y,Z] [--light-radius R] [--test texel-ray|biased] [--dump DIR] [--out-dir DIR] [--spots] [--no-masks]
  --scene      builtin:room|sphere|lowpoly|pillars|dense|seamwall|pole|seampenumbra|fence|fencemesh or a .gltf/.glb (repeatable; default every built-in)
  --light      a light (repeatable), replacing the scene's; RANGE defaults to 1.5 x the scene's diagonal
  --camera     eye and target (default: the scene's camera)
  --size       G-buffer size (default 640x360)
  --tile M     paraboloid tile side (default 512); the cube face is matched to it
  --match      compare at equal memory (2M^2 = 6N^2), equal worst-case density (M = 2N), or both (default)
  --coverage   the paraboloid passes' coverage mode (default auto: exact where the device allows)
  --guard G    the paraboloid tiles' guard band: a tile covers q in [-(1+G), 1+G]^2 (default 0)
  --axis X,Y,Z the world direction of every paraboloid light's front hemisphere (default: the library's)
  --light-radius R  also measure soft shadows of lights of radius R metres against a ray-traced truth
  --test       every lookup's shadow test: texel-ray (the default) or biased (0.1's, one footprint of
               depth bias and one of normal offset)
  --dump DIR   write position.exr, normal.exr, lights.json, visibility_{dp,cube,truth}_{i}.png, summary.json
               (one folder per scene and match under DIR)
  --out-dir    where the heat maps go (default accuracy_out)
  --spots      measure spot lights instead: each scene's spots (default builtin:spot30, spot90, spot150,
               spot179), the paraboloid spot tile against a perspective spot map of the same side
               (equal memory), hard lookups, on the pixels inside each cone
  --no-masks   draw alpha-masked materials (glTF MASK, builtin:fence) opaque in every method, the
               truth and the receivers: the scene's opaque twin, of the same geometry";

struct Args {
    scenes: Vec<String>,
    lights: Vec<(Vec3, Option<f32>)>,
    camera: Option<(Vec3, Vec3)>,
    width: u32,
    height: u32,
    tile: u32,
    matches: Vec<bool>,
    coverage: dpsm::Coverage,
    guard: f32,
    axis: Option<Vec3>,
    light_radius: f32,
    test: dpsm::ShadowTest,
    dump: Option<PathBuf>,
    out_dir: PathBuf,
    spots: bool,
    masks: bool,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        scenes: Vec::new(),
        lights: Vec::new(),
        camera: None,
        width: 640,
        height: 360,
        tile: 512,
        matches: vec![true, false],
        coverage: dpsm::Coverage::Auto,
        guard: 0.0,
        axis: None,
        light_radius: 0.0,
        test: dpsm::ShadowTest::TexelRay,
        dump: None,
        out_dir: PathBuf::from("accuracy_out"),
        spots: false,
        masks: true,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        if flag == "-h" || flag == "--help" {
            return Err(String::new());
        }
        if flag == "--spots" {
            a.spots = true;
            continue;
        }
        if flag == "--no-masks" {
            a.masks = false;
            continue;
        }
        let v = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--scene" => a.scenes.push(v),
            "--light" => a.lights.push(cli::light(&flag, &v)?),
            "--camera" => a.camera = Some(cli::camera(&flag, &v)?),
            "--size" => (a.width, a.height) = cli::size(&flag, &v, 4096)?,
            "--tile" => {
                a.tile = v
                    .parse()
                    .map_err(|_| format!("--tile: `{v}` is not a whole number"))?;
                if !a.tile.is_power_of_two() || a.tile < 16 {
                    return Err(format!("--tile: {v} must be a power of two, at least 16"));
                }
            }
            "--match" => {
                a.matches = match v.as_str() {
                    "memory" => vec![true],
                    "density" => vec![false],
                    "both" => vec![true, false],
                    _ => return Err(format!("--match: `{v}` is not memory, density or both")),
                }
            }
            "--coverage" => {
                a.coverage = match v.as_str() {
                    "auto" => dpsm::Coverage::Auto,
                    "exact" => dpsm::Coverage::Exact,
                    "raster" => dpsm::Coverage::Raster,
                    _ => return Err(format!("--coverage: `{v}` is not auto, exact or raster")),
                }
            }
            "--guard" => {
                a.guard = v
                    .parse()
                    .ok()
                    .filter(|g: &f32| g.is_finite() && *g >= 0.0 && *g < 1.0)
                    .ok_or_else(|| format!("--guard: `{v}` is not a number in [0, 1)"))?;
            }
            "--axis" => a.axis = Some(cli::direction(&flag, &v)?),
            "--test" => {
                a.test = match v.as_str() {
                    "texel-ray" => dpsm::ShadowTest::TexelRay,
                    "biased" => dpsm::ShadowTest::BIASED,
                    _ => return Err(format!("--test takes texel-ray or biased, not {v:?}")),
                }
            }
            "--light-radius" => {
                a.light_radius = cli::metres(&flag, &v, false)?;
            }
            "--dump" => a.dump = Some(PathBuf::from(v)),
            "--out-dir" => a.out_dir = PathBuf::from(v),
            _ => return Err(format!("unknown flag {flag}")),
        }
    }
    if a.scenes.is_empty() {
        let names = if a.spots {
            &Scene::SPOT_NAMES[1..]
        } else {
            &Scene::BUILTIN_NAMES[..]
        };
        a.scenes = names.iter().map(|n| format!("builtin:{n}")).collect();
    }
    Ok(a)
}

fn load_scene(spec: &str, args: &Args) -> Result<Scene, Box<dyn std::error::Error>> {
    let mut scene = match spec.strip_prefix("builtin:") {
        Some(name) => Scene::builtin_named(name, 1).ok_or_else(|| {
            format!(
                "unknown built-in scene `{name}` (known: {})",
                [
                    &Scene::BUILTIN_NAMES[..],
                    &Scene::SPOT_NAMES[..],
                    &Scene::MASK_NAMES[..],
                    &Scene::MASK_TWIN_NAMES[..],
                ]
                .concat()
                .join(", ")
            )
        })?,
        None => {
            let (scene, report) = dpsm_bench::scene::load(Path::new(spec), &LoadOptions::default())?;
            for w in &report.warnings {
                eprintln!("warning: {spec}: {w}");
            }
            scene
        }
    };
    // Alpha masks (glTF MASK, builtin:fence) stay unless --no-masks: every method draws them,
    // and the truth and the G-buffer's receivers read them at level 0.
    if !args.masks {
        scene.drop_masks();
    }
    scene.bounds().ok_or("the scene is empty")?;
    scene.choose_lights(&args.lights, 1);
    if let Some((eye, target)) = args.camera {
        scene.look_from(eye, target);
    }
    Ok(scene)
}

struct Row {
    scene: String,
    light: usize,
    method: String,
    texels: u64,
    counts: Counts,
    depth: DepthError,
}

fn heat_map(path: &Path, g: &GBuffer, light: Vec3, truth: &[Truth], method: &[f32]) -> Result<(), String> {
    let mut img = image::RgbImage::new(g.width, g.height);
    for (i, px) in img.pixels_mut().enumerate() {
        let grey = match g.surface(i) {
            Some((p, n)) => 40.0 + 150.0 * n.dot((light - p).normalize()).max(0.0),
            None => 15.0,
        } as u8;
        let shadowed = method[i] < 0.5;
        *px = match truth[i] {
            Truth::Lit if shadowed => image::Rgb([230, 30, 30]),
            Truth::Shadowed if !shadowed => image::Rgb([40, 90, 255]),
            Truth::Shadowed => image::Rgb([grey / 3, grey / 3, grey / 3]),
            _ => image::Rgb([grey, grey, grey]),
        };
    }
    img.save(path)
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

fn visibility_png(
    path: &Path,
    g: &GBuffer,
    truth: &[Truth],
    vis: impl Fn(usize) -> bool,
) -> Result<(), String> {
    let bytes: Vec<u8> = (0..truth.len())
        .map(|i| match truth[i] {
            Truth::Untested => 128,
            _ if vis(i) => 255,
            _ => 0,
        })
        .collect();
    image::save_buffer(path, &bytes, g.width, g.height, image::ColorType::L8)
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

fn exr(path: &Path, g: &GBuffer, data: &[[f32; 4]]) -> Result<(), String> {
    let flat: Vec<f32> = data.iter().flatten().copied().collect();
    let img = image::Rgba32FImage::from_raw(g.width, g.height, flat).ok_or("G-buffer size mismatch")?;
    image::DynamicImage::ImageRgba32F(img)
        .save(path)
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

fn run(args: &Args) -> Result<String, Box<dyn std::error::Error>> {
    let ctx = GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES)?;
    let (device, queue) = (&ctx.device, &ctx.queue);
    eprintln!("adapter: {}", ctx.describe());
    std::fs::create_dir_all(&args.out_dir)?;
    let mut harness = Harness::new(device);
    harness.coverage = args.coverage;
    harness.guard = args.guard;
    harness.axis = args.axis;
    harness.light_radius = args.light_radius;
    harness.test = args.test;
    harness.engine_cube = true;
    harness.atlas16 = true;
    let mut soft_rows: Vec<String> = Vec::new();
    let mut rows: Vec<Row> = Vec::new();
    let mut tags_used: std::collections::HashSet<String> = std::collections::HashSet::new();
    for spec in &args.scenes {
        let scene = load_scene(spec, args)?;
        // File names: the built-in scene's name, or the file's stem.
        let stem = match spec.strip_prefix("builtin:") {
            Some(name) => name.to_string(),
            None => Path::new(spec)
                .file_stem()
                .map_or("scene".into(), |s| s.to_string_lossy().into_owned()),
        };
        let base: String = stem
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        // Two files with one stem must not overwrite each other's outputs.
        let mut tag = base.clone();
        let mut k = 2;
        while !tags_used.insert(tag.clone()) {
            tag = format!("{base}_{k}");
            k += 1;
        }
        let (g, measurements) = harness.measure(
            device,
            queue,
            &scene,
            args.width,
            args.height,
            args.tile,
            &args.matches,
        )?;
        for m in &measurements {
            let mode = if m.equal_memory { "memory" } else { "density" };
            for (li, r) in m.lights.iter().enumerate() {
                let methods = [("dp", &r.paraboloid), ("cube", &r.cube)]
                    .into_iter()
                    .chain(r.engine_cube.as_ref().map(|e| ("cubehw", e)))
                    .chain(r.engine_default.as_ref().map(|e| ("engine", e)))
                    .chain(r.paraboloid16.as_ref().map(|p| ("dp16", p)));
                for (kind, method) in methods {
                    // The paraboloid does not change with the match: one row for it.
                    if kind.starts_with("dp") && !std::ptr::eq(m, &measurements[0]) {
                        continue;
                    }
                    rows.push(Row {
                        scene: spec.clone(),
                        light: li,
                        method: method.label.clone(),
                        texels: method.texels,
                        counts: method.counts,
                        depth: method.depth,
                    });
                    let path = args.out_dir.join(format!("{tag}_light{li}_{kind}_{mode}.png"));
                    heat_map(&path, &g, r.light.frame.position, &r.truth, &method.visibility)?;
                }
            }
            for (li, r) in m.lights.iter().enumerate() {
                let Some(soft) = &r.soft else { continue };
                for (label, method, metrics) in [
                    (&r.paraboloid.label, "dp", &soft.paraboloid),
                    (&r.cube.label, "cube", &soft.cube),
                ] {
                    if method == "dp" && !std::ptr::eq(m, &measurements[0]) {
                        continue;
                    }
                    let opt = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.4}"));
                    soft_rows.push(format!(
                        "| {spec} | {li} | {label} | {:.2} | {:.4} | {:.4} | {:.4} | {} | {} | {} / {} | {} | {} |",
                        soft.light_radius,
                        metrics.mean,
                        metrics.p95,
                        metrics.penumbra,
                        opt(metrics.seam_band),
                        opt(metrics.interior),
                        metrics.penumbra_pixels,
                        metrics.tested,
                        opt(metrics.umbra_signed),
                        opt(metrics.lit_signed)
                    ));
                }
            }
            if let Some(dir) = &args.dump {
                let d = dir.join(format!("{tag}_{mode}"));
                std::fs::create_dir_all(&d)?;
                exr(&d.join("position.exr"), &g, &g.position)?;
                exr(&d.join("normal.exr"), &g, &g.normal)?;
                let mut lights_json = Vec::new();
                for (li, r) in m.lights.iter().enumerate() {
                    let t = &r.truth;
                    visibility_png(&d.join(format!("visibility_dp_{li}.png")), &g, t, |i| {
                        r.paraboloid.visibility[i] >= 0.5
                    })?;
                    visibility_png(&d.join(format!("visibility_cube_{li}.png")), &g, t, |i| {
                        r.cube.visibility[i] >= 0.5
                    })?;
                    visibility_png(&d.join(format!("visibility_truth_{li}.png")), &g, t, |i| {
                        t[i] == Truth::Lit
                    })?;
                    let (p, q) = (r.light.frame.position, r.light.frame.orientation);
                    lights_json.push(format!(
                        r#"{{"position":[{},{},{}],"range":{},"orientation":[{},{},{},{}]}}"#,
                        p.x, p.y, p.z, r.light.range, q.x, q.y, q.z, q.w
                    ));
                }
                std::fs::write(d.join("lights.json"), format!("[{}]\n", lights_json.join(",")))?;
                let summary: Vec<String> = m
                    .lights
                    .iter()
                    .enumerate()
                    .flat_map(|(li, r)| {
                        [&r.paraboloid, &r.cube]
                            .into_iter()
                            .chain(&r.engine_cube)
                            .chain(&r.engine_default)
                            .chain(&r.paraboloid16)
                            .map(move |method| (li, method))
                    })
                    .map(|(li, method)| {
                        json_row(&Row {
                            scene: spec.clone(),
                            light: li,
                            method: method.label.clone(),
                            texels: method.texels,
                            counts: method.counts,
                            depth: method.depth,
                        })
                    })
                    .collect();
                std::fs::write(d.join("summary.json"), format!("[{}]\n", summary.join(",\n")))?;
            }
        }
    }
    let mut out = table(&rows);
    if !soft_rows.is_empty() {
        out += &format!(
            "\nSoft shadows ({} taps, truth of {}² rays a pixel): absolute visibility error; the last two columns are the mean signed error (lookup − truth) over the truth's umbra (light that leaks in) and its lit pixels (darkness on them)\n\n\
             | scene | light | method | light radius m | mean | p95 | penumbra mean | seam band penumbra | interior penumbra | penumbra / tested pixels | umbra, signed | lit, signed |\n\
             |---|---:|---|---:|---:|---:|---:|---:|---:|---|---:|---:|\n{}\n",
            dpsm_bench::accuracy::SOFT_TAPS,
            dpsm_bench::accuracy::SOFT_RAYS,
            soft_rows.join("\n")
        );
    }
    Ok(out)
}

fn json_row(r: &Row) -> String {
    let c = &r.counts;
    format!(
        r#"{{"scene":{},"light":{},"method":{},"texels":{},"tested":{},"band_tested":{},"misclassified_pct":{:.4},"false_shadow_pct":{:.4},"false_light_pct":{:.4},"seam_band_pct":{:.4},"interior_pct":{:.4},"depth_error_p50":{:.4},"depth_error_p99":{:.4},"depth_error_max":{:.4},"depth_texels":{},"depth_missing":{},"depth_spurious":{}}}"#,
        json_string(&r.scene),
        r.light,
        json_string(&r.method),
        r.texels,
        c.tested,
        c.band_tested,
        c.misclassified(),
        Counts::percent(c.false_shadow, c.tested),
        Counts::percent(c.false_light, c.tested),
        c.band(),
        c.interior(),
        r.depth.p50,
        r.depth.p99,
        r.depth.max,
        r.depth.texels,
        r.depth.missing,
        r.depth.spurious
    )
}

/// `s` as a JSON string literal.
fn json_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out += "\\\"",
            '\\' => out += "\\\\",
            c if (c as u32) < 0x20 => out += &format!("\\u{:04x}", c as u32),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| scene | light | method | texels | misclassified % | false shadow % | false light % | seam band % | interior % | depth error p50 / p99 / max (footprints) | missing / spurious texels % |"
    );
    let _ = writeln!(s, "|---|---:|---|---:|---:|---:|---:|---:|---:|---|---|");
    for r in rows {
        let c = &r.counts;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {} | {:.3} | {:.2} / {:.2} / {:.2} | {:.2} / {:.2} |",
            r.scene,
            r.light,
            r.method,
            r.texels,
            c.misclassified(),
            Counts::percent(c.false_shadow, c.tested),
            Counts::percent(c.false_light, c.tested),
            // No pixel in the band is a different fact from no error in it.
            if c.band_tested == 0 { "—".to_string() } else { format!("{:.3}", c.band()) },
            c.interior(),
            r.depth.p50,
            r.depth.p99,
            r.depth.max,
            r.depth.missing_pct(),
            r.depth.spurious_pct()
        );
    }
    s
}

/// `--spots`: each scene's spot lights, the paraboloid spot against the perspective spot map
/// of the same side, one table row per spot, and their heat maps.
fn run_spots(args: &Args) -> Result<String, Box<dyn std::error::Error>> {
    let ctx = GpuContext::new_headless(ShadowMaps::REQUIRED_FEATURES)?;
    let (device, queue) = (&ctx.device, &ctx.queue);
    eprintln!("adapter: {}", ctx.describe());
    std::fs::create_dir_all(&args.out_dir)?;
    let mut harness = Harness::new(device);
    harness.coverage = args.coverage;
    harness.guard = args.guard;
    harness.test = args.test;
    let mut out = String::new();
    writeln!(
        out,
        "| scene | spot | cone | tested px | paraboloid spot M={m} | perspective spot N={m} | paraboloid / perspective |",
        m = args.tile
    )?;
    writeln!(out, "|---|---:|---:|---:|---:|---:|---:|")?;
    let (mut dp_wrong, mut persp_wrong, mut tested) = (0u64, 0u64, 0u64);
    for spec in &args.scenes {
        let scene = load_scene(spec, args)?;
        let (g, spots) =
            harness.measure_spots(device, queue, &scene, (args.width, args.height), args.tile)?;
        let tag: String = spec
            .trim_start_matches("builtin:")
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        for (i, r) in spots.iter().enumerate() {
            let degrees = match r.light.kind {
                dpsm::LightKind::Spot { outer_angle } => outer_angle.to_degrees(),
                dpsm::LightKind::Point => 360.0,
            };
            let (dp, persp) = (r.paraboloid.counts, r.perspective.counts);
            let cell = |c: Counts| {
                format!(
                    "{:.3} % ({:.3} / {:.3})",
                    c.misclassified(),
                    Counts::percent(c.false_shadow, c.tested),
                    Counts::percent(c.false_light, c.tested)
                )
            };
            let ratio = if persp.wrong == 0 {
                "—".to_string()
            } else {
                format!("{:.2}", dp.wrong as f64 / persp.wrong as f64)
            };
            writeln!(
                out,
                "| {spec} | {i} | {degrees:.0}° | {} | {} | {} | {ratio} |",
                dp.tested,
                cell(dp),
                cell(persp)
            )?;
            dp_wrong += dp.wrong;
            persp_wrong += persp.wrong;
            tested += dp.tested;
            for (kind, method) in [("dp", &r.paraboloid), ("persp", &r.perspective)] {
                let path = args.out_dir.join(format!("{tag}_spot{i}_{kind}.png"));
                heat_map(&path, &g, r.light.frame.position, &r.truth, &method.visibility)?;
            }
        }
    }
    writeln!(
        out,
        "\nPooled: paraboloid {:.3} %, perspective {:.3} % of {tested} pixels ({:.2}×). Cells: misclassified (false shadow / false light), % of the pixels in the cone. Heat maps in {}.",
        Counts::percent(dp_wrong, tested),
        Counts::percent(persp_wrong, tested),
        dp_wrong as f64 / persp_wrong.max(1) as f64,
        args.out_dir.display()
    )?;
    Ok(out)
}

fn main() -> ExitCode {
    cli::main(USAGE, parse, |a| if a.spots { run_spots(&a) } else { run(&a) })
}
