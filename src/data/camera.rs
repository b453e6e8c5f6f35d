//! A perspective camera in world space, where the volume's box is centred at the origin
//! with its longest side 1.

use glam::DVec3;

/// Eye, target, up and vertical field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Where the eye is (world).
    pub eye: DVec3,
    /// The point it looks at (world).
    pub target: DVec3,
    /// Its up direction (world; need not be orthogonal to the view).
    pub up: DVec3,
    /// Vertical field of view in degrees.
    pub fov_y_degrees: f64,
}

/// An orthonormal camera frame.
#[derive(Clone, Copy, Debug)]
pub struct CameraBasis {
    /// Toward the target.
    pub forward: DVec3,
    /// To the right of the image.
    pub right: DVec3,
    /// Up the image.
    pub up: DVec3,
}

/// Where a ray `origin + t dir` is inside the box, as (near, far) in t (`None`: it misses): the
/// kernels' slab test in f64, which never divides by a zero direction component.
pub fn slab_test(origin: DVec3, dir: DVec3, box_min: DVec3, box_max: DVec3) -> Option<(f64, f64)> {
    let (mut near, mut far) = (f64::NEG_INFINITY, f64::INFINITY);
    for axis in 0..3 {
        let (o, d) = (origin[axis], dir[axis]);
        if d == 0.0 {
            if o < box_min[axis] || o > box_max[axis] {
                return None;
            }
        } else {
            let t0 = (box_min[axis] - o) / d;
            let t1 = (box_max[axis] - o) / d;
            near = near.max(t0.min(t1));
            far = far.min(t0.max(t1));
        }
    }
    (near <= far).then_some((near, far))
}

