//! The shipped worlds (`worlds/*.toml`), built into the binary: a world argument that is
//! not a file but names one of them (`standard`, `standard.toml` or `worlds/standard.toml`)
//! loads the built-in copy, so the main job runs from any folder.

use std::path::Path;

use bliss_planner::{World, WorldError};

/// (name, TOML text) of every shipped world, by name.
pub const BUNDLED_WORLDS: &[(&str, &str)] = &[
    ("clutter", include_str!("../../worlds/clutter.toml")),
    ("corridor", include_str!("../../worlds/corridor.toml")),
    ("dunes", include_str!("../../worlds/dunes.toml")),
    ("enceladus", include_str!("../../worlds/enceladus.toml")),
    ("entrapped", include_str!("../../worlds/entrapped.toml")),
    ("gap", include_str!("../../worlds/gap.toml")),
    ("lunar", include_str!("../../worlds/lunar.toml")),
    ("narrow", include_str!("../../worlds/narrow.toml")),
    ("random-01", include_str!("../../worlds/random-01.toml")),
    ("random-02", include_str!("../../worlds/random-02.toml")),
    ("random-03", include_str!("../../worlds/random-03.toml")),
    ("random-04", include_str!("../../worlds/random-04.toml")),
    ("random-05", include_str!("../../worlds/random-05.toml")),
    ("random-06", include_str!("../../worlds/random-06.toml")),
    ("random-07", include_str!("../../worlds/random-07.toml")),
    ("random-08", include_str!("../../worlds/random-08.toml")),
    ("random-09", include_str!("../../worlds/random-09.toml")),
    ("random-10", include_str!("../../worlds/random-10.toml")),
    ("snowfield", include_str!("../../worlds/snowfield.toml")),
    ("standard", include_str!("../../worlds/standard.toml")),
    ("tunnel", include_str!("../../worlds/tunnel.toml")),
];

/// The built-in world `name` refers to, if any: its bare name, with `.toml`, or under
/// `worlds/`.
pub fn bundled_world_text(name: &str) -> Option<(&'static str, &'static str)> {
    let p = Path::new(name);
    let stem = match (
        p.parent().and_then(|d| d.to_str()),
        p.extension().and_then(|e| e.to_str()),
    ) {
        (Some("") | Some("worlds") | None, Some("toml") | None) => p.file_stem()?.to_str()?,
        _ => return None,
    };
    BUNDLED_WORLDS.iter().copied().find(|(n, _)| *n == stem)
}

/// Where a world came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorldSource {
    File,
    /// The built-in copy of a shipped world (no such file here).
    Bundled,
}

/// Loads the world file at `path`, or, when there is no such file and the path names a
/// shipped world, its built-in copy.
pub fn load_world(path: &Path) -> Result<(World, WorldSource), WorldError> {
    if !path.exists() {
        if let Some((name, text)) = path.to_str().and_then(bundled_world_text) {
            let w = World::from_toml_str(text, &format!("<bundled worlds/{name}.toml>"))?;
            return Ok((w, WorldSource::Bundled));
        }
    }
    World::load(path).map(|w| (w, WorldSource::File))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_world_is_built_in_and_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../worlds");
        let mut files: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok()?.file_name().to_str()?.strip_suffix(".toml").map(String::from))
            .collect();
        files.sort();
        let built_in: Vec<&str> = BUNDLED_WORLDS.iter().map(|(n, _)| *n).collect();
        assert_eq!(built_in, files, "worlds/ and the built-in list differ");
        for (name, text) in BUNDLED_WORLDS {
            let from_file = World::load(dir.join(format!("{name}.toml"))).unwrap();
            let built = World::from_toml_str(text, name).unwrap();
            assert_eq!(built.to_toml(), from_file.to_toml(), "{name}");
        }
    }

    #[test]
    fn a_missing_file_that_names_a_shipped_world_loads_the_built_in_copy() {
        for arg in ["standard", "standard.toml", "worlds/standard.toml"] {
            let (w, source) = load_world(Path::new(arg)).unwrap();
            assert_eq!((w.name.as_str(), source), ("standard", WorldSource::Bundled), "{arg}");
        }
        assert!(bundled_world_text("elsewhere/standard.toml").is_none());
        assert!(bundled_world_text("nosuch").is_none());
        let e = load_world(Path::new("/no/such/world.toml")).unwrap_err();
        assert!(e.to_string().contains("/no/such/world.toml"), "{e}");
        // A file of that name wins over the built-in copy.
        let dir = std::env::temp_dir().join(format!("bliss-worlds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let own = dir.join("standard.toml");
        std::fs::write(&own, BUNDLED_WORLDS.iter().find(|(n, _)| *n == "narrow").unwrap().1).unwrap();
        let (w, source) = load_world(&own).unwrap();
        assert_eq!((w.name.as_str(), source), ("narrow", WorldSource::File));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
