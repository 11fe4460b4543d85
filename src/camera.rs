//! The orbit and the pinhole camera (docs/design.md "Frames", "Camera").
//!
//! World: right-handed, +Y up, object centred at the origin `C`. The eye orbits at
//! `E(θ) = C + 3·(sin θ cos φ, sin φ, cos θ cos φ)` looking at `C` with up +Y; θ = 0 is the
//! source view, φ the photo camera's [`Elevation`] above the object's centre (0: level, the
//! networks' training orbit; issue "Real photos", item 2). The orbit turns about +Y, so every
//! view keeps the photo's elevation.
//! Camera space: X right, Y up, looking down −Z. Pixel (i, j) (column, row; row 0 at the top)
//! has its centre on the ray `normalize((a_i, b_j, −1))` with
//! `a_i = (2(i+0.5)/W − 1)·t`, `b_j = −(2(j+0.5)/H − 1)·t·H/W`, `t = tan(fov/2)`, fov horizontal.

use crate::error::{Error, Quantity};
use crate::quantity::FieldOfView;
use glam::{Mat3, Vec3};

/// Default horizontal field of view in degrees (the paper's dataset camera).
pub const DEFAULT_FOV_DEG: f32 = FieldOfView::DEFAULT.degrees();
/// Distance of the eye from the object's centre on the orbit.
pub(crate) const ORBIT_RADIUS: f32 = 3.0;

/// The most the photo's camera may sit above (or below) the object's centre, degrees: past
/// it a photo looks down on the object more than it looks at its side, and neither the fit of
/// a solid's outline nor the networks mean anything there.
pub const MAX_ELEVATION_DEG: f32 = 45.0;

/// The photo camera's elevation above the object's centre, degrees, checked within
/// ±[`MAX_ELEVATION_DEG`] once where it enters.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Elevation(f32);

impl Elevation {
    /// The level orbit (the paper's and the training data's).
    pub const LEVEL: Elevation = Elevation(0.0);

    /// `degrees` above the object's centre (negative: below).
    pub fn new(degrees: f32) -> crate::Result<Self> {
        if degrees.is_finite() && degrees.abs() <= MAX_ELEVATION_DEG {
            Ok(Elevation(degrees))
        } else {
            Err(Error::invalid(
                Quantity::Elevation,
                format!(
                    "degrees within ±{MAX_ELEVATION_DEG} (the camera above the object's centre)"
                ),
                degrees,
            ))
        }
    }

    pub fn degrees(self) -> f32 {
        self.0
    }

    pub fn is_level(self) -> bool {
        self.0 == 0.0
    }
}

impl std::fmt::Display for Elevation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}°", self.0)
    }
}

/// A pinhole camera with a validated image size and field of view.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub width: usize,
    pub height: usize,
    /// Horizontal field of view, degrees.
    pub fov_deg: f32,
    /// Eye position in world space.
    pub eye: Vec3,
    /// Camera-to-world rotation: columns are the camera's x, y, z axes in world space.
    pub to_world: Mat3,
    tan_half: f32,
}

/// A view angle must be a finite number of degrees (any turn: 400° is 40°).
fn check_view_angle(theta_deg: f32) -> crate::Result<()> {
    if theta_deg.is_finite() {
        return Ok(());
    }
    Err(Error::invalid(
        Quantity::ViewAngle,
        "a finite view angle in degrees",
        theta_deg,
    ))
}

/// An image must have at least one pixel each way.
fn check_image_size(width: usize, height: usize) -> crate::Result<()> {
    if width >= 1 && height >= 1 {
        return Ok(());
    }
    let got = format!("{width}×{height}");
    Err(Error::invalid(
        Quantity::ImageSize,
        "an image of at least 1×1 pixels",
        got,
    ))
}

impl Camera {
    /// The camera on the level orbit at view angle `theta_deg` (docs/design.md "Frames").
    pub fn orbit(theta_deg: f32, width: usize, height: usize, fov_deg: f32) -> crate::Result<Self> {
        Self::on_orbit(theta_deg, Elevation::LEVEL, width, height, fov_deg)
    }

    /// The camera on the orbit at view angle `theta_deg`, `elevation` above the centre.
    pub fn on_orbit(
        theta_deg: f32,
        elevation: Elevation,
        width: usize,
        height: usize,
        fov_deg: f32,
    ) -> crate::Result<Self> {
        check_view_angle(theta_deg)?;
        let (t, p) = (theta_deg.to_radians(), elevation.degrees().to_radians());
        let eye = ORBIT_RADIUS * Vec3::new(t.sin() * p.cos(), p.sin(), t.cos() * p.cos());
        Self::look_at(eye, Vec3::ZERO, Vec3::Y, width, height, fov_deg)
    }

