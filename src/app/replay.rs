//! A 3D replay of an episode as one self-contained HTML file: the recorded
//! link poses, the robot's collision shapes and the scene's objects as
//! JSON, played by a small hand-written WebGL viewer (`replay.html`).
//!
//! Why hand-written WebGL and not a library from npm: the viewer draws
//! spheres, cylinders and boxes with one light and a planar shadow, in
//! about 500 lines. three.js 0.187 from npm ships its WebGL build as
//! `three.module.js` + `three.core.js`, 2.1 MB unminified, which every file
//! would carry and we would have to keep up to date. The file works
//! offline and holds no network reference.
//!
//! The poses come from [`super::episode::Filmed`], the env wrapper that
//! records them, so any driver of an env can be filmed.

use serde_json::{Value, json};

use super::episode::EpisodeRecord;
use crate::sim::robot::Shape;

/// The viewer, with `/*EPISODE*/` where the episode's JSON goes and
/// `<!--TITLE-->` for the page title.
const VIEWER: &str = include_str!("replay.html");

/// The replay page of `record`.
pub fn html(record: &EpisodeRecord) -> String {
    // Inside <script>, "</" could close the element: JSON allows "<\/".
    let data = episode_json(record).to_string().replace("</", "<\\/");
    VIEWER
        .replacen(
            "<!--TITLE-->",
            &crate::train::chart::escape(&record.title),
            1,
        )
        .replacen("/*EPISODE*/", &data, 1)
}

/// Rounds to 4 decimals (0.1 mm) so the JSON stays short.
fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

fn xy(p: [f64; 2]) -> Value {
    json!([r4(p[0]), r4(p[1])])
}

/// The episode as the viewer reads it (documented in `replay.html`).
fn episode_json(record: &EpisodeRecord) -> Value {
    let film = &record.film;
    let shapes: Vec<Value> = film.shapes.iter().map(shape_json).collect();
    let mut bytes = Vec::with_capacity(film.poses.len() * 28);
    for pose in &film.poses {
        for v in pose.position.iter().chain(&pose.rotation) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let mut total = 0.0;
    let returns: Vec<Value> = std::iter::once(0.0)
        .chain(film.rewards.iter().map(|r| {
            total += r;
            total
        }))
        .map(|x| json!((x * 1e3).round() / 1e3))
        .collect();
    json!({
        "format": "shes-replay",
        "version": 1,
        "title": record.title,
        "steps": record.steps,
        "frames": film.frames(),
        "step_seconds": film.step_seconds,
        "links": film.links,
        "shapes": shapes,
        "poses": base64(&bytes),
        "returns": returns,
        "walls": record.walls.iter().map(|w| {
            let (c, h) = (w.center, w.half_extents);
            json!([r4(c[0]), r4(c[1]), r4(c[2]), r4(h[0]), r4(h[1]), r4(h[2])])
        }).collect::<Vec<_>>(),
        "objects": record.objects.iter().map(|o| json!({
            "at": xy(o.position),
            "apple": o.apple,
            "eaten_at": o.eaten_at,
        })).collect::<Vec<_>>(),
        "goals": record.goals.iter().map(|g| json!({
            "step": g.step,
            "from": xy(g.from),
            "target": xy(g.target),
        })).collect::<Vec<_>>(),
        "targets": film.targets.iter().map(|(frame, t)| json!({
            "frame": frame,
            "at": t.iter().map(|&p| xy(p)).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "target_radius": record.target_radius,
    })
}

fn shape_json((link, shape): &(usize, Shape)) -> Value {
    let v = |v: &nalgebra::Vector3<f64>| json!([r4(v.x), r4(v.y), r4(v.z)]);
    match shape {
        Shape::Sphere { center, radius } => {
            json!({"link": link, "sphere": {"center": v(center), "radius": r4(*radius)}})
        }
        Shape::Capsule { a, b, radius } => {
            json!({"link": link, "capsule": {"a": v(a), "b": v(b), "radius": r4(*radius)}})
        }
        Shape::Box { pose, half_extents } => {
            let q = pose.rotation;
            json!({"link": link, "box": {
                "center": v(&pose.translation.vector),
                "rotation": [q.i, q.j, q.k, q.w],
                "half_extents": v(half_extents),
            }})
        }
    }
}

/// Standard base64 with padding (RFC 4648), for the binary poses.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::episode::{self, Film, Filmed};
    use crate::env::{Env, Mode, Scenario};
    use crate::sim::robot::RobotModel;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (raw, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(raw.as_bytes()), coded);
        }
    }

    #[test]
    fn a_filmed_episode_has_a_frame_per_step_and_one_at_reset() {
        let robot = RobotModel::ant().unwrap();
        let scenario = Scenario::new(crate::env::scenes::load("flagrun").unwrap(), robot.clone());
        let mut env = Filmed::new(
            scenario.env(Mode::Evaluation),
            Film::new(&robot, &scenario.physics),
        );
        env.reset(3);
        let (torso, _) = env.torso_pose();
        for _ in 0..4 {
            env.step(&[0.5; 8]);
        }
        let film = env.take();
        assert_eq!(film.frames(), 5);
        assert_eq!(film.rewards.len(), 4);
        assert_eq!(film.poses.len(), 5 * robot.links.len());
        assert_eq!(
            film.poses[0].position.map(f64::from),
            torso.map(|x| x as f32 as f64)
        );
        let (torso, _) = env.torso_pose();
        let last = film.poses[4 * robot.links.len()];
        assert_eq!(last.position.map(f64::from), torso.map(|x| x as f32 as f64));
        assert_eq!(film.targets[0].0, 0, "the first flag shows from reset");
        assert!((film.step_seconds - 0.1).abs() < 1e-12);
        let capsules = robot.links.iter().flat_map(|l| &l.shapes).count();
        assert_eq!(film.shapes.len(), capsules);
    }

    #[test]
    fn the_page_embeds_the_episode_and_references_nothing_online() {
        let robot = RobotModel::ant().unwrap();
        let scenario = Scenario::new(crate::env::scenes::load("gather").unwrap(), robot);
        let controls = vec![vec![0.3; 8]; 10];
        let record = episode::record_episode(
            &scenario,
            1,
            Mode::Evaluation,
            episode::open_loop(&controls),
        );
        let page = html(&record);
        assert!(page.starts_with("<!doctype html>"));
        assert!(!page.contains("/*EPISODE*/") && !page.contains("<!--TITLE-->"));
        assert!(!page.contains("http://") && !page.contains("https://"));
        let start = page.find("application/json\">").unwrap() + 18;
        let end = start + page[start..].find("</script>").unwrap();
        let data: Value = serde_json::from_str(&page[start..end]).unwrap();
        let frames = record.steps as usize + 1;
        assert_eq!(data["frames"], frames);
        assert_eq!(data["returns"].as_array().unwrap().len(), frames);
        let poses = data["poses"].as_str().unwrap().len();
        assert_eq!(poses, (frames * record.film.links * 28).div_ceil(3) * 4);
        assert_eq!(
            data["objects"].as_array().unwrap().len(),
            record.objects.len()
        );
    }
}
