//! The orbit camera and its virtual trackballs.
//!
//! The camera looks at `target` from `distance` away; its orientation is a
//! unit quaternion `orientation` (camera-to-world: the camera's −Z is the
//! view direction, +Y its up), renormalised after every change so that it
//! never drifts off the unit sphere.
//!
//! # Trackballs
//! Screen coordinates are pixels, x right, y down. A circle of radius `R`
//! sits at the screen centre `O = (w/2, h/2)`. A mouse point becomes
//! `P = (x − Ox, Oy − y, z)` in camera space (y up, z toward the viewer):
//!
//! - [`TrackballMode::Seed`] — the lecture's algorithm exactly: `z = √(R² − dx² − dy²)`
//!   (0 outside the circle), axis `(P0 − O) × (P1 − O)`, angle `k·|P1 − P0|`,
//!   applied incrementally with `P0 ← P1` on every move (path-dependent).
//! - [`TrackballMode::Arcball`] — Shoemake 1992: points on the unit sphere
//!   (outside the circle: on its rim); the rotation from the drag's start is
//!   the quaternion `P1 P0*` (twice the arc angle), so the result depends only
//!   on the start and current points (path-independent).
//! - [`TrackballMode::Bell`] — Bell's trackball: the sphere where `r² ≤ R²/2`,
//!   the hyperbolic sheet `z = R²/(2r)` outside, so there is no jump at the rim;
//!   incremental like the seed, angle `2·asin(|P1 − P0| / 2R)` (as trackball.c).
//!
//! A drag rotates the *scene* by the trackball rotation `Q` (in camera
//! space); the camera therefore turns by `Q⁻¹` about the target:
//! `orientation ← orientation · Q⁻¹`.

use glam::{DMat4, DQuat, DVec2, DVec3};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum TrackballMode {
    /// The lecture's incremental trackball.
    #[default]
    Seed,
    /// Shoemake's arcball (path-independent).
    Arcball,
    /// Bell's sphere + hyperbolic sheet.
    Bell,
}

impl TrackballMode {
    pub fn next(self) -> TrackballMode {
        match self {
            TrackballMode::Seed => TrackballMode::Arcball,
            TrackballMode::Arcball => TrackballMode::Bell,
            TrackballMode::Bell => TrackballMode::Seed,
        }
    }
}

/// A trackball over a `width × height` viewport.
#[derive(Debug, Clone)]
pub struct Trackball {
    pub mode: TrackballMode,
    pub width: f64,
    pub height: f64,
    /// Radius of the trackball circle as a fraction of `min(width, height) / 2`.
    pub radius_fraction: f64,
    /// Seed mode gain: radians per pixel of `|P1 − P0|`.
    pub gain: f64,
    drag: Option<Drag>,
}

#[derive(Debug, Clone, Copy)]
struct Drag {
    /// The previous point (seed, Bell) or the drag's first point (arcball).
    p0: DVec3,
    /// Camera orientation when the drag started (arcball).
    start: DQuat,
}

impl Trackball {
    pub fn new(mode: TrackballMode, width: f64, height: f64) -> Trackball {
        Trackball {
            mode,
            width,
            height,
            radius_fraction: 0.9,
            gain: 0.006,
            drag: None,
        }
    }

    pub fn resize(&mut self, width: f64, height: f64) {
        self.width = width;
        self.height = height;
    }

    pub fn radius(&self) -> f64 {
        (self.width.min(self.height) * 0.5 * self.radius_fraction).max(1.0)
    }

    /// The mouse point in camera space, per mode (see module docs).
    pub fn project(&self, mouse: DVec2) -> DVec3 {
        let r = self.radius();
        let d = DVec2::new(mouse.x - self.width * 0.5, self.height * 0.5 - mouse.y);
        let r2 = d.length_squared();
        match self.mode {
            TrackballMode::Seed => DVec3::new(d.x, d.y, (r * r - r2).max(0.0).sqrt()),
            TrackballMode::Arcball => {
                let d = d / r;
                let l2 = d.length_squared();
                if l2 > 1.0 {
                    (d / l2.sqrt()).extend(0.0)
                } else {
                    d.extend((1.0 - l2).sqrt())
                }
            }
            TrackballMode::Bell => {
                let z = if r2 <= r * r * 0.5 {
                    (r * r - r2).sqrt()
                } else {
                    r * r / (2.0 * r2.sqrt())
                };
                DVec3::new(d.x, d.y, z)
            }
        }
    }

    pub fn begin(&mut self, mouse: DVec2, orientation: DQuat) {
        self.drag = Some(Drag {
            p0: self.project(mouse),
            start: orientation,
        });
    }

    pub fn end(&mut self) {
        self.drag = None;
    }