impl Camera {
    /// Orbits the origin: azimuth about +y from +z, elevation towards +y, at `distance`.
    pub fn orbit(azimuth_degrees: f64, elevation_degrees: f64, distance: f64, fov_y_degrees: f64) -> Camera {
        let (az, el) = (azimuth_degrees.to_radians(), elevation_degrees.to_radians());
        let eye = DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos()) * distance;
        Camera { eye, target: DVec3::ZERO, up: DVec3::Y, fov_y_degrees }
    }

    /// The default orbit (azimuth, elevation, distance, vertical field of view): a three-
    /// quarter view from slightly above, the volume filling about half the image height.
    pub fn default_orbit() -> (f64, f64, f64, f64) {
        (30.0, 20.0, 2.2, 40.0)
    }

    /// Checks that the camera can form a view; names the problem otherwise.
    pub fn validate(&self) -> Result<(), String> {
        let finite = [self.eye, self.target, self.up].iter().all(|v| v.is_finite()) && self.fov_y_degrees.is_finite();
        if !finite {
            return Err("camera values must be finite".into());
        }
        if (self.target - self.eye).length() < 1e-12 {
            return Err("the eye and the target coincide".into());
        }
        if self.up.length() < 1e-12 {
            return Err("the up vector is zero".into());
        }
        if !(self.fov_y_degrees > 0.0 && self.fov_y_degrees < 180.0) {
            return Err(format!("field of view {} must lie strictly between 0 and 180 degrees", self.fov_y_degrees));
        }
        Ok(())
    }

    /// The view frame; an up vector parallel to the view direction is replaced by the
    /// nearest world axis that is not.
    pub fn basis(&self) -> CameraBasis {
        let forward = (self.target - self.eye).normalize();
        let mut up = self.up.normalize();
        if forward.cross(up).length() < 1e-6 {
            up = if forward.y.abs() < 0.9 { DVec3::Y } else { DVec3::Z };
        }
        let right = forward.cross(up).normalize();
        CameraBasis { forward, right, up: right.cross(forward) }
    }

    /// Where a world point falls in an image `height` pixels high, in pixels from its centre
    /// (x right, y up), as the ray caster's pinhole frames it; `None` behind the eye.
    pub fn project(&self, point: DVec3, height: u32) -> Option<(f64, f64)> {
        let basis = self.basis();
        let v = point - self.eye;
        let depth = v.dot(basis.forward);
        if depth <= 1e-9 {
            return None;
        }
        let scale = height as f64 / 2.0 / ((self.fov_y_degrees.to_radians() / 2.0).tan() * depth);
        Some((v.dot(basis.right) * scale, v.dot(basis.up) * scale))
    }

    /// The share of the pixels of a `width` x `height` image whose rays (through the pixel
    /// centres) meet a box centred at the origin, its half sides `half`, in front of the eye.
    pub fn box_coverage(&self, half: DVec3, width: u32, height: u32) -> f64 {
        let basis = self.basis();
        let tan = (self.fov_y_degrees.to_radians() / 2.0).tan();
        let aspect = width as f64 / height.max(1) as f64;
        let centre = |i: u32, n: u32| 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
        let hits = (0..height)
            .flat_map(|y| (0..width).map(move |x| (x, y)))
            .filter(|&(x, y)| {
                let direction = (basis.forward + basis.right * (centre(x, width) * tan * aspect) + basis.up * (centre(y, height) * tan)).normalize();
                slab_test(self.eye, direction, -half, half).is_some_and(|(near, far)| far >= near.max(0.0))
            })
            .count();
        hits as f64 / (width as u64 * height as u64).max(1) as f64
    }

    /// How far, in pixels of a `width` x `height` image, what a box centred at the origin
    /// (its half sides `half`) shows moves from this view to `next`: rays of a grid over each
    /// view's image meet the box (the eye inside: at the target's distance, or the box's far
    /// side when nearer), and the largest move of those points from one view to the other is
    /// the motion; infinite when one of them lies behind the other eye; 0 when neither view
    /// shows the box.
    pub fn screen_motion(&self, next: &Camera, half: DVec3, width: u32, height: u32) -> f64 {
        let one_way = |from: &Camera, to: &Camera| {
            from.box_grid(half, width, height)
                .map(|point| match (from.project(point, height), to.project(point, height)) {
                    (Some((x0, y0)), Some((x1, y1))) => (x1 - x0).hypot(y1 - y0),
                    _ => f64::INFINITY,
                })
                .fold(0.0, f64::max)
        };
        one_way(self, next).max(one_way(next, self))
    }

    /// Where the rays of a `SCREEN_MOTION_GRID`-square grid over the image first meet a box
    /// centred at the origin (see `screen_motion`).
    fn box_grid(&self, half: DVec3, width: u32, height: u32) -> impl Iterator<Item = DVec3> + '_ {
        let basis = self.basis();
        let tan = (self.fov_y_degrees.to_radians() / 2.0).tan();
        let aspect = width as f64 / height.max(1) as f64;
        let focus = (self.target - self.eye).length();
        (0..SCREEN_MOTION_GRID * SCREEN_MOTION_GRID).filter_map(move |k| {
            let cell = |i: u32| (2.0 * (i as f64 + 0.5) / SCREEN_MOTION_GRID as f64) - 1.0;
            let (u, v) = (cell(k % SCREEN_MOTION_GRID), cell(k / SCREEN_MOTION_GRID));
            let direction = (basis.forward + basis.right * (u * tan * aspect) + basis.up * (v * tan)).normalize();
            let (near, far) = slab_test(self.eye, direction, -half, half)?;
            if far < near.max(0.0) {
                return None;
            }
            let t = if near > 0.0 { near } else { far.min(focus) };
            Some(self.eye + direction * t)
        })
    }
}

/// Rays a side `Camera::screen_motion` casts per view.
const SCREEN_MOTION_GRID: u32 = 9;

/// A camera path, applied to a base camera at each iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Motion {
    /// The camera stands still.
    Static,
    /// Orbit about an axis (world coordinates, through the target), degrees per iteration.
    Rotate(f64, DVec3),
    /// Move eye and target in the image plane, world units (right, up) per iteration.
    Shift(f64, f64),
    /// Jump by (right, up) at one iteration.
    SuddenShift(f64, f64, u32),
    /// Move by (right, up) in total, spread evenly over `duration` iterations from `start`.
    GradualShift(f64, f64, u32, u32),
    /// Multiply the distance to the target by this factor per iteration.
    Zoom(f64),
    /// Move back and forth between -(right, up) and +(right, up) at constant speed, one
    /// round trip every `period` iterations (a shift that stays in view however long it runs).
    Sway(f64, f64, u32),
    /// In world time: orbit about an axis, degrees per second.
    RotateRate(f64, DVec3),
    /// In world time: move in the image plane, world units per second.
    ShiftRate(f64, f64),
    /// In world time: jump by (right, up) at a time in seconds.
    Jump(f64, f64, f64),
}

