//! The interactive viewer: frameless rendering in a window (winit, a Vulkan surface through
//! ash-window and a swapchain in `gpu::Presenter`).
//!
//! Sampling is not synchronised with the display: each displayed frame runs as many
//! iterations as fit its time budget (at least one) and shows the newest reconstruction;
//! camera input goes into the very next iteration. Settings that are compiled into the
//! kernels (filter, distribution, ratio, depth, jitter, hit test) rebuild the renderer when
//! a key changes them; the camera and the overlays do not. With `--strategy framed` each
//! displayed frame shows the framed image, made again when the camera moves; with `auto`, the
//! image of the method the calibration table names (`app::strategy::AutoRenderer`), one a
//! displayed frame, the method in the window's title and on the terminal when it changes.

/// A line on the terminal (stdout, or stderr with `warn!`): the viewer goes on where the
/// terminal is gone (a closed pipe, a full disk), where `println!` would panic.
macro_rules! tell {
    ($($arg:tt)*) => {{ use std::io::Write as _; let _ = writeln!(std::io::stdout().lock(), $($arg)*); }};
}
macro_rules! warn {
    ($($arg:tt)*) => {{ use std::io::Write as _; let _ = writeln!(std::io::stderr().lock(), $($arg)*); }};
}

use std::path::PathBuf;
use std::time::{Duration, Instant};

use glam::DVec3;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, ModifiersState, NamedKey};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::window::{Window, WindowId};

use crate::data::camera::Camera;
use crate::frameless::display::{AnatomyAxes, Display, DisplayInputs, Overlays, AGE_HEAT, ANATOMY_AXES, TILES_BY_SCORE, TILES_BY_STATE};
use crate::frameless::{FramelessRenderer, FramelessSettings};
use crate::gpu::{Buffer, BufferUsage, Context, ContextOptions, Presented, Presenter, Recorder};
use crate::frameless::reconstruct::{Filter, Reconstruction};
use crate::framed::render::{write_png, FramedRenderer};
use crate::app::strategy::{AutoRenderer, Shown};
use crate::frameless::sample::Distribution;
use crate::data::settings::FilterKind;
use crate::data::transfer::TransferFunction;
use crate::frameless::tree::HitTest;
use crate::data::volume::Volume;
use crate::Error;

