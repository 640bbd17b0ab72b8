//! The `reflections` example runs headless: the comparison picture and the probe levels come
//! out with the sizes the flags ask for, bad flags exit 2, and a glTF scene works.

mod common;

use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(common::example_binary("reflections"))
        .args(args)
        .env(
            "XDG_RUNTIME_DIR",
            std::env::var("XDG_RUNTIME_DIR").unwrap_or_else(|_| "/tmp".into()),
        )
        .output()
        .expect("run the reflections example")
}

fn temp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("dpsm-reflections-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn compare_writes_three_renders_side_by_side_and_the_levels() {
    let out = temp("compare.png");
    let levels = temp("levels.png");
    let o = run(&[
        "--compare",
        "--tile",
        "32",
        "--size",
        "160x90",
        "--runs",
        "1",
        "--out",
        out.to_str().unwrap(),
        "--probe-out",
        levels.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let picture = image::open(&out).unwrap();
    assert_eq!(
        (picture.width(), picture.height()),
        (480, 90),
        "paraboloid | cube | difference"
    );
    // A 32-texel probe has levels 32, 16, 8: three rows of two 32² tiles.
    let strip = image::open(&levels).unwrap();
    assert_eq!((strip.width(), strip.height()), (64, 96));
    let exact = stdout.contains("| dual paraboloid (exact) | 2 × 32² |");
    assert!(
        exact || stdout.contains("| dual paraboloid (raster) | 2 × 32² |"),
        "{stdout}"
    );
    assert!(stdout.contains("| cube | 6 × 18² |"), "{stdout}");
    // Passes of 14 draws (the mirror is left out of its own probe): two hemispheres, each
    // with a winner pass before its shading where the capture is exact, against six faces.
    let paraboloid = if exact { "| 4 | 56 |" } else { "| 2 | 28 |" };
    assert!(
        stdout.contains(paraboloid) && stdout.contains("| 6 | 84 |"),
        "{stdout}"
    );
    // The paraboloid picture is a render: not one flat colour.
    let rgb = picture.to_rgb8();
    let first = rgb.get_pixel(0, 0);
    assert!(rgb.pixels().take(160 * 90).any(|p| p != first));
}

#[test]
fn bad_flags_exit_2() {
    for args in [
        &["--tile", "4"][..],
        &["--probe", "1,2"],
        &["--size", "0x5"],
        &["--runs", "0"],
        &["--frobnicate"],
        &["--out"],
    ] {
        let o = run(args);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(String::from_utf8_lossy(&o.stderr).contains("usage: reflections"));
    }
}

#[test]
fn a_gltf_scene_gets_the_spheres() {
    let Some(path) = dpsm_bench::assets::shared_gltf("Duck/Duck.gltf") else {
        return;
    };
    let out = temp("duck.png");
    let o = run(&[
        "--scene",
        path.to_str().unwrap(),
        "--tile",
        "32",
        "--size",
        "96x64",
        "--runs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(image::open(&out).unwrap().width(), 96);
}