impl Motion {
    /// Per iteration: `static`, `rotate:DEG` (about the vertical axis) or `rotate:DEG@X,Y,Z`,
    /// `shift:DX,DY`, `sudden_shift:DX,DY@ITER`, `gradual_shift:DX,DY@START+DURATION`,
    /// `zoom:FACTOR`, `sway:DX,DY@PERIOD`. In world time (seconds): `rotate:DEG/s[@X,Y,Z]`,
    /// `shift:DX,DY/s`, `jump:DX,DY@T`.
    pub fn parse(text: &str) -> Result<Motion, String> {
        let bad = || format!("bad motion '{text}': use static, rotate:DEG[@X,Y,Z], shift:DX,DY, sudden_shift:DX,DY@ITER, gradual_shift:DX,DY@START+DURATION, zoom:FACTOR, sway:DX,DY@PERIOD, or in world time rotate:DEG/s[@X,Y,Z], shift:DX,DY/s, jump:DX,DY@SECONDS");
        let number = |s: &str| s.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(bad);
        let pair = |s: &str| -> Result<(f64, f64), String> {
            let (a, b) = s.split_once(',').ok_or_else(bad)?;
            Ok((number(a)?, number(b)?))
        };
        let (kind, arguments) = text.split_once(':').unwrap_or((text, ""));
        Ok(match kind {
            "static" => Motion::Static,
            "rotate" => {
                let (degrees, axis) = match arguments.split_once('@') {
                    Some((degrees, axis)) => {
                        let v: Vec<f64> = axis.split(',').map(number).collect::<Result<_, _>>()?;
                        let axis = match v.as_slice() {
                            [x, y, z] => DVec3::new(*x, *y, *z),
                            _ => return Err(bad()),
                        };
                        if !(axis.length() > 1e-12) {
                            return Err(format!("motion '{text}': the rotation axis must not be zero"));
                        }
                        (degrees, axis.normalize())
                    }
                    None => (arguments, DVec3::Y),
                };
                match degrees.trim().strip_suffix("/s") {
                    Some(rate) => Motion::RotateRate(number(rate)?, axis),
                    None => Motion::Rotate(number(degrees)?, axis),
                }
            }
            "shift" => match arguments.trim().strip_suffix("/s") {
                Some(rate) => {
                    let (dx, dy) = pair(rate)?;
                    Motion::ShiftRate(dx, dy)
                }
                None => {
                    let (dx, dy) = pair(arguments)?;
                    Motion::Shift(dx, dy)
                }
            },
            "jump" => {
                let (delta, at) = arguments.split_once('@').ok_or_else(bad)?;
                let (dx, dy) = pair(delta)?;
                let at = number(at)?;
                if at < 0.0 {
                    return Err(format!("motion '{text}': the jump's time is a number of seconds, 0 or more"));
                }
                Motion::Jump(dx, dy, at)
            }
            "sudden_shift" => {
                let (delta, at) = arguments.split_once('@').ok_or_else(bad)?;
                let (dx, dy) = pair(delta)?;
                Motion::SuddenShift(dx, dy, at.trim().parse().map_err(|_| bad())?)
            }
            "gradual_shift" => {
                let (delta, when) = arguments.split_once('@').ok_or_else(bad)?;
                let (start, duration) = when.split_once('+').ok_or_else(bad)?;
                let (dx, dy) = pair(delta)?;
                let duration: u32 = duration.trim().parse().map_err(|_| bad())?;
                Motion::GradualShift(dx, dy, start.trim().parse().map_err(|_| bad())?, duration.max(1))
            }
            "sway" => {
                let (amplitude, period) = arguments.split_once('@').ok_or_else(bad)?;
                let (dx, dy) = pair(amplitude)?;
                let period: u32 = period.trim().parse().map_err(|_| bad())?;
                if period < 2 {
                    return Err(format!("motion '{text}': the period is at least 2 iterations"));
                }
                Motion::Sway(dx, dy, period)
            }
            "zoom" => {
                let factor = number(arguments)?;
                if factor <= 0.0 {
                    return Err(bad());
                }
                Motion::Zoom(factor)
            }
            _ => return Err(bad()),
        })
    }

    /// Whether the path runs in world time (seconds) rather than per iteration.
    pub fn is_timed(&self) -> bool {
        matches!(self, Motion::RotateRate(..) | Motion::ShiftRate(..) | Motion::Jump(..))
    }

