//! Scene files: the reference file states the defaults, every example resolves, and what a
//! scene asks for decides what is compiled in (gradients, sample counts, hit feedback).

use std::path::Path;

use frameless::frameless::reconstruct::Filter;
use frameless::scene::{Motion, Scene, SceneSettings};

fn example(name: &str) -> Scene {
    Scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes").join(name)).unwrap()
}

#[test]
fn the_reference_scene_states_the_declared_defaults() {
    // The file is what the declarations make of the defaults (`frameless keys`), to the byte.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes/reference.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text == SceneSettings::default().reference_toml(), "examples/scenes/reference.toml is not what the declarations make: regenerate it with `frameless keys > examples/scenes/reference.toml`");
    // Key by key: it sets exactly the keys that have a default, to it.
    let file: toml::Table = text.parse().unwrap();
    for key in SceneSettings::default().keys() {
        let (section, name) = key.name.split_once('.').unwrap();
        assert_eq!(file.get(section).and_then(|t| t.get(name)), key.toml.as_ref(), "reference.toml: {}", key.name);
    }
    let written = example("reference.toml").resolve().unwrap();
    let defaults = Scene::default().resolve().unwrap();
    assert_eq!(format!("{:?}", written.settings), format!("{:?}", defaults.settings));
    assert_eq!(written.camera, defaults.camera);
    assert_eq!(written.motion, Motion::Static);
    assert_eq!((&written.run, written.tf.as_str()), (&defaults.run, defaults.tf.as_str()));
}

#[test]
fn a_layer_replaces_only_the_keys_it_sets() {
    let mut base = Scene::default();
    base.sampler.ratio = Some(0.5);
    base.sampler.leaves = Some(1024);
    let mut over = Scene::default();
    over.sampler.leaves = Some(16);
    over.sampler.depth = Some(4);
    base.overlay(&over);
    assert_eq!((base.sampler.ratio, base.sampler.leaves, base.sampler.depth, base.sampler.seed), (Some(0.5), Some(16), Some(4), None));
    let settings = base.settings().unwrap();
    assert_eq!((settings.sampler.ratio, settings.sampler.leaves, settings.sampler.depth), (0.5, 16, 4));
    assert_eq!(settings.sampler.seed, SceneSettings::default().sampler.seed, "a key no layer sets keeps its declared default");
    // NaN reaches the key's check, which names the key.
    base.sampler.temporal = Some(f32::NAN);
    assert!(base.settings().unwrap_err().to_string().contains("sampler.temporal"));
}

#[test]
fn every_example_scene_resolves() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/scenes");
    let mut count = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
            scene.resolve().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            count += 1;
        }
    }
    assert!(count >= 4);
}

#[test]
fn a_scene_compiles_in_only_the_effects_it_names() {
    let plain = Scene::default().resolve().unwrap().settings;
    assert!(!plain.wants_gradients() && !plain.wants_sample_counts() && !plain.wants_leaf_map() && !plain.raycast.shading);
    assert_eq!(plain.sampler.depth, 1);
    let dayal = example("dayal-antialiasing.toml").resolve().unwrap().settings;
    assert!(dayal.wants_gradients() && dayal.wants_sample_counts() && dayal.wants_leaf_map());
    assert!(matches!(dayal.reconstruction.filter, Filter::Dayal { .. }));
    assert_eq!(dayal.sampler.depth, 8);
    let age = example("rotating-bucky-age.toml").resolve().unwrap();
    assert!(!age.settings.wants_gradients() && !age.settings.wants_sample_counts() && age.settings.wants_hit_feedback());
    assert_eq!(age.settings.stages(), ["sample", "leaf_map", "reconstruct", "hit", "assess", "sort", "condition", "split_merge"]);
    assert!(matches!(age.motion, Motion::Rotate(d, _) if d == 1.0));
    // Without the hit-check score and the hit filter, no hit feedback.
    let mut variance = Scene::default();
    variance.sampler.score = Some(frameless::data::settings::ScoreMode::Variance);
    assert!(!variance.resolve().unwrap().settings.wants_hit_feedback());
    // The temporal score needs the gradients stage, and only it.
    let mut temporal = Scene::default();
    temporal.sampler.temporal = Some(2.0);
    let temporal = temporal.resolve().unwrap().settings;
    assert!(temporal.wants_gradients() && !temporal.wants_sample_counts() && !temporal.wants_leaf_map());
    assert_eq!(temporal.stages(), ["sample", "gradients", "reconstruct", "assess", "sort", "condition", "split_merge"]);
}

