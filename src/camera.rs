//! One camera model for every renderer: an orbit camera about a target, perspective or
//! orthographic, and one definition of the ray through a pixel.
//!
//! Render space: the volume's box, axis-aligned and centred on the origin, in world units (mm for
//! scans). Azimuth turns about +z, elevation lifts towards +z; up is the elevation tangent, so
//! no pose is degenerate (looking straight down still has a well-defined up).

use glam::DVec3;

/// An orbit camera. `distance` is measured in bounding radii of the volume's box, so the same
/// camera frames any volume alike; `target` is an offset from the box centre in world units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct OrbitCamera {
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
    pub distance: f64,
    pub target: [f64; 3],
    pub fov_y_deg: f64,
    pub orthographic: bool,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            azimuth_deg: -90.0,
            elevation_deg: 20.0,
            distance: 3.0,
            target: [0.0; 3],
            fov_y_deg: 40.0,
            orthographic: false,
        }
    }
}

/// A ray: `origin + t * dir`, `dir` of unit length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: DVec3,
    pub dir: DVec3,
}

/// The camera resolved for a volume and a viewport: everything a renderer needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraFrame {
    pub eye: DVec3,
    /// Unit view direction.
    pub forward: DVec3,
    /// Right vector scaled to the half-width of the image at unit distance (perspective) or
    /// in world units (orthographic).
    pub right: DVec3,
    /// Up vector scaled likewise to the half-height.
    pub up: DVec3,
    pub orthographic: bool,
}

impl OrbitCamera {
    /// Resolve for a box of bounding radius `radius` and an image of `width × height` pixels.
    #[must_use]
    pub fn frame(&self, radius: f64, width: u32, height: u32) -> CameraFrame {
        let (az, el) = (
            self.azimuth_deg.to_radians(),
            self.elevation_deg.to_radians(),
        );
        let out = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
        let up = DVec3::new(-el.sin() * az.cos(), -el.sin() * az.sin(), el.cos());
        let forward = -out;
        let right = forward.cross(up);
        let target = DVec3::from_array(self.target);
        let dist = self.distance * radius;
        let eye = target + out * dist;
        let aspect = f64::from(width.max(1)) / f64::from(height.max(1));
        let tan_half = (self.fov_y_deg.to_radians() * 0.5).tan();
        // Orthographic: the same framing as perspective at the target's distance.
        let half_h = if self.orthographic {
            tan_half * dist
        } else {
            tan_half
        };
        CameraFrame {
            eye,
            forward,
            right: right * half_h * aspect,
            up: up * half_h,
            orthographic: self.orthographic,
        }
    }

    /// Check the parameters; a message names the bad one.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("azimuth", self.azimuth_deg),
            ("elevation", self.elevation_deg),
            ("distance", self.distance),
            ("fov", self.fov_y_deg),
        ] {
            if !v.is_finite() {
                return Err(format!("camera {name} must be finite, got {v}"));
            }
        }
        if self.distance <= 0.0 {
            return Err(format!(
                "camera distance must be positive, got {}",
                self.distance
            ));
        }
        if !(1.0..=170.0).contains(&self.fov_y_deg) {
            return Err(format!(
                "field of view must be 1…170 degrees, got {}",
                self.fov_y_deg
            ));
        }
        if self.target.iter().any(|t| !t.is_finite()) {
            return Err("camera target must be finite".into());
        }
        Ok(())
    }
}

impl CameraFrame {
    /// The ray through image position (`x`, `y`) in pixels from the top-left corner; pixel
    /// (i, j) has its centre at (i + 0.5, j + 0.5).
    #[must_use]
    pub fn ray(&self, x: f64, y: f64, width: u32, height: u32) -> Ray {
        let ndc_x = 2.0 * x / f64::from(width.max(1)) - 1.0;
        let ndc_y = 1.0 - 2.0 * y / f64::from(height.max(1));
        if self.orthographic {
            Ray {
                origin: self.eye + self.right * ndc_x + self.up * ndc_y,
                dir: self.forward,
            }
        } else {
            Ray {
                origin: self.eye,
                dir: (self.forward + self.right * ndc_x + self.up * ndc_y).normalize(),
            }
        }
    }
}