    /// The camera at `iteration` of a per-iteration path (a world-time path stands at its
    /// start: use `camera_at`).
    pub fn camera(&self, base: &Camera, iteration: u32) -> Camera {
        self.camera_at(base, iteration, 0.0)
    }

    /// The camera at `iteration`, `seconds` into the run: a per-iteration path reads the
    /// iteration, a world-time path the seconds (in experiments and `run`, the GPU time the
    /// renderer has spent so far).
    pub fn camera_at(&self, base: &Camera, iteration: u32, seconds: f64) -> Camera {
        let basis = base.basis();
        let shifted = |dx: f64, dy: f64| {
            let delta = basis.right * dx + basis.up * dy;
            Camera { eye: base.eye + delta, target: base.target + delta, ..*base }
        };
        let rotated = |degrees: f64, axis: DVec3| {
            let rotation = glam::DQuat::from_axis_angle(axis, degrees.to_radians());
            Camera { eye: base.target + rotation * (base.eye - base.target), ..*base }
        };
        let i = iteration as f64;
        match *self {
            Motion::Static => *base,
            Motion::Rotate(degrees, axis) => rotated(degrees * i, axis),
            Motion::RotateRate(rate, axis) => rotated(rate * seconds, axis),
            Motion::Shift(dx, dy) => shifted(dx * i, dy * i),
            Motion::ShiftRate(dx, dy) => shifted(dx * seconds, dy * seconds),
            Motion::SuddenShift(dx, dy, at) => {
                if iteration >= at {
                    shifted(dx, dy)
                } else {
                    *base
                }
            }
            Motion::Jump(dx, dy, at) => {
                if seconds >= at {
                    shifted(dx, dy)
                } else {
                    *base
                }
            }
            Motion::GradualShift(dx, dy, start, duration) => {
                let t = ((i - start as f64) / duration as f64).clamp(0.0, 1.0);
                shifted(dx * t, dy * t)
            }
            Motion::Zoom(factor) => Camera { eye: base.target + (base.eye - base.target) * factor.powf(i), ..*base },
            Motion::Sway(dx, dy, period) => {
                // A triangle wave through 0 at iteration 0: 0 -> 1 -> -1 -> 0 per period.
                let phase = (iteration % period) as f64 / period as f64;
                let t = if phase < 0.25 { 4.0 * phase } else if phase < 0.75 { 2.0 - 4.0 * phase } else { 4.0 * phase - 4.0 };
                shifted(dx * t, dy * t)
            }
        }
    }
}

impl std::str::FromStr for Motion {
    type Err = String;
    fn from_str(text: &str) -> Result<Motion, String> {
        Motion::parse(text)
    }
}

