//! The viewer in a real window: under Xvfb with lavapipe, driven by xdotool's injected mouse
//! drags and key presses, checked by its own screenshots (the P key). The validation layer is
//! on; the viewer exits non-zero if it reported anything. Needs Xvfb and xdotool, which the
//! README's test command installs.
#![cfg(feature = "apps")]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::thread::sleep;
use std::time::{Duration, Instant};

/// Kills the process when the test ends, however it ends.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn tool(name: &str) -> bool {
    Command::new("sh").args(["-c", &format!("command -v {name}")]).stdout(Stdio::null()).status().is_ok_and(|s| s.success())
}

/// Held by each test that starts an X server, for the whole test. Servers starting at the same
/// time race for a display number: once in CI (2026-12-19) a viewer could not connect to the
/// display its own Xvfb had just reported (Xtrans removes another server's socket file of
/// the same number before it binds its own), so these tests take turns.
static ONE_SERVER: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// An Xvfb server on a display number it picks itself (`-displayfd`), and the turn of the
/// test that holds it (`ONE_SERVER`).
fn xvfb() -> (std::sync::MutexGuard<'static, ()>, Guard, String) {
    let turn = ONE_SERVER.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    assert!(tool("Xvfb") && tool("xdotool"), "Xvfb and xdotool are needed (scripts/setup installs them)");
    let mut server = Command::new("Xvfb")
        .args(["-displayfd", "1", "-screen", "0", "640x480x24", "-nolisten", "tcp"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start Xvfb");
    let mut number = String::new();
    let mut stdout = server.stdout.take().unwrap();
    let mut byte = [0u8; 1];
    while std::io::Read::read(&mut stdout, &mut byte).unwrap_or(0) == 1 && byte[0] != b'\n' {
        number.push(byte[0] as char);
    }
    let guard = Guard(server);
    assert!(!number.trim().is_empty(), "Xvfb did not report its display");
    // The turn first, so that a test drops it last, after its server.
    (turn, guard, format!(":{}", number.trim()))
}

fn xdotool(display: &str, args: &[&str]) -> String {
    let output = Command::new("xdotool").args(args).env("DISPLAY", display).output().expect("run xdotool");
    assert!(output.status.success(), "xdotool {args:?}: {}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8_lossy(&output.stdout).trim().to_string()
}

struct Shot {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

impl Shot {
    fn read(path: &Path) -> Option<Shot> {
        let decoder = png::Decoder::new(std::fs::File::open(path).ok()?);
        let mut reader = decoder.read_info().ok()?;
        let mut rgb = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut rgb).ok()?;
        rgb.truncate(info.buffer_size());
        Some(Shot { width: info.width, height: info.height, rgb })
    }

    /// Mean absolute difference per channel, in 8-bit steps.
    fn difference(&self, other: &Shot) -> f64 {
        assert_eq!((self.width, self.height), (other.width, other.height));
        self.rgb.iter().zip(&other.rgb).map(|(a, b)| (*a as f64 - *b as f64).abs()).sum::<f64>() / self.rgb.len() as f64
    }

    /// Pixels brighter than the background by more than 40 steps in some channel.
    fn bright_fraction(&self) -> f64 {
        self.rgb.chunks_exact(3).filter(|p| p.iter().any(|&c| c > 60)).count() as f64 / (self.width * self.height) as f64
    }
}

struct Viewer {
    display: String,
    shots: PathBuf,
    taken: u32,
    child: Guard,
}

impl Viewer {
    /// The viewer's window, once it is mapped; fails (rather than waiting for ever) when the
    /// viewer exits first, with what it printed, or after two minutes.
    fn wait_for_window(&mut self) -> String {
        let start = std::time::Instant::now();
        loop {
            let found = Command::new("xdotool").args(["search", "--name", "frameless"]).env("DISPLAY", &self.display).output().expect("run xdotool");
            if let Some(window) = String::from_utf8_lossy(&found.stdout).lines().next() {
                return window.to_string();
            }
            if let Ok(Some(status)) = self.child.0.try_wait() {
                let stderr = std::fs::read_to_string(self.shots.join("stderr.txt")).unwrap_or_default();
                panic!("the viewer exited ({status}) before its window appeared: {stderr}");
            }
            assert!(start.elapsed().as_secs() < 120, "no viewer window after two minutes");
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
    }
}

impl Viewer {
    fn output(&self) -> String {
        let read = |name: &str| std::fs::read_to_string(self.shots.join(name)).unwrap_or_default();
        format!("{}{}", read("stdout.txt"), read("stderr.txt"))
    }

    /// Waits for rendering to settle, presses P and reads the screenshot it saves. A key
    /// press can be lost while the window takes the focus, so P is pressed again (focus
    /// first) until the screenshot appears; the next one is numbered after the last saved.
    fn shot(&mut self, window: &str) -> Shot {
        sleep(Duration::from_millis(1500));
        let path = self.shots.join(format!("shot_{:03}.png", self.taken));
        let start = Instant::now();
        let mut pressed = Instant::now() - Duration::from_secs(60);
        loop {
            if pressed.elapsed() > Duration::from_secs(5) {
                xdotool(&self.display, &["windowfocus", "--sync", window]);
                xdotool(&self.display, &["key", "p"]);
                pressed = Instant::now();
            }
            if let Some(shot) = Shot::read(&path) {
                sleep(Duration::from_millis(300));
                while self.shots.join(format!("shot_{:03}.png", self.taken)).exists() {
                    self.taken += 1;
                }
                return shot;
            }
            if let Ok(Some(status)) = self.child.0.try_wait() {
                panic!("the viewer exited ({status}) before saving {}: {}", path.display(), self.output());
            }
            assert!(start.elapsed() < Duration::from_secs(30), "no screenshot {} after 30 s; the viewer said: {}", path.display(), self.output());
            sleep(Duration::from_millis(100));
        }
    }
}

#[test]
fn the_viewer_renders_follows_the_mouse_and_keys_resizes_and_closes_cleanly() {
    let (_turn, _server, display) = xvfb();
    let shots = std::env::temp_dir().join(format!("frameless-view-{}", std::process::id()));
    std::fs::create_dir_all(&shots).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_frameless"))
        .args(["view", "--width", "160", "--height", "120", "--frame-ms", "0", "--distance", "1.6", "--shots", shots.to_str().unwrap()])
        .env("DISPLAY", &display)
        .env_remove("WAYLAND_DISPLAY")
        .env("FRAMELESS_VALIDATION", "1")
        .stdout(std::fs::File::create(shots.join("stdout.txt")).unwrap())
        .stderr(std::fs::File::create(shots.join("stderr.txt")).unwrap())
        .spawn()
        .expect("start the viewer");
    let mut viewer = Viewer { display: display.clone(), shots, taken: 0, child: Guard(child) };
    let window = viewer.wait_for_window();
    // Without a window manager nobody gives the window the keyboard focus: xdotool does.
    xdotool(&display, &["windowfocus", "--sync", &window]);
    xdotool(&display, &["mousemove", "--window", &window, "80", "60"]);

    let first = viewer.shot(&window);
    assert_eq!((first.width, first.height), (160, 120));
    let visible = first.bright_fraction();
    assert!(visible > 0.05, "the volume is not visible: {:.1}% bright pixels", 100.0 * visible);

    // A left drag orbits the camera.
    xdotool(&display, &["mousemove", "--window", &window, "40", "60", "mousedown", "1"]);
    for x in (50..=140).step_by(10) {
        xdotool(&display, &["mousemove", "--window", &window, &x.to_string(), "60"]);
    }
    xdotool(&display, &["mouseup", "1"]);
    let dragged = viewer.shot(&window);
    let moved = dragged.difference(&first);
    assert!(moved > 1.0, "a drag left the image unchanged (mean difference {moved:.2})");

    // Key 2 switches to the static Gaussian: same camera, a blurred image.
    xdotool(&display, &["key", "2"]);
    let blurred = viewer.shot(&window);
    let changed = blurred.difference(&dragged);
    assert!(changed > 0.3, "switching the filter left the image unchanged (mean difference {changed:.3})");

    // The tile overlay draws into the image; T again shows the score ranks.
    xdotool(&display, &["key", "t"]);
    let tiles = viewer.shot(&window);
    assert!(tiles.difference(&blurred) > 0.3, "the tile overlay is not visible");
    xdotool(&display, &["key", "t", "t", "a"]);
    let ages = viewer.shot(&window);
    assert!(ages.difference(&blurred) > 1.0, "the age heat map is not visible");

    // W and E turn reprojection and predictive tiling on (A the heat map off); a drag then
    // warps the samples and predicts the tiling on every frame, and the view follows.
    xdotool(&display, &["key", "a", "w", "e"]);
    xdotool(&display, &["mousemove", "--window", &window, "140", "60", "mousedown", "1"]);
    for x in [130, 110, 90, 70, 50] {
        xdotool(&display, &["mousemove", "--window", &window, &x.to_string(), "60"]);
    }
    xdotool(&display, &["mouseup", "1"]);
    let warped = viewer.shot(&window);
    assert!(warped.difference(&ages) > 1.0, "with reprojection and prediction on, a drag left the image unchanged");

    // Resizing recreates the swapchain; the screenshot has the new size.
    xdotool(&display, &["windowsize", &window, "240", "200"]);
    let resized = viewer.shot(&window);
    assert_eq!((resized.width, resized.height), (240, 200));
    assert!(resized.bright_fraction() > 0.03, "nothing visible after the resize");

    // A window of one pixel, and one unmapped (what minimising does) and mapped again: the
    // viewer goes on, and draws the full picture again afterwards.
    xdotool(&display, &["windowsize", &window, "1", "1"]);
    let tiny = viewer.shot(&window);
    assert_eq!((tiny.width, tiny.height), (1, 1));
    xdotool(&display, &["windowunmap", "--sync", &window]);
    sleep(Duration::from_millis(500));
    xdotool(&display, &["windowmap", "--sync", &window]);
    xdotool(&display, &["windowsize", &window, "160", "120"]);
    xdotool(&display, &["windowfocus", "--sync", &window]);
    let restored = viewer.shot(&window);
    assert_eq!((restored.width, restored.height), (160, 120));
    assert!(restored.bright_fraction() > 0.03, "nothing visible after minimising and restoring");

    // Escape closes the window; the viewer exits cleanly with nothing from the validation layer.
    xdotool(&display, &["key", "Escape"]);
    let start = Instant::now();
    let status = loop {
        if let Some(status) = viewer.child.0.try_wait().unwrap() {
            break status;
        }
        assert!(start.elapsed() < Duration::from_secs(30), "the viewer did not exit after Escape");
        sleep(Duration::from_millis(100));
    };
    let stderr = viewer.output();
    assert!(status.success(), "the viewer failed: {stderr}");
    assert!(!stderr.contains("validation:"), "validation messages: {stderr}");
}

#[test]
fn without_a_display_the_viewer_points_to_the_headless_commands() {
    let output = Command::new(env!("CARGO_BIN_EXE_frameless")).args(["view"]).env_remove("DISPLAY").env_remove("WAYLAND_DISPLAY").output().unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no display") && stderr.contains("frameless render") && !stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_screenshot_after_n_frames_exits_by_itself() {
    let (_turn, _server, display) = xvfb();
    let out = std::env::temp_dir().join(format!("frameless-view-after-{}.png", std::process::id()));
    let output = Command::new(env!("CARGO_BIN_EXE_frameless"))
        .args(["view", "--width", "96", "--height", "64", "--filter", "age+hit", "--depth", "2", "--screenshot", out.to_str().unwrap(), "--after", "5"])
        .env("DISPLAY", &display)
        .env("FRAMELESS_VALIDATION", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success() && !stderr.contains("validation:"), "{stderr}");
    let shot = Shot::read(&out).expect("the screenshot");
    assert_eq!((shot.width, shot.height), (96, 64));
    assert!(shot.bright_fraction() > 0.01);
}

#[test]
fn a_volume_that_states_its_orientation_shows_the_patient_axes() {
    let (_turn, _server, display) = xvfb();
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/anatomical.nii");
    let count = |overlay: Option<&str>| {
        let out = std::env::temp_dir().join(format!("frameless-view-axes-{}-{}.png", std::process::id(), overlay.unwrap_or("default")));
        let mut args = vec!["view", "--volume", data.to_str().unwrap(), "--width", "240", "--height", "200", "--screenshot", out.to_str().unwrap(), "--after", "2"];
        if let Some(o) = overlay {
            args.extend(["--overlay", o]);
        }
        let output = Command::new(env!("CARGO_BIN_EXE_frameless")).args(&args).env("DISPLAY", &display).env("FRAMELESS_VALIDATION", "1").output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success() && !stderr.contains("validation:"), "{stderr}");
        let shot = Shot::read(&out).expect("the screenshot");
        let _ = std::fs::remove_file(&out);
        // Pixels of the three axis colours.
        let colours = [frameless::shaders::interface::AXIS_R_RGB, frameless::shaders::interface::AXIS_A_RGB, frameless::shaders::interface::AXIS_S_RGB];
        colours.map(|rgb| shot.rgb.chunks_exact(3).filter(|p| p == &[(rgb >> 16) as u8, (rgb >> 8) as u8, rgb as u8]).count())
    };
    let shown = count(None);
    assert!(shown.iter().all(|&n| n >= 10), "R, A and S drawn by default: {shown:?} pixels");
    let hidden = count(Some("ages"));
    assert!(hidden.iter().all(|&n| n < 10), "an explicit overlay list without axes hides them: {hidden:?} pixels");
}

/// `view --strategy auto` with the camera still: the whole framed frame once (the method on
/// the terminal), its screenshot the framed image that `render` writes of the same camera;
/// `--strategy framed` shows the same image.
#[test]
fn the_auto_strategy_shows_the_framed_still_render() {
    let (_turn, _server, display) = xvfb();
    let dir = std::env::temp_dir().join(format!("frameless-view-strategy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let size = ["--volume", "chameleon@64", "--width", "96", "--height", "64"];
    let rendered = dir.join("render.png");
    let mut args = vec!["render", "--out", rendered.to_str().unwrap()];
    args.extend(size);
    let output = Command::new(env!("CARGO_BIN_EXE_frameless")).args(&args).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let reference = Shot::read(&rendered).expect("the rendered image");
    for strategy in ["auto", "framed"] {
        let out = dir.join(format!("{strategy}.png"));
        let mut args = vec!["view", "--strategy", strategy, "--screenshot", out.to_str().unwrap(), "--after", "4"];
        args.extend(size);
        let output = Command::new(env!("CARGO_BIN_EXE_frameless")).args(&args).env("DISPLAY", &display).env("FRAMELESS_VALIDATION", "1").output().unwrap();
        let (stdout, stderr) = (String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
        assert!(output.status.success() && !stderr.contains("validation:"), "{strategy}: {stderr}");
        if strategy == "auto" {
            assert!(stdout.contains("auto: framed still render") && stdout.contains("built in"), "{stdout}");
        }
        let shot = Shot::read(&out).expect("the screenshot");
        assert!(shot.difference(&reference) < 0.01, "{strategy}: the screenshot differs from the framed image by {} levels", shot.difference(&reference));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