#[test]
fn a_scene_written_out_reads_back_the_same() {
    let defaults = SceneSettings::default();
    let text = toml::to_string(&defaults).unwrap();
    assert_eq!(Scene::parse(&text).unwrap().settings().unwrap(), defaults, "{text}");
    for motion in ["rotate:45/s", "rotate:30/s@1,0,0", "shift:0.2,0/s", "jump:0.2,0.1@0.5", "rotate:2.5", "rotate:1@1,0,0", "shift:0.01,-0.02", "sudden_shift:0.2,0@40", "gradual_shift:0.2,0@40+20", "zoom:0.99", "sway:0.1,0.05@200", "static"] {
        assert_eq!(Motion::parse(motion).unwrap().to_string(), motion);
    }
}

#[test]
fn bad_keys_are_named() {
    for (text, key) in [
        ("[image]\nwidth = -3\n", "width"),
        ("[raycast]\njitter = 0.9\n", "raycast.jitter"),
        ("[sampler]\ndistribution = \"spiral\"\n", "sampler.distribution"),
        ("[sampler]\njitter = 0.1\n", "jitter"),
        ("[volume]\ndims = \"4x4x4\"\n", "volume.dtype"),
        ("[camera]\neye = [0.0, 0.0, 1.0]\n", "camera.target"),
        ("[sampler]\nmin_area = 0\n", "sampler.min_area"),
        ("[sampler]\nhit_states = \"forever\"\n", "sampler.hit_states"),
        ("[sampler]\nhit_test = \"opacity\"\n", "sampler.hit_test"),
        ("[sampler]\ntemporal = -1.0\n", "sampler.temporal"),
        ("[sampler]\ndistribution = \"random\"\ntemporal = 1.0\n", "sampler.temporal"),
        ("[filter]\nname = \"gauss\"\ngauss_sigma = 0.0\n", "filter.gauss_sigma"),
        ("[filter]\nname = \"gauss\"\ngauss_sigma = 0.001\n", "filter.gauss_sigma"),
        ("[raycast]\nert = 1.5\n", "raycast.ert"),
        ("[run]\nframes = 3\n", "frames"),
    ] {
        let message = match Scene::parse(text) {
            Err(e) => e,
            Ok(scene) => scene.resolve().unwrap_err().to_string(),
        };
        assert!(message.contains(key), "{text:?}: '{message}' does not name {key}");
    }
}

#[test]
fn sway_moves_back_and_forth_and_stays_in_range() {
    let motion = Motion::parse("sway:0.1,0.05@200").unwrap();
    assert_eq!(motion, Motion::Sway(0.1, 0.05, 200));
    let base = frameless::data::camera::Camera::orbit(30.0, 20.0, 2.2, 40.0);
    let offset = |i: u32| {
        let c = motion.camera(&base, i);
        let d = c.target - base.target;
        assert!((c.eye - base.eye - d).length() < 1e-12, "eye and target move together");
        d.length()
    };
    // 0 at the start and every period, the full amplitude at a quarter and three quarters.
    let full = (0.1f64 * 0.1 + 0.05 * 0.05).sqrt();
    for (i, expected) in [(0, 0.0), (50, full), (100, 0.0), (150, full), (200, 0.0), (25, full / 2.0), (1050, full)] {
        assert!((offset(i) - expected).abs() < 1e-9, "iteration {i}: {} against {expected}", offset(i));
    }
    assert!((0..1000).all(|i| offset(i) <= full + 1e-12));
    assert!(Motion::parse("sway:0.1,0@1").is_err() && Motion::parse("sway:0.1@10").is_err());
}

#[test]
fn world_time_paths_move_by_the_seconds_not_the_iterations() {
    let base = frameless::data::camera::Camera::orbit(30.0, 20.0, 2.2, 40.0);
    let per_second = Motion::parse("rotate:90/s").unwrap();
    let per_iteration = Motion::parse("rotate:90").unwrap();
    assert!(per_second.is_timed() && !per_iteration.is_timed());
    // Half a second at 90°/s is 45°, whatever the iteration.
    let a = per_second.camera_at(&base, 7, 0.5);
    let b = Motion::parse("rotate:45").unwrap().camera(&base, 1);
    assert!((a.eye - b.eye).length() < 1e-9);
    // A per-iteration path ignores the seconds.
    assert!((per_iteration.camera_at(&base, 1, 3.0).eye - per_iteration.camera(&base, 1).eye).length() < 1e-12);
    let jump = Motion::parse("jump:0.2,0@0.5").unwrap();
    assert_eq!(jump.camera_at(&base, 100, 0.49), base);
    assert!((jump.camera_at(&base, 0, 0.5).target - base.target).length() > 0.19);
    assert!(Motion::parse("jump:0.2,0@-1").is_err() && Motion::parse("rotate:fast/s").is_err());
}