/// The keys, as `H` prints them.
pub const KEYS: &str = "\
mouse     left drag: orbit   right drag or wheel: zoom   middle or shift+left drag: pan
1 .. 5, 7 filter: raw, gauss, adaptive_gauss, dayal, age, pull_push   6  hit filter on/off
M         hit test: box (the thesis') <-> matter (visible matter only)
D         sampling distribution: coherent -> tiles -> random
+ / -     sample ratio up / down (x1.25)
[ / ]     deep-buffer depth down / up (1 ..= 8)
J         jitter on/off (0.5 pixel)
W         reprojection on/off (samples move with the camera)
E         predictive tiling on/off (the tree follows the camera before sampling)
T         tile overlay: off -> hit state -> score rank
A         age heat map on/off
X         patient axes (R, A, S) on/off, for a volume whose file states its orientation
R         reset the camera
P         save a screenshot
H or F1   this list       Q or Escape  quit";

/// What the viewer shows and how.
pub struct ViewOptions {
    /// The volume.
    pub volume: Volume,
    /// Its transfer function.
    pub tf: TransferFunction,
    /// The renderer's settings to start with.
    pub settings: FramelessSettings,
    /// The camera to start with.
    pub camera: Camera,
    /// Time given to sampling per displayed frame.
    pub budget: Duration,
    /// `--screenshot FILE --after N`: save the window's image after N frames and exit.
    pub screenshot: Option<(PathBuf, u32)>,
    /// Where `P` saves screenshots (shot_000.png, shot_001.png, ...).
    pub shots: PathBuf,
    /// Overlay bits to start with (`display::TILES_BY_STATE`, ...).
    pub overlay: u32,
    /// Whether the validation layer is on.
    pub validation: bool,
    /// Which method makes each image: the frameless loop (the default), framed, or auto by
    /// this calibration table (`ViewStrategy`).
    pub strategy: ViewStrategy,
}

/// The viewer's `--strategy`.
#[derive(Clone, Debug)]
pub enum ViewStrategy {
    /// The frameless loop, as many iterations a displayed frame as its time allows.
    Frameless,
    /// The framed image (at `sampler.image_sample_distance`, upscaled), made again when the
    /// camera moves.
    Framed,
    /// Per displayed frame the method this table names for the camera's move, the whole frame
    /// once the camera stands still (`app::strategy::AutoRenderer`).
    Auto(crate::strategy::Calibration),
}

/// The orbit the mouse drives: about `target`, like `Camera::orbit` about the origin.
#[derive(Clone, Copy, Debug)]
struct Orbit {
    azimuth: f64,
    elevation: f64,
    distance: f64,
    target: DVec3,
    fov: f64,
}

impl Orbit {
    fn of(camera: &Camera) -> Orbit {
        let d = camera.eye - camera.target;
        let distance = d.length().max(1e-6);
        Orbit { azimuth: d.x.atan2(d.z).to_degrees(), elevation: (d.y / distance).clamp(-1.0, 1.0).asin().to_degrees(), distance, target: camera.target, fov: camera.fov_y_degrees }
    }

    fn camera(&self) -> Camera {
        let c = Camera::orbit(self.azimuth, self.elevation, self.distance, self.fov);
        Camera { eye: c.eye + self.target, target: self.target, ..c }
    }
}

/// What makes the images (`--strategy`).
enum Maker {
    Frameless(FramelessRenderer),
    /// The framed renderer and the camera of its last image (none before the first).
    Framed(Box<FramedRenderer>, Option<Camera>),
    /// The auto strategy.
    Auto(Box<AutoRenderer>),
}

/// Everything that lives while the window does, dropped in this order.
struct Session {
    maker: Maker,
    /// What the display binds for a deep buffer and a tree where it draws a framed image,
    /// which has neither (it reads them only for the tile and age overlays, not drawn there).
    blank: Buffer,
    display: Display,
    pixels: Option<(Buffer, [u32; 2])>,
    presenter: Presenter,
    ctx: Context,
    window: Window,
}

struct Viewer {
    options: ViewOptions,
    session: Option<Session>,
    error: Option<Error>,
    orbit: Orbit,
    overlay: u32,
    modifiers: ModifiersState,
    buttons: [bool; 3],
    cursor: Option<(f64, f64)>,
    frames: u32,
    shots: u32,
    iterations_since: (u32, Instant),
    last_title: Instant,
    /// When the viewer started: the auto strategy's clock.
    started: Instant,
    minimised: bool,
}

impl Viewer {
    fn fail(&mut self, event_loop: &ActiveEventLoop, error: Error) {
        self.error.get_or_insert(error);
        event_loop.exit();
    }

    fn start(&mut self, event_loop: &ActiveEventLoop) -> Result<(), Error> {
        let s = &self.options.settings;
        let attributes = Window::default_attributes()
            .with_title("frameless")
            .with_inner_size(winit::dpi::PhysicalSize::new(s.image.width, s.image.height));
        let window = event_loop.create_window(attributes).map_err(|e| Error::Settings(format!("cannot open a window: {e}")))?;
        let display = event_loop.display_handle().map_err(|e| Error::Settings(format!("no display handle: {e}")))?.as_raw();
        let handle = window.window_handle().map_err(|e| Error::Settings(format!("no window handle: {e}")))?.as_raw();
        let mut context_options = ContextOptions::from_env();
        context_options.validation |= self.options.validation;
        context_options.display = Some(display);
        let ctx = Context::new(&context_options)?;
        let size = window.inner_size();
        let presenter = Presenter::new(&ctx, display, handle, size.width, size.height)?;
        let (volume, tf, settings) = (&self.options.volume, &self.options.tf, &self.options.settings);
        let maker = match &self.options.strategy {
            ViewStrategy::Frameless => Maker::Frameless(FramelessRenderer::new(&ctx, volume.clone(), tf, settings.clone())?),
            ViewStrategy::Framed => {
                let mut renderer = if settings.upscales() { FramedRenderer::upscaled(&ctx, volume.clone(), tf, settings.made().render(), settings.size())? } else { FramedRenderer::new(&ctx, volume.clone(), tf, settings.render())? };
                // Drawn from the device: no copy to the host a frame.
                renderer.set_readback(false);
                Maker::Framed(Box::new(renderer), None)
            }
            ViewStrategy::Auto(table) => {
                let mut auto = AutoRenderer::new(&ctx, volume, tf, settings, table.clone(), &self.orbit.camera(), None, 30)?;
                auto.set_readback(false);
                tell!("auto strategy by the table {}", auto.table.source);
                Maker::Auto(Box::new(auto))
            }
        };
        let display = Display::new(&ctx, self.options.settings.sampler.depth)?;
        let blank = Buffer::new(&ctx, "view.blank", 256, BufferUsage::Storage)?;
        tell!("frameless view on {}: press H for the keys", ctx.info().name);
        self.session = Some(Session { maker, blank, display, pixels: None, presenter, ctx, window });
        Ok(())
    }

    /// Rebuilds the renderer with changed settings; a refused setting is reported and undone.
    fn change(&mut self, edit: impl FnOnce(&mut FramelessSettings)) -> Result<(), Error> {
        let mut settings = self.options.settings.clone();
        edit(&mut settings);
        let Some(session) = self.session.as_mut() else { return Ok(()) };
        if !matches!(session.maker, Maker::Frameless(_)) {
            warn!("not changed: the keys change the frameless loop, and --strategy is not frameless");
            return Ok(());
        }
        if let Err(problem) = settings.check() {
            warn!("not changed: {problem}");
            return Ok(());
        }
        // Made before the old one goes, so that a renderer the device refuses leaves the
        // view as it was.
        let made = FramelessRenderer::new(&session.ctx, self.options.volume.clone(), &self.options.tf, settings.clone())
            .and_then(|renderer| Ok((renderer, Display::new(&session.ctx, settings.sampler.depth)?)));
        match made {
            Ok((renderer, display)) => {
                session.maker = Maker::Frameless(renderer);
                session.display = display;
            }
            Err(problem) => {
                warn!("not changed: {problem}");
                return Ok(());
            }
        }
        tell!("{}", describe(&settings));
        self.options.settings = settings;
        Ok(())
    }

    fn key(&mut self, event_loop: &ActiveEventLoop, key: &Key) -> Result<(), Error> {
        let filter = |f: Filter| move |s: &mut FramelessSettings| s.reconstruction.filter = f;
        match key {
            Key::Named(NamedKey::Escape) => event_loop.exit(),
            Key::Named(NamedKey::F1) => tell!("{KEYS}"),
            Key::Character(c) => match c.as_str() {
                "q" | "Q" => event_loop.exit(),
                "h" | "H" => tell!("{KEYS}"),
                "1" => self.change(filter(Filter::Raw))?,
                "2" => self.change(filter(Filter::default_of(FilterKind::Gauss)))?,
                "3" => self.change(filter(Filter::AdaptiveGauss))?,
                "4" => self.change(filter(Filter::default_of(FilterKind::Dayal)))?,
                "5" => self.change(filter(Filter::default_of(FilterKind::Age)))?,
                "7" => self.change(filter(Filter::PullPush))?,
                "6" => self.change(|s| s.reconstruction = Reconstruction { hit: !s.reconstruction.hit, ..s.reconstruction })?,
                "d" | "D" => self.change(|s| {
                    s.sampler.distribution = match s.sampler.distribution {
                        Distribution::Coherent => Distribution::Tiles,
                        Distribution::Tiles => Distribution::Random,
                        Distribution::Random => Distribution::Coherent,
                    }
                })?,
                "+" | "=" => self.change(|s| s.sampler.ratio = (s.sampler.ratio * 1.25).min(16.0))?,
                "-" => self.change(|s| s.sampler.ratio = (s.sampler.ratio / 1.25).max(0.01))?,
                "]" => self.change(|s| s.sampler.depth = (s.sampler.depth + 1).min(crate::frameless::deep_buffer::MAX_DEPTH))?,
                "[" => self.change(|s| s.sampler.depth = s.sampler.depth.saturating_sub(1).max(1))?,
                "j" | "J" => self.change(|s| s.raycast.jitter = if s.raycast.jitter > 0.0 { 0.0 } else { 0.5 })?,
                "w" | "W" => self.change(|s| s.sampler.reproject = !s.sampler.reproject)?,
                "e" | "E" => self.change(|s| s.sampler.predict = !s.sampler.predict)?,
                "m" | "M" => self.change(|s| {
                    s.sampler.hit_test = match s.sampler.hit_test {
                        HitTest::Box => HitTest::Matter,
                        HitTest::Matter => HitTest::Box,
                    }
                })?,
                "t" | "T" => {
                    self.overlay = match self.overlay & (TILES_BY_STATE | TILES_BY_SCORE) {
                        0 => (self.overlay & AGE_HEAT) | TILES_BY_STATE,
                        TILES_BY_STATE => (self.overlay & AGE_HEAT) | TILES_BY_SCORE,
                        _ => self.overlay & AGE_HEAT,
                    }
                }
                "a" | "A" => self.overlay ^= AGE_HEAT,
                "x" | "X" if self.options.volume.directions.is_none() => tell!("this volume's file states no orientation: there are no patient axes to show"),
                "x" | "X" => self.overlay ^= ANATOMY_AXES,
                "r" | "R" => self.orbit = Orbit::of(&self.options.camera),
                "p" | "P" => {
                    let path = self.options.shots.join(format!("shot_{:03}.png", self.shots));
                    self.shots += 1;
                    // A screenshot that cannot be written is reported; the view goes on.
                    if let Err(problem) = self.save(&path) {
                        warn!("screenshot not saved: {problem}");
                    }
                }
                _ => {}
            },
            _ => {}
        }
        Ok(())
    }

    fn drag(&mut self, dx: f64, dy: f64) {
        let pan = self.buttons[2] || (self.buttons[0] && self.modifiers.shift_key());
        if pan {
            let basis = self.orbit.camera().basis();
            let scale = self.orbit.distance * 0.002;
            self.orbit.target += (basis.right * -dx + basis.up * dy) * scale;
        } else if self.buttons[0] {
            self.orbit.azimuth -= dx * 0.3;
            self.orbit.elevation = (self.orbit.elevation + dy * 0.3).clamp(-89.0, 89.0);
        } else if self.buttons[1] {
            self.orbit.distance = (self.orbit.distance * (dy * 0.005).exp()).clamp(0.05, 100.0);
        }
    }

    /// One displayed frame: iterations for the time budget, then the newest image.
    fn frame(&mut self, event_loop: &ActiveEventLoop) -> Result<(), Error> {
        let camera = self.orbit.camera();
        let overlay = self.overlay;
        let budget = self.options.budget;
        let Some(session) = self.session.as_mut() else { return Ok(()) };
        let [width, height] = session.presenter.extent();
        if width == 0 || height == 0 {
            return Ok(());
        }
        let start = Instant::now();
        // The stage times of the last image made (none where nothing was made this frame),
        // and the method the title names.
        let (last_times, method) = match &mut session.maker {
            Maker::Frameless(renderer) => loop {
                let times = renderer.iterate(&camera)?;
                self.iterations_since.0 += 1;
                if start.elapsed() >= budget {
                    break (Some(times), String::new());
                }
            },
            Maker::Framed(renderer, seen) if *seen != Some(camera) => {
                let frame = renderer.render(&camera)?;
                *seen = Some(camera);
                self.iterations_since.0 += 1;
                (Some(frame.times), String::new())
            }
            Maker::Framed(..) => (None, String::new()),
            Maker::Auto(auto) => {
                let before = auto.last();
                if let Some(made) = auto.next(self.started.elapsed().as_secs_f64(), &camera)? {
                    if before != Some(made.method) {
                        tell!("auto: {}", made.method.describe());
                    }
                    self.iterations_since.0 += 1;
                }
                (None, auto.last().map(|m| m.describe()).unwrap_or_default())
            }
        };
        // The window's pixels, remade when its size changes (the old buffer is freed first).
        let pixels = match &mut session.pixels {
            Some((buffer, size)) if *size == [width, height] => &*buffer,
            slot => {
                *slot = None;
                &slot.insert((Buffer::new(&session.ctx, "display.pixels", width as u64 * height as u64 * 4, BufferUsage::Storage)?, [width, height])).0
            }
        };
        let bgra = session.presenter.bgra();
        {
            let blank = &session.blank;
            let background = self.options.settings.image.background.0.map(|c| c as f32);
            let framed = |image, size| framed_inputs(image, size, blank, background);
            // A framed image has no tiles or ages to draw.
            let framed_overlay = overlay & ANATOMY_AXES;
            let (inputs, overlay) = match &session.maker {
                Maker::Frameless(renderer) => (renderer.display_inputs(overlay), overlay),
                Maker::Framed(renderer, _) => {
                    let (image, size) = renderer.shown_image();
                    (framed(image, size), framed_overlay)
                }
                Maker::Auto(auto) => match auto.shown() {
                    Some(Shown::Frameless(renderer)) => (renderer.display_inputs(overlay), overlay),
                    Some(Shown::Framed(image, size)) => (framed(image, size), framed_overlay),
                    None => return Ok(()),
                },
            };
            let mut r = Recorder::new(&session.ctx, "display")?;
            let axes = self.options.volume.directions.as_ref().and_then(|d| AnatomyAxes::new(&camera.basis(), d, [width, height]));
            let overlays = Overlays { bits: overlay, axes };
            r.scope("display", |r| session.display.record(r, &inputs, pixels, [width, height], &overlays, bgra));
            r.submit()?;
        }
        if session.presenter.present(pixels)? == Presented::OutOfDate {
            let size = session.window.inner_size();
            session.presenter.resize(size.width, size.height)?;
        }
        self.frames += 1;
        if self.last_title.elapsed() >= Duration::from_millis(500) {
            let seconds = self.iterations_since.1.elapsed().as_secs_f64().max(1e-9);
            let rate = self.iterations_since.0 as f64 / seconds;
            let stages = last_times.map(|t| t.scopes.iter().map(|(name, ns)| format!("{name} {:.1}", ns / 1e6)).collect::<Vec<_>>().join(" ")).unwrap_or_default();
            let title = match &self.options.strategy {
                ViewStrategy::Frameless => format!("frameless: {rate:.1} it/s, {stages} ms | {} | H: keys", describe(&self.options.settings)),
                ViewStrategy::Framed => format!("frameless (--strategy framed): {rate:.1} images/s, {stages} ms | H: keys"),
                ViewStrategy::Auto(_) => format!("frameless (--strategy auto): {method} | {rate:.1} images/s | H: keys"),
            };
            session.window.set_title(&title);
            self.iterations_since = (0, Instant::now());
            self.last_title = Instant::now();
        }
        if let Some((path, after)) = self.options.screenshot.clone() {
            if self.frames >= after {
                self.save(&path)?;
                event_loop.exit();
            }
        }
        Ok(())
    }

    /// Saves the window's image as it was last shown.
    fn save(&self, path: &std::path::Path) -> Result<(), Error> {
        let Some(session) = self.session.as_ref() else { return Ok(()) };
        let Some((pixels, [width, height])) = session.pixels.as_ref() else {
            return Err(Error::Output(format!("{}: nothing shown yet", path.display())));
        };
        let bytes = pixels.download(&session.ctx)?;
        let bgra = session.presenter.bgra();
        let rgb: Vec<u8> = bytes[..(*width * *height * 4) as usize].chunks_exact(4).flat_map(|p| if bgra { [p[2], p[1], p[0]] } else { [p[0], p[1], p[2]] }).collect();
        write_png(path, *width, *height, &rgb)?;
        tell!("saved {}", path.display());
        Ok(())
    }
}

/// What the display reads to draw a framed image (`size` pixels of f32 RGBA): `blank` where it
/// would read a deep buffer or a tree, which only the tile and age overlays do.
fn framed_inputs<'a>(image: &'a Buffer, (width, height): (u32, u32), blank: &'a Buffer, background: [f32; 3]) -> DisplayInputs<'a> {
    DisplayInputs { image, deep_meta: blank, ring: blank, nodes: blank, header: blank, leaf_state: blank, leaf_rank: blank, width, height, depth: 1, leaf_count: 0, iteration: 0, background }
}

fn describe(s: &FramelessSettings) -> String {
    let on = |b: bool| if b { "on" } else { "off" };
    format!("{} {}, ratio {:.2}, depth {}, jitter {}, hit test {}, reprojection {}, prediction {}", s.reconstruction.name(), s.sampler.distribution.name(), s.sampler.ratio, s.sampler.depth, s.raycast.jitter, s.sampler.hit_test.name(), on(s.sampler.reproject), on(s.sampler.predict))
}

impl ApplicationHandler for Viewer {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.session.is_none() {
            if let Err(e) = self.start(event_loop) {
                self.fail(event_loop, e);
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let result = match event {
            WindowEvent::CloseRequested => {
                event_loop.exit();
                Ok(())
            }
            WindowEvent::Resized(size) => {
                self.minimised = size.width == 0 || size.height == 0;
                match self.session.as_mut() {
                    Some(session) => session.presenter.resize(size.width, size.height).map_err(Error::from),
                    None => Ok(()),
                }
            }
            WindowEvent::Occluded(hidden) => {
                self.minimised = hidden;
                Ok(())
            }
            WindowEvent::RedrawRequested => self.frame(event_loop),
            WindowEvent::ModifiersChanged(m) => {
                self.modifiers = m.state();
                Ok(())
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => self.key(event_loop, &event.logical_key),
            WindowEvent::MouseInput { state, button, .. } => {
                let index = match button {
                    MouseButton::Left => Some(0),
                    MouseButton::Right => Some(1),
                    MouseButton::Middle => Some(2),
                    _ => None,
                };
                if let Some(i) = index {
                    self.buttons[i] = state == ElementState::Pressed;
                }
                Ok(())
            }
            WindowEvent::CursorMoved { position, .. } => {
                if let Some((x, y)) = self.cursor {
                    self.drag(position.x - x, position.y - y);
                }
                self.cursor = Some((position.x, position.y));
                Ok(())
            }
            WindowEvent::CursorLeft { .. } => {
                self.cursor = None;
                Ok(())
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y as f64,
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                self.orbit.distance = (self.orbit.distance * (-0.1 * lines).exp()).clamp(0.05, 100.0);
                Ok(())
            }
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.fail(event_loop, e);
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        // Minimised: wait for events instead of rendering.
        match (&self.session, self.minimised) {
            (Some(session), false) => {
                event_loop.set_control_flow(ControlFlow::Poll);
                session.window.request_redraw();
            }
            _ => event_loop.set_control_flow(ControlFlow::Wait),
        }
    }

    fn exiting(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(session) = self.session.take() {
            let messages = session.ctx.validation_messages();
            drop(session);
            if !messages.is_empty() && self.error.is_none() {
                self.error = Some(Error::Settings(format!("the validation layer reported {} message(s)", messages.len())));
            }
        }
    }
}

/// Opens the window and runs until it is closed (or the screenshot is taken).
pub fn run(options: ViewOptions) -> Result<(), Error> {
    let has_display = ["DISPLAY", "WAYLAND_DISPLAY"].iter().any(|v| std::env::var_os(v).is_some_and(|d| !d.is_empty()));
    if !has_display {
        return Err(Error::Settings(
            "no display (neither DISPLAY nor WAYLAND_DISPLAY is set): `frameless view` needs a window system; \
             use `frameless render` or `frameless run` headless, or start the viewer under xvfb-run"
                .into(),
        ));
    }
    let event_loop = EventLoop::new().map_err(|e| Error::Settings(format!("cannot connect to the display: {e}")))?;
    let orbit = Orbit::of(&options.camera);
    let overlay = options.overlay;
    let mut viewer = Viewer {
        options,
        session: None,
        error: None,
        orbit,
        overlay,
        modifiers: ModifiersState::empty(),
        buttons: [false; 3],
        cursor: None,
        frames: 0,
        shots: 0,
        iterations_since: (0, Instant::now()),
        last_title: Instant::now(),
        started: Instant::now(),
        minimised: false,
    };
    event_loop.run_app(&mut viewer).map_err(|e| Error::Settings(format!("the window's event loop failed: {e}")))?;
    if let Some(session) = viewer.session.take() {
        drop(session);
    }
    match viewer.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
