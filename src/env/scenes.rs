//! The scene registry: each built-in scene described once, by the env file
//! that runs it (its `SCENE` constant). The command line's `--scene` names
//! and help, config validation, the env factory ([`crate::env::Scenario::env`]),
//! the scores, the pictures' titles, the one-hot controller's directions and
//! Python's Gymnasium ids all read [`SCENES`].
//!
//! Adding a scene: its data struct (a [`Scene`] variant, with its checks) in
//! `sim/scene.rs`, its file under `scenes/`, and an env file under `env/`
//! whose `SCENE` joins [`SCENES`].

pub use super::scene_entry::{EpisodeSummary, SceneEntry, plural};
use crate::sim::scene::{Scene, SceneError};

/// Every built-in scene, in the order help texts list them.
pub const SCENES: [&SceneEntry; 4] = [
    &super::maze::SCENE,
    &super::gather::SCENE,
    &super::flagrun::SCENE,
    &super::walk::SCENE,
];

/// The entry of `scene`'s kind.
pub fn of(scene: &Scene) -> &'static SceneEntry {
    let kind = scene.kind();
    SCENES
        .iter()
        .find(|e| e.kind == kind)
        .expect("every Scene variant has an entry")
}

/// The built-in scene called `name`.
pub fn named(name: &str) -> Option<&'static SceneEntry> {
    SCENES.iter().copied().find(|e| e.name == name)
}

/// The built-in names, as help and errors list them: "maze, gather, ...".
pub fn names() -> String {
    SCENES.map(|e| e.name).join(", ")
}

/// The text of the scene `name_or_path` names, and the file's name for
/// errors: a built-in scene's embedded file, or the file at the path.
pub fn text(name_or_path: &str) -> Result<(String, String), SceneError> {
    if let Some(e) = named(name_or_path) {
        return Ok((e.text.to_string(), e.file.to_string()));
    }
    let text = std::fs::read_to_string(name_or_path).map_err(|cause| SceneError::Io {
        file: name_or_path.to_string(),
        cause,
    })?;
    Ok((text, name_or_path.to_string()))
}

/// A built-in scene or a scene file, parsed and checked.
pub fn load(name_or_path: &str) -> Result<Scene, SceneError> {
    let (text, file) = text(name_or_path)?;
    parse(&text, &file)
}

/// A scene file's text, parsed as the kind it declares and checked; `file`
/// names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Scene, SceneError> {
    let kind = Scene::declared_kind(text, file)?;
    let Some(entry) = SCENES.iter().find(|e| e.kind == kind) else {
        let kinds = SCENES.map(|e| e.kind).join(", ");
        return Err(SceneError::Invalid {
            file: file.to_string(),
            field: "kind".into(),
            message: format!("unknown scene kind '{kind}' (one of {kinds})"),
        });
    };
    let scene = (entry.parse)(text).map_err(|e| SceneError::Parse {
        file: file.to_string(),
        message: e.to_string(),
    })?;
    scene.validate(file)?;
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_entry_is_its_own_kind_and_loads_by_name() {
        for e in SCENES {
            let scene = load(e.name).unwrap();
            assert_eq!(scene.kind(), e.kind, "{}", e.name);
            assert!(std::ptr::eq(of(&scene), e), "{}", e.name);
            assert!(e.file.starts_with("scenes/") && e.gym_id.starts_with("shes/"));
        }
        let mut names: Vec<&str> = SCENES.map(|e| e.name).to_vec();
        names.dedup();
        assert_eq!(names.len(), SCENES.len(), "one name each");
        assert_eq!(names.join(", "), super::names());
    }

    #[test]
    fn an_unknown_kind_lists_the_known_ones() {
        let e = parse("kind = \"swamp\"\n", "my.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.toml") && e.contains("kind"), "{e}");
        for k in SCENES.map(|e| e.kind) {
            assert!(e.contains(k), "{e}");
        }
    }
}