impl CameraFrame {
    /// The image position (pixels from the top-left) of a render-space point: the inverse of
    /// [`CameraFrame::ray`]. `None` for a point behind a perspective camera.
    #[must_use]
    pub fn project(&self, p: DVec3, width: u32, height: u32) -> Option<[f64; 2]> {
        let d = p - self.eye;
        let (rr, uu) = (self.right.length_squared(), self.up.length_squared());
        let (ndc_x, ndc_y) = if self.orthographic {
            (d.dot(self.right) / rr, d.dot(self.up) / uu)
        } else {
            let z = d.dot(self.forward);
            if z <= 1e-12 {
                return None;
            }
            (d.dot(self.right) / (z * rr), d.dot(self.up) / (z * uu))
        };
        Some([
            (ndc_x + 1.0) * 0.5 * f64::from(width.max(1)),
            (1.0 - ndc_y) * 0.5 * f64::from(height.max(1)),
        ])
    }
}

/// Named views of a volume in patient coordinates (+x left, +y posterior, +z superior, as LPS).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewPreset {
    Anterior,
    Posterior,
    Left,
    Right,
    Superior,
    Inferior,
}

impl ViewPreset {
    /// Azimuth and elevation in degrees of a camera looking from that side.
    #[must_use]
    pub fn angles(self) -> (f64, f64) {
        match self {
            Self::Anterior => (-90.0, 0.0),
            Self::Posterior => (90.0, 0.0),
            Self::Left => (0.0, 0.0),
            Self::Right => (180.0, 0.0),
            Self::Superior => (-90.0, 90.0),
            Self::Inferior => (-90.0, -90.0),
        }
    }
}

impl ViewPreset {
    /// The side the camera looks from, in LPS patient coordinates.
    #[must_use]
    pub fn side_lps(self) -> DVec3 {
        match self {
            Self::Anterior => DVec3::NEG_Y,
            Self::Posterior => DVec3::Y,
            Self::Left => DVec3::X,
            Self::Right => DVec3::NEG_X,
            Self::Superior => DVec3::Z,
            Self::Inferior => DVec3::NEG_Z,
        }
    }