    pub fn dragging(&self) -> bool {
        self.drag.is_some()
    }

    /// The scene rotation (camera space) for a move from `p0` to `p1`.
    pub fn rotation(&self, p0: DVec3, p1: DVec3) -> DQuat {
        match self.mode {
            TrackballMode::Seed => {
                let axis = p0.cross(p1);
                let angle = self.gain * (p1 - p0).length();
                match axis.try_normalize() {
                    Some(a) if angle > 0.0 => DQuat::from_axis_angle(a, angle),
                    _ => DQuat::IDENTITY,
                }
            }
            TrackballMode::Arcball => {
                // P1 P0* for pure quaternions: (P0·P1, P0 × P1).
                let v = p0.cross(p1);
                DQuat::from_xyzw(v.x, v.y, v.z, p0.dot(p1)).normalize()
            }
            TrackballMode::Bell => {
                let axis = p0.cross(p1);
                let t = ((p1 - p0).length() / (2.0 * self.radius())).clamp(-1.0, 1.0);
                let angle = 2.0 * t.asin();
                match axis.try_normalize() {
                    Some(a) if angle > 0.0 => DQuat::from_axis_angle(a, angle),
                    _ => DQuat::IDENTITY,
                }
            }
        }
    }

    /// Moves the drag to `mouse`; returns the new camera orientation.
    pub fn drag_to(&mut self, mouse: DVec2, orientation: DQuat) -> DQuat {
        let Some(drag) = self.drag else {
            return orientation;
        };
        let p1 = self.project(mouse);
        match self.mode {
            TrackballMode::Arcball => {
                let q = self.rotation(drag.p0, p1);
                (drag.start * q.inverse()).normalize()
            }
            _ => {
                let q = self.rotation(drag.p0, p1);
                self.drag = Some(Drag { p0: p1, ..drag });
                (orientation * q.inverse()).normalize()
            }
        }
    }
}

/// The orbit camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub target: DVec3,
    pub distance: f64,
    /// Camera-to-world rotation.
    pub orientation: DQuat,
    /// Vertical field of view, radians.
    pub fov_y: f64,
}

impl Camera {
    /// Looking at the origin from +Z, slightly above.
    pub fn new() -> Camera {
        Camera {
            target: DVec3::ZERO,
            distance: 10.0,
            orientation: DQuat::from_rotation_y(0.55) * DQuat::from_rotation_x(-0.42),
            fov_y: 45f64.to_radians(),
        }
    }

    pub fn eye(&self) -> DVec3 {
        self.target + self.orientation * DVec3::new(0.0, 0.0, self.distance)
    }

    /// From an eye position, a target and an up vector.
    pub fn look_at(eye: DVec3, target: DVec3, up: DVec3) -> Option<Camera> {
        let back = (eye - target).try_normalize()?;
        let right = up.cross(back).try_normalize()?;
        let up = back.cross(right);
        let m = glam::DMat3::from_cols(right, up, back);
        Some(Camera {
            target,
            distance: (eye - target).length(),
            orientation: DQuat::from_mat3(&m).normalize(),
            fov_y: 45f64.to_radians(),
        })
    }

    /// Frames the sphere around the box `lo..hi` (a view from the front and above).
    pub fn fit(&mut self, lo: DVec3, hi: DVec3) {
        if !(lo.is_finite() && hi.is_finite()) || lo.cmpgt(hi).any() {
            return;
        }
        self.target = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(1e-3);
        self.distance = radius / (self.fov_y * 0.5).sin() * 1.1;
    }

    /// Frames the box `lo..hi` tightly for a viewport of `aspect` (width /
    /// height) from the current orientation: the closest distance at which
    /// every corner of the box is inside the view, plus 5 %.
    pub fn fit_view(&mut self, lo: DVec3, hi: DVec3, aspect: f64) {
        self.fit(lo, hi);
        if !self.target.is_finite() || !aspect.is_finite() || aspect <= 0.0 {
            return;
        }
        let tan_v = (self.fov_y * 0.5).tan();
        let tan_h = tan_v * aspect;
        let inv = self.orientation.inverse();
        let mut d: f64 = 1e-3;
        for k in 0..8 {
            let corner = DVec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            // Camera-space offset from the target (+z towards the viewer).
            let c = inv * (corner - self.target);
            d = d.max(c.z + c.x.abs() / tan_h).max(c.z + c.y.abs() / tan_v);
        }
        self.distance = d * 1.05;
    }

