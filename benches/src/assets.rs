//! Where the shared assets are: the glTF files beside the checkout that tests and programs
//! read (they are never copied into the repository).

/// `shared/assets/gltf/REL` beside the checkout (two levels above `benches/`, where the
/// workspace's tests find the assets they read and never copy), or `None`, having said on
/// stderr that the caller skips, where the shared assets are absent.
pub fn shared_gltf(rel: &str) -> Option<std::path::PathBuf> {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/assets/gltf")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "skipped: {} is absent (the shared assets are not beside this checkout)",
            p.display()
        );
        None
    }
}