    /// Azimuth and elevation of a camera looking from this side of the *patient*, for a volume
    /// whose voxel axes point along the columns of `lps_axes` (unit LPS directions of voxel x,
    /// y, z; render space is voxel-axis aligned). Views from above and below put anterior at the
    /// top of the image. `None` axes (no patient frame): the voxel-order [`Self::angles`].
    #[must_use]
    pub fn patient_angles(self, lps_axes: Option<glam::DMat3>) -> (f64, f64) {
        let Some(a) = lps_axes else {
            return self.angles();
        };
        // Patient directions in render space (the axes are orthonormal: the inverse is the
        // transpose).
        let to_render = |d: DVec3| (a.transpose() * d).normalize();
        let e = to_render(self.side_lps());
        let el = e.z.clamp(-1.0, 1.0).asin();
        if e.z.abs() > 1.0 - 1e-9 {
            // Straight above or below: the azimuth sets which way is up; anterior up.
            let ant = to_render(DVec3::NEG_Y);
            let az = if e.z > 0.0 {
                (-ant.y).atan2(-ant.x)
            } else {
                ant.y.atan2(ant.x)
            };
            return (az.to_degrees(), el.to_degrees());
        }
        (e.y.atan2(e.x).to_degrees(), el.to_degrees())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_in_every_pose() {
        for az in [-180.0, -90.0, 0.0, 33.0, 90.0] {
            for el in [-90.0, -45.0, 0.0, 60.0, 90.0] {
                let c = OrbitCamera {
                    azimuth_deg: az,
                    elevation_deg: el,
                    ..OrbitCamera::default()
                };
                let f = c.frame(1.0, 100, 100);
                let (r, u) = (f.right.normalize(), f.up.normalize());
                assert!(f.forward.dot(r).abs() < 1e-12 && f.forward.dot(u).abs() < 1e-12);
                assert!(r.dot(u).abs() < 1e-12);
                assert!((r.cross(u) - (-f.forward)).length() < 1e-12, "right-handed");
                assert!(((f.eye.length()) - 3.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn centre_pixel_looks_at_the_target() {
        let c = OrbitCamera::default();
        let f = c.frame(2.0, 64, 48);
        let r = f.ray(32.0, 24.0, 64, 48);
        assert!((r.dir - f.forward).length() < 1e-12);
        let o = OrbitCamera {
            orthographic: true,
            ..c
        }
        .frame(2.0, 64, 48);
        let r = o.ray(32.0, 24.0, 64, 48);
        assert!((r.origin - o.eye).length() < 1e-12);
    }

    #[test]
    fn anterior_view_looks_along_plus_y() {
        let (az, el) = ViewPreset::Anterior.angles();
        let c = OrbitCamera {
            azimuth_deg: az,
            elevation_deg: el,
            ..OrbitCamera::default()
        };
        let f = c.frame(1.0, 10, 10);
        assert!((f.forward - DVec3::Y).length() < 1e-12);
        assert!((f.up.normalize() - DVec3::Z).length() < 1e-12);
    }

    #[test]
    fn patient_views_look_from_the_patient_side_whatever_the_voxel_order() {
        // Voxel order LPS (identity), RAS (x and y reversed), and a rotated stack.
        let rot = glam::DMat3::from_rotation_z(0.4);
        for axes in [
            glam::DMat3::IDENTITY,
            glam::DMat3::from_diagonal(DVec3::new(-1.0, -1.0, 1.0)),
            rot,
        ] {
            for preset in [
                ViewPreset::Anterior,
                ViewPreset::Posterior,
                ViewPreset::Left,
                ViewPreset::Right,
                ViewPreset::Superior,
                ViewPreset::Inferior,
            ] {
                let (az, el) = preset.patient_angles(Some(axes));
                let c = OrbitCamera {
                    azimuth_deg: az,
                    elevation_deg: el,
                    ..OrbitCamera::default()
                };
                let f = c.frame(1.0, 10, 10);
                // The camera looks towards the patient from that side: forward (in LPS) is the
                // opposite of the side.
                let forward_lps = axes * f.forward;
                assert!(
                    (forward_lps + preset.side_lps()).length() < 1e-9,
                    "{preset:?} {axes:?}: {forward_lps}"
                );
                let up_lps = axes * f.up.normalize();
                let want_up = if matches!(preset, ViewPreset::Superior | ViewPreset::Inferior) {
                    DVec3::NEG_Y // anterior
                } else {
                    DVec3::Z // superior
                };
                assert!(
                    (up_lps - want_up).length() < 1e-9,
                    "{preset:?}: up {up_lps}"
                );
            }
        }
        assert_eq!(
            ViewPreset::Left.patient_angles(None),
            ViewPreset::Left.angles()
        );
    }

    #[test]
    fn project_inverts_the_ray_through_a_pixel() {
        for ortho in [false, true] {
            let c = OrbitCamera {
                azimuth_deg: 37.0,
                elevation_deg: -21.0,
                orthographic: ortho,
                ..OrbitCamera::default()
            };
            let f = c.frame(1.5, 320, 200);
            for (x, y) in [(10.0, 20.0), (160.0, 100.0), (319.0, 3.5)] {
                let r = f.ray(x, y, 320, 200);
                let p = f
                    .project(r.origin + r.dir * 4.2, 320, 200)
                    .expect("in front");
                assert!((p[0] - x).abs() < 1e-9 && (p[1] - y).abs() < 1e-9, "{p:?}");
            }
            if !ortho {
                assert!(f.project(f.eye - f.forward, 320, 200).is_none());
            }
        }
    }
}
