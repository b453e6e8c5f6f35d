//! Camera paths of a scene (plain data): how the view changes from iteration to iteration.

use crate::camera::Camera;

/// A camera path, applied to a base camera at each iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Motion {
    Static,
    /// Orbit about the vertical axis through the target, degrees per iteration.
    Rotate(f64),
    /// Move eye and target in the image plane, world units (right, up) per iteration.
    Shift(f64, f64),
    /// Jump by (right, up) at one iteration.
    SuddenShift(f64, f64, u32),
    /// Move by (right, up) in total, spread evenly over `duration` iterations from `start`.
    GradualShift(f64, f64, u32, u32),
    /// Multiply the distance to the target by this factor per iteration.
    Zoom(f64),
}

impl Motion {
    /// `static`, `rotate:DEG`, `shift:DX,DY`, `sudden_shift:DX,DY@ITER`,
    /// `gradual_shift:DX,DY@START+DURATION`, `zoom:FACTOR`.
    pub fn parse(text: &str) -> Result<Motion, String> {
        let bad = || format!("bad motion '{text}': use static, rotate:DEG, shift:DX,DY, sudden_shift:DX,DY@ITER, gradual_shift:DX,DY@START+DURATION or zoom:FACTOR");
        let number = |s: &str| s.trim().parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(bad);
        let pair = |s: &str| -> Result<(f64, f64), String> {
            let (a, b) = s.split_once(',').ok_or_else(bad)?;
            Ok((number(a)?, number(b)?))
        };
        let (kind, arguments) = text.split_once(':').unwrap_or((text, ""));
        Ok(match kind {
            "static" => Motion::Static,
            "rotate" => Motion::Rotate(number(arguments)?),
            "shift" => {
                let (dx, dy) = pair(arguments)?;
                Motion::Shift(dx, dy)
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

    /// The camera at `iteration`.
    pub fn camera(&self, base: &Camera, iteration: u32) -> Camera {
        let basis = base.basis();
        let shifted = |dx: f64, dy: f64| {
            let delta = basis.right * dx + basis.up * dy;
            Camera { eye: base.eye + delta, target: base.target + delta, ..*base }
        };
        let i = iteration as f64;
        match *self {
            Motion::Static => *base,
            Motion::Rotate(degrees) => {
                let rotation = glam::DQuat::from_rotation_y((degrees * i).to_radians());
                Camera { eye: base.target + rotation * (base.eye - base.target), ..*base }
            }
            Motion::Shift(dx, dy) => shifted(dx * i, dy * i),
            Motion::SuddenShift(dx, dy, at) => {
                if iteration >= at {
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
        }
    }
}