    /// The ray from the eye through point `(px, py)` of a `width × height`
    /// viewport (pixels, y down): origin and unit direction, matching
    /// [`Camera::projection`].
    pub fn ray(&self, px: f64, py: f64, width: f64, height: f64) -> (DVec3, DVec3) {
        let tan_v = (self.fov_y * 0.5).tan();
        let aspect = width / height.max(1.0);
        let x = (2.0 * px / width.max(1.0) - 1.0) * tan_v * aspect;
        let y = (1.0 - 2.0 * py / height.max(1.0)) * tan_v;
        (
            self.eye(),
            (self.orientation * DVec3::new(x, y, -1.0)).normalize(),
        )
    }

    pub fn view(&self) -> DMat4 {
        DMat4::from_rotation_translation(self.orientation, self.eye()).inverse()
    }

    /// Perspective projection into WGSL clip space (y up, depth 0..1). The
    /// shaders are WGSL; naga's SPIR-V output flips y into Vulkan's
    /// convention (`ADJUST_COORDINATE_SPACE`), so no flip belongs here.
    pub fn projection(&self, aspect: f64) -> DMat4 {
        let near = (self.distance * 0.01).max(1e-4);
        let far = self.distance * 100.0 + 1.0;
        let f = 1.0 / (self.fov_y * 0.5).tan();
        // Right-handed, looking down −Z; columns of the matrix.
        #[rustfmt::skip]
        let m = DMat4::from_cols_array(&[
            f / aspect, 0.0, 0.0, 0.0,
            0.0, f, 0.0, 0.0,
            0.0, 0.0, far / (near - far), -1.0,
            0.0, 0.0, near * far / (near - far), 0.0,
        ]);
        m
    }

    /// Moves the target by a drag of `dx, dy` pixels in a viewport `height` high.
    pub fn pan(&mut self, dx: f64, dy: f64, height: f64) {
        let per_pixel = 2.0 * self.distance * (self.fov_y * 0.5).tan() / height.max(1.0);
        let right = self.orientation * DVec3::X;
        let up = self.orientation * DVec3::Y;
        self.target += (-right * dx + up * dy) * per_pixel;
    }

    /// Zooms by `steps` (wheel notches; positive is closer).
    pub fn zoom(&mut self, steps: f64) {
        self.distance = (self.distance * (-0.15 * steps).exp()).clamp(1e-3, 1e7);
    }

    /// Parses `--camera`: `eye=X,Y,Z;target=X,Y,Z[;up=X,Y,Z]` or
    /// `quat=X,Y,Z,W;distance=D[;target=X,Y,Z]`.
    pub fn parse(spec: &str) -> Result<Camera, String> {
        let mut fields = std::collections::HashMap::new();
        for part in spec.split(';').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| format!("--camera {spec:?}: {part:?} is not KEY=VALUE"))?;
            let nums: Result<Vec<f64>, _> = v.split(',').map(|x| x.trim().parse::<f64>()).collect();
            let nums =
                nums.map_err(|_| format!("--camera {spec:?}: {k} needs numbers, got {v:?}"))?;
            if nums.iter().any(|x| !x.is_finite()) {
                return Err(format!("--camera {spec:?}: {k} has a non-finite number"));
            }
            fields.insert(k.to_string(), nums);
        }
        let v3 = |k: &str| -> Result<Option<DVec3>, String> {
            match fields.get(k) {
                None => Ok(None),
                Some(n) if n.len() == 3 => Ok(Some(DVec3::new(n[0], n[1], n[2]))),
                Some(n) => Err(format!("--camera: {k} needs 3 numbers, got {}", n.len())),
            }
        };
        for k in fields.keys() {
            if !["eye", "target", "up", "quat", "distance"].contains(&k.as_str()) {
                return Err(format!(
                    "--camera: unknown key {k:?} (eye, target, up, quat, distance)"
                ));
            }
        }
        let target = v3("target")?.unwrap_or(DVec3::ZERO);
        if let Some(eye) = v3("eye")? {
            let up = v3("up")?.unwrap_or(DVec3::Y);
            return Camera::look_at(eye, target, up).ok_or_else(|| {
                format!("--camera {spec:?}: eye equals target, or up is parallel to the view")
            });
        }
        let q = fields
            .get("quat")
            .ok_or_else(|| format!("--camera {spec:?}: give eye=… or quat=…;distance=…"))?;
        if q.len() != 4 {
            return Err("--camera: quat needs 4 numbers (x, y, z, w)".into());
        }
        let q = DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
        if q.length() < 1e-12 {
            return Err("--camera: quat has zero length".into());
        }
        let distance = match fields.get("distance") {
            Some(d) if d.len() == 1 && d[0] > 0.0 => d[0],
            _ => return Err("--camera: quat needs distance=D (positive)".into()),
        };
        Ok(Camera {
            target,
            distance,
            orientation: q.normalize(),
            fov_y: 45f64.to_radians(),
        })
    }
}

impl Default for Camera {
    fn default() -> Camera {
        Camera::new()
    }
}