/// The form `parse` reads back.
impl std::fmt::Display for Motion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Motion::Static => write!(f, "static"),
            Motion::Rotate(degrees, axis) if axis == DVec3::Y => write!(f, "rotate:{degrees}"),
            Motion::Rotate(degrees, axis) => write!(f, "rotate:{degrees}@{},{},{}", axis.x, axis.y, axis.z),
            Motion::Shift(dx, dy) => write!(f, "shift:{dx},{dy}"),
            Motion::SuddenShift(dx, dy, at) => write!(f, "sudden_shift:{dx},{dy}@{at}"),
            Motion::GradualShift(dx, dy, start, duration) => write!(f, "gradual_shift:{dx},{dy}@{start}+{duration}"),
            Motion::Zoom(factor) => write!(f, "zoom:{factor}"),
            Motion::Sway(dx, dy, period) => write!(f, "sway:{dx},{dy}@{period}"),
            Motion::RotateRate(rate, axis) if axis == DVec3::Y => write!(f, "rotate:{rate}/s"),
            Motion::RotateRate(rate, axis) => write!(f, "rotate:{rate}/s@{},{},{}", axis.x, axis.y, axis.z),
            Motion::ShiftRate(dx, dy) => write!(f, "shift:{dx},{dy}/s"),
            Motion::Jump(dx, dy, at) => write!(f, "jump:{dx},{dy}@{at}"),
        }
    }
}
crate::data::settings::serde_as_string!(Motion);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_coverage_counts_the_pixels_whose_rays_meet_the_box() {
        let half = DVec3::splat(0.5);
        // Inside the box every ray meets it; far away it covers a few pixels; looking away, none.
        let inside = Camera { eye: DVec3::ZERO, target: DVec3::Z, up: DVec3::Y, fov_y_degrees: 40.0 };
        assert_eq!(inside.box_coverage(half, 32, 16), 1.0);
        let far = Camera { eye: DVec3::new(0.0, 0.0, 100.0), target: DVec3::ZERO, up: DVec3::Y, fov_y_degrees: 40.0 };
        let covered = far.box_coverage(half, 64, 64);
        // The near face spans 0.5 / 99.5 of a half-field of tan 20°: under half a pixel of 64 on each side.
        assert!(covered <= 1.0 / 4096.0 + 1e-12, "{covered}");
        let away = Camera { target: DVec3::new(0.0, 0.0, 200.0), ..far };
        assert_eq!(away.box_coverage(half, 64, 64), 0.0);
        // Face-on from 2 with a 90° field: the near face, 1.5 away, spans u and v within
        // 0.5 / 1.5 = 1/3 of tan 45° (the sides and the back fall inside it), so 1/9 of the pixels.
        let face_on = Camera { eye: DVec3::new(0.0, 0.0, 2.0), target: DVec3::ZERO, up: DVec3::Y, fov_y_degrees: 90.0 };
        let share = face_on.box_coverage(half, 300, 300);
        assert!((share - 1.0 / 9.0).abs() < 0.005, "{share}");
    }

    #[test]
    fn the_screen_motion_of_a_shift_is_its_length_in_pixels() {
        let camera = Camera { eye: DVec3::new(0.0, 0.0, 2.0), target: DVec3::ZERO, up: DVec3::Y, fov_y_degrees: 90.0 };
        let half = DVec3::splat(0.5);
        assert_eq!(camera.screen_motion(&camera, half, 200, 100), 0.0);
        // Shifted right by 0.1: the box's front face (depth 1.5) is what the rays meet, and
        // it moves 0.1 / 1.5 of half the image height (tan 45° = 1) per unit.
        let shifted = Motion::Shift(0.1, 0.0).camera(&camera, 1);
        let moved = camera.screen_motion(&shifted, half, 200, 100);
        assert!((moved - 0.1 / 1.5 * 50.0).abs() < 1e-9, "{moved}");
        // The point the camera looks at stays in the centre, whichever way it turns.
        let turned = Motion::Rotate(10.0, DVec3::Y).camera(&camera, 1);
        let (x, y) = turned.project(DVec3::ZERO, 100).unwrap();
        assert!(x.abs() < 1e-9 && y.abs() < 1e-9);
        assert!(camera.screen_motion(&turned, half, 200, 100) > 0.0);
        // Axis-parallel rays through the middle of the grid meet the box too.
        let axis = Camera { fov_y_degrees: 1.0, ..camera };
        assert!((axis.screen_motion(&Motion::Shift(0.01, 0.0).camera(&axis, 1), half, 64, 64) - 0.01 / 1.5 * 32.0 / (0.5f64.to_radians()).tan()).abs() < 1e-6);
    }

    #[test]
    fn a_view_that_loses_the_box_moves_without_bound_and_none_that_never_sees_it_moves() {
        let camera = Camera { eye: DVec3::new(0.0, 0.0, 2.0), target: DVec3::ZERO, up: DVec3::Y, fov_y_degrees: 60.0 };
        let half = DVec3::splat(0.5);
        // Turned around: what the first view shows lies behind the second eye.
        let away = Camera { target: DVec3::new(0.0, 0.0, 4.0), ..camera };
        assert_eq!(camera.screen_motion(&away, half, 64, 64), f64::INFINITY);
        // Neither view shows the box.
        let elsewhere = Camera { eye: DVec3::new(5.0, 0.0, 0.0), target: DVec3::new(10.0, 0.0, 0.0), ..camera };
        assert_eq!(elsewhere.screen_motion(&Motion::Shift(0.1, 0.0).camera(&elsewhere, 1), half, 64, 64), 0.0);
        // Inside the box: finite, and a larger step moves further.
        let inside = Camera { eye: DVec3::new(0.0, 0.0, 0.2), ..camera };
        let step = |d: f64| inside.screen_motion(&Motion::Shift(d, 0.0).camera(&inside, 1), half, 64, 64);
        assert!(step(0.01).is_finite() && step(0.01) > 0.0 && step(0.02) > step(0.01), "{} {}", step(0.01), step(0.02));
    }
}