    /// The source camera (θ = 0, `elevation` above the centre) turned by `theta_deg` about the
    /// vertical axis through `pivot` (world space): the orbit of an object that is not at the
    /// frame's centre. With `pivot` at the origin this is [`Camera::on_orbit`] (up to rounding).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn orbit_about(
        pivot: Vec3,
        theta_deg: f32,
        elevation: Elevation,
        width: usize,
        height: usize,
        fov_deg: f32,
    ) -> crate::Result<Self> {
        Self::on_orbit(0.0, elevation, width, height, fov_deg)?.turned_about(pivot, theta_deg)
    }

    /// This camera turned by `theta_deg` about the vertical axis through `pivot`: its view of
    /// an object standing on that axis, `theta_deg` further round the orbit.
    pub(crate) fn turned_about(&self, pivot: Vec3, theta_deg: f32) -> crate::Result<Self> {
        check_view_angle(theta_deg)?;
        let r = Mat3::from_rotation_y(theta_deg.to_radians());
        Ok(Camera {
            eye: pivot + r * (self.eye - pivot),
            to_world: r * self.to_world,
            ..self.clone()
        })
    }

    /// The camera's elevation: the angle of its forward direction below the horizon, degrees
    /// (a camera on the orbit looks at the centre, so this is the orbit's [`Elevation`]).
    #[cfg(test)]
    pub(crate) fn elevation_deg(&self) -> f32 {
        let f = self.to_world(Vec3::NEG_Z);
        (-f.y).asin().to_degrees()
    }

    /// A camera at `eye` looking at `centre`; columns `x = normalize(up × z)`, `y = z × x`,
    /// `z = normalize(eye − centre)`.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn look_at(
        eye: Vec3,
        centre: Vec3,
        up: Vec3,
        width: usize,
        height: usize,
        fov_deg: f32,
    ) -> crate::Result<Self> {
        check_image_size(width, height)?;
        FieldOfView::new(fov_deg)?;
        let z = (eye - centre).normalize();
        let x = up.cross(z).normalize();
        if !x.is_finite() {
            return Err(Error::invalid(
                Quantity::CameraPose,
                "an up vector that is not parallel to the viewing direction",
                format!("up {up} looking from {eye} at {centre}"),
            ));
        }
        let y = z.cross(x);
        Ok(Camera {
            width,
            height,
            fov_deg,
            eye,
            to_world: Mat3::from_cols(x, y, z),
            tan_half: (fov_deg.to_radians() * 0.5).tan(),
        })
    }

    /// `a_i`: the camera-space x of pixel column `i`'s ray before normalisation (z = −1).
    pub(crate) fn ndc_x(&self, i: usize) -> f32 {
        (2.0 * (i as f32 + 0.5) / self.width as f32 - 1.0) * self.tan_half
    }

    /// `b_j`: the camera-space y of pixel row `j`'s ray before normalisation (z = −1).
    pub(crate) fn ndc_y(&self, j: usize) -> f32 {
        -(2.0 * (j as f32 + 0.5) / self.height as f32 - 1.0) * self.tan_half * self.height as f32
            / self.width as f32
    }

    /// Unit camera-space direction through the centre of pixel (i, j).
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn ray_cam(&self, i: usize, j: usize) -> Vec3 {
        Vec3::new(self.ndc_x(i), self.ndc_y(j), -1.0).normalize()
    }

    /// Unit camera-space direction through the continuous pixel position (x, y), where pixel
    /// (i, j) spans [i, i+1) × [j, j+1) and its centre is (i + 0.5, j + 0.5).
    pub(crate) fn ray_cam_at(&self, x: f32, y: f32) -> Vec3 {
        let a = (2.0 * x / self.width as f32 - 1.0) * self.tan_half;
        let b = -(2.0 * y / self.height as f32 - 1.0) * self.tan_half * self.height as f32
            / self.width as f32;
        Vec3::new(a, b, -1.0).normalize()
    }

    /// Where a world point falls in the image, in pixels (`ray_cam_at`'s coordinates: pixel
    /// `(i, j)` spans `[i, i+1) × [j, j+1)`); `None` for a point not in front of the eye.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        let c = self.to_camera(p - self.eye);
        if c.z > -1e-6 {
            return None;
        }
        let (a, b) = (c.x / -c.z, c.y / -c.z);
        let (w, h) = (self.width as f32, self.height as f32);
        Some((
            (a / self.tan_half + 1.0) * w / 2.0,
            (1.0 - b / (self.tan_half * h / w)) * h / 2.0,
        ))
    }

    /// A camera-space vector in world space.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn to_world(&self, v: Vec3) -> Vec3 {
        self.to_world * v
    }

    /// A world-space vector in this camera's space.
    #[cfg_attr(feature = "internals", visibility::make(pub))]
    pub(crate) fn to_camera(&self, v: Vec3) -> Vec3 {
        self.to_world.transpose() * v
    }

    /// Angle subtended by one pixel at the image centre, radians: the footprint that picks
    /// the environment map's mip level.
    pub fn pixel_footprint_rad(&self) -> f32 {
        2.0 * self.tan_half / self.width as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_camera_that_cannot_be_made_is_a_typed_error_naming_the_value() {
        let what = |r: crate::Result<Camera>| match r {
            Err(Error::Invalid {
                what,
                expected,
                got,
            }) => (what, expected, got),
            other => panic!("{other:?}"),
        };
        let (w, _, got) = what(Camera::orbit(f32::NAN, 64, 48, DEFAULT_FOV_DEG));
        assert_eq!((w, got.as_str()), (Quantity::ViewAngle, "NaN"));
        let (w, _, got) = what(Camera::orbit(0.0, 0, 48, DEFAULT_FOV_DEG));
        assert_eq!((w, got.as_str()), (Quantity::ImageSize, "0×48"));
        let (w, ..) = what(Camera::orbit(0.0, 64, 48, 180.0));
        assert_eq!(w, Quantity::FieldOfView);
        let (w, ..) = what(Camera::look_at(Vec3::Y, Vec3::ZERO, Vec3::Y, 8, 8, 60.0));
        assert_eq!(w, Quantity::CameraPose);
        let e = Camera::orbit(f32::INFINITY, 64, 48, DEFAULT_FOV_DEG).unwrap_err();
        assert_eq!(
            e.to_string(),
            "expected a finite view angle in degrees, got inf"
        );
    }

    #[test]
    fn orbit_about_the_origin_is_the_orbit() {
        for theta in [-9.0f32, 0.0, 4.5] {
            let a = Camera::orbit(theta, 64, 48, DEFAULT_FOV_DEG).unwrap();
            let b =
                Camera::orbit_about(Vec3::ZERO, theta, Elevation::LEVEL, 64, 48, DEFAULT_FOV_DEG)
                    .unwrap();
            assert!(
                (a.eye - b.eye).length() < 1e-5 && a.to_world.abs_diff_eq(b.to_world, 1e-5),
                "θ = {theta}"
            );
        }
        // About another pivot the pivot stays where it is in every view's image.
        let pivot = Vec3::new(0.4, -0.2, 0.3);
        let src = Camera::orbit(0.0, 64, 48, DEFAULT_FOV_DEG).unwrap();
        let want = src.to_camera(pivot - src.eye).normalize();
        let c = Camera::orbit_about(pivot, 7.0, Elevation::LEVEL, 64, 48, DEFAULT_FOV_DEG).unwrap();
        assert!((c.to_camera(pivot - c.eye).normalize() - want).length() < 1e-5);
    }

    #[test]
    fn an_elevated_orbit_looks_down_at_the_centre_from_its_height() {
        let up = Elevation::new(10.0).unwrap();
        for theta in [-9.0f32, 0.0, 30.0] {
            let c = Camera::on_orbit(theta, up, 64, 48, DEFAULT_FOV_DEG).unwrap();
            assert!((c.eye.length() - ORBIT_RADIUS).abs() < 1e-5);
            assert!((c.eye.y - ORBIT_RADIUS * 10f32.to_radians().sin()).abs() < 1e-5);
            // The centre is straight ahead, the image's up is as vertical as it can be.
            assert!(close(c.to_world(Vec3::NEG_Z), -c.eye.normalize()));
            assert!(c.to_world(Vec3::X).y.abs() < 1e-6);
            assert!(
                (c.elevation_deg() - 10.0).abs() < 1e-4,
                "{}",
                c.elevation_deg()
            );
            // The orbit about the origin is the source camera turned.
            let t = Camera::orbit_about(Vec3::ZERO, theta, up, 64, 48, DEFAULT_FOV_DEG).unwrap();
            assert!((t.eye - c.eye).length() < 1e-5 && t.to_world.abs_diff_eq(c.to_world, 1e-5));
        }
        // A vertical line through the centre stays in the image's middle column.
        let c = Camera::on_orbit(0.0, up, 64, 48, DEFAULT_FOV_DEG).unwrap();
        for y in [-0.8f32, 0.0, 0.6] {
            let (u, _) = c.project(Vec3::new(0.0, y, 0.0)).unwrap();
            assert!((u - 32.0).abs() < 1e-3, "{u}");
        }
    }

    #[test]
    fn an_elevation_past_45_degrees_is_refused_with_the_range() {
        for bad in [45.5f32, -60.0, f32::NAN, f32::INFINITY] {
            let e = Elevation::new(bad).unwrap_err().to_string();
            assert!(e.contains("±45"), "{e}");
        }
        assert_eq!(Elevation::new(-45.0).unwrap().degrees(), -45.0);
        assert!(Elevation::new(0.0).unwrap().is_level());
    }

    #[test]
    fn projection_inverts_the_pixel_rays() {
        let c = Camera::orbit(5.0, 64, 48, DEFAULT_FOV_DEG).unwrap();
        for (x, y) in [(0.5, 0.5), (31.25, 17.5), (63.9, 47.2)] {
            let p = c.eye + 2.7 * c.to_world(c.ray_cam_at(x, y));
            let (u, v) = c.project(p).unwrap();
            assert!(
                (u - x).abs() < 1e-3 && (v - y).abs() < 1e-3,
                "({x}, {y}) → ({u}, {v})"
            );
        }
        assert_eq!(
            c.project(c.eye - c.to_world(Vec3::NEG_Z)),
            None,
            "behind the eye"
        );
    }

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-6
    }

    #[test]
    fn source_view_looks_down_minus_z_from_plus_z() {
        let c = Camera::orbit(0.0, 4, 3, DEFAULT_FOV_DEG).unwrap();
        assert!(close(c.eye, Vec3::new(0.0, 0.0, 3.0)));
        assert!(close(c.to_world(Vec3::NEG_Z), Vec3::NEG_Z));
        assert!(close(c.to_world(Vec3::X), Vec3::X));
        assert!(close(c.to_world(Vec3::Y), Vec3::Y));
    }

    #[test]
    fn orbit_moves_the_eye_towards_plus_x_for_positive_angles() {
        let c = Camera::orbit(90.0, 4, 3, DEFAULT_FOV_DEG).unwrap();
        assert!(close(c.eye, Vec3::new(3.0, 0.0, 0.0)));
        // Still looking at the centre.
        assert!(close(c.to_world(Vec3::NEG_Z), Vec3::NEG_X));
        assert!(close(
            c.to_camera(c.to_world(Vec3::new(0.3, -0.2, 0.9))),
            Vec3::new(0.3, -0.2, 0.9)
        ));
    }

    #[test]
    fn pixel_rays_follow_the_design_formula() {
        let c = Camera::orbit(0.0, 480, 360, DEFAULT_FOV_DEG).unwrap();
        let t = (DEFAULT_FOV_DEG.to_radians() / 2.0).tan();
        // Column 0's centre is half a pixel in from the left edge at x = −t.
        assert!((c.ndc_x(0) - (-t + t / 480.0)).abs() < 1e-6);
        // Row 0 is at the top: positive y.
        assert!(c.ndc_y(0) > 0.0 && c.ndc_y(359) < 0.0);
        assert!((c.ndc_y(0) + c.ndc_y(359)).abs() < 1e-6);
        let d = c.ray_cam(0, 0);
        assert!((d.length() - 1.0).abs() < 1e-6 && d.x < 0.0 && d.y > 0.0 && d.z < 0.0);
    }

    #[test]
    fn rejects_bad_parameters_with_what_was_expected() {
        let e = Camera::orbit(0.0, 0, 3, 60.0).unwrap_err().to_string();
        assert!(e.contains("at least 1×1"), "{e}");
        let e = Camera::orbit(0.0, 4, 3, 0.0).unwrap_err().to_string();
        assert!(
            e.starts_with("expected a horizontal field of view in (0, 179) degrees"),
            "{e}"
        );
        assert!(Camera::orbit(f32::NAN, 4, 3, 60.0).is_err());
    }
}
