//! A perspective camera in world space, where the volume's box is centred at the origin
//! with its longest side 1.

use glam::DVec3;

/// Eye, target, up and vertical field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub up: DVec3,
    pub fov_y_degrees: f64,
}

/// An orthonormal camera frame.
#[derive(Clone, Copy, Debug)]
pub struct CameraBasis {
    pub forward: DVec3,
    pub right: DVec3,
    pub up: DVec3,
}

impl Camera {
    /// Orbits the origin: azimuth about +y from +z, elevation towards +y, at `distance`.
    pub fn orbit(azimuth_degrees: f64, elevation_degrees: f64, distance: f64, fov_y_degrees: f64) -> Camera {
        let (az, el) = (azimuth_degrees.to_radians(), elevation_degrees.to_radians());
        let eye = DVec3::new(el.cos() * az.sin(), el.sin(), el.cos() * az.cos()) * distance;
        Camera { eye, target: DVec3::ZERO, up: DVec3::Y, fov_y_degrees }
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
}
