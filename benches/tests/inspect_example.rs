//! The `inspect` example: CPU-only loading, exit status 0 usable / 1 unusable / 2 bad flags.

mod common;

use std::process::Command;

fn inspect(args: &[&str]) -> std::process::Output {
    Command::new(common::example_binary("inspect"))
        .args(args)
        .output()
        .expect("run inspect")
}

#[test]
fn exit_status_follows_the_file() {
    let dir = std::env::temp_dir().join(format!("dpsm-inspect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let broken = dir.join("broken.gltf");
    std::fs::write(&broken, "{ not json").unwrap();
    let o = inspect(&[broken.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("broken.gltf"));
    for bad in [
        &[][..],
        &["--frobnicate"],
        &["a.gltf", "b.gltf"],
        &["--scene-index", "x", "a.gltf"],
    ] {
        assert_eq!(inspect(bad).status.code(), Some(2), "{bad:?}");
    }
    if let Some(lantern) = dpsm_bench::assets::shared_gltf("Lantern/Lantern.gltf") {
        let o = inspect(&[lantern.to_str().unwrap()]);
        let out = String::from_utf8_lossy(&o.stdout);
        assert_eq!(o.status.code(), Some(0), "{out}");
        assert!(
            out.contains("triangles: 5394") && out.contains("warning:"),
            "{out}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
