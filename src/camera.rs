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

use glam::{DAffine3, DMat3, DMat4, DQuat, DVec2, DVec3};

/// A scene's camera projection (glTF 2.0 §3.10.2-3), into the same clip
/// space as [`Camera::projection`] (right-handed, looking down −Z, depth
/// 0..1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lens {
    /// `aspect`: width / height, or the viewport's when `None`; `zfar`
    /// `None` is infinite.
    Perspective {
        yfov: f64,
        aspect: Option<f64>,
        znear: f64,
        zfar: Option<f64>,
    },
    /// Half the view's width and height, in scene units.
    Orthographic {
        xmag: f64,
        ymag: f64,
        znear: f64,
        zfar: f64,
    },
}

impl Lens {
    /// The projection for a viewport of `aspect` (width / height), used
    /// only where the lens fixes none.
    pub fn projection(&self, aspect: f64) -> DMat4 {
        match *self {
            Lens::Perspective {
                yfov,
                aspect: fixed,
                znear: n,
                zfar,
            } => {
                let f = 1.0 / (yfov * 0.5).tan();
                let a = fixed.unwrap_or(aspect);
                // Infinite far plane: the finite matrix's limit as far → ∞.
                let (m22, m32) = match zfar {
                    Some(far) => (far / (n - far), n * far / (n - far)),
                    None => (-1.0, -n),
                };
                #[rustfmt::skip]
                let m = DMat4::from_cols_array(&[
                    f / a, 0.0, 0.0, 0.0,
                    0.0, f, 0.0, 0.0,
                    0.0, 0.0, m22, -1.0,
                    0.0, 0.0, m32, 0.0,
                ]);
                m
            }
            Lens::Orthographic {
                xmag,
                ymag,
                znear: n,
                zfar: far,
            } => {
                #[rustfmt::skip]
                let m = DMat4::from_cols_array(&[
                    1.0 / xmag, 0.0, 0.0, 0.0,
                    0.0, 1.0 / ymag, 0.0, 0.0,
                    0.0, 0.0, 1.0 / (n - far), 0.0,
                    0.0, 0.0, n / (n - far), 1.0,
                ]);
                m
            }
        }
    }

    /// What is wrong with the lens, if anything (glTF 2.0's constraints:
    /// finite values, `yfov` in (0, π), `znear` > 0 for a perspective and
    /// ≥ 0 for an orthographic one, `zfar` > `znear`, magnifications and
    /// an aspect ratio that are not zero).
    pub fn problem(&self) -> Option<String> {
        let finite = |x: f64| x.is_finite();
        match *self {
            Lens::Perspective {
                yfov,
                aspect,
                znear,
                zfar,
            } => {
                if !(finite(yfov) && yfov > 0.0 && yfov < std::f64::consts::PI) {
                    return Some(format!("yfov {yfov} is not in (0, π)"));
                }
                if let Some(a) = aspect.filter(|a| !(finite(*a) && *a > 0.0)) {
                    return Some(format!("aspectRatio {a} is not positive"));
                }
                if !(finite(znear) && znear > 0.0) {
                    return Some(format!("znear {znear} is not positive"));
                }
                if let Some(f) = zfar.filter(|f| !(finite(*f) && *f > znear)) {
                    return Some(format!("zfar {f} is not beyond znear {znear}"));
                }
                None
            }
            Lens::Orthographic {
                xmag,
                ymag,
                znear,
                zfar,
            } => {
                for (what, m) in [("xmag", xmag), ("ymag", ymag)] {
                    if !finite(m) || m == 0.0 {
                        return Some(format!("{what} {m} is zero or not finite"));
                    }
                }
                if !(finite(znear) && znear >= 0.0) {
                    return Some(format!("znear {znear} is negative or not finite"));
                }
                if !(finite(zfar) && zfar > znear) {
                    return Some(format!("zfar {zfar} is not beyond znear {znear}"));
                }
                None
            }
        }
    }

    /// One line: the kind and its numbers (as the file's f32s print).
    pub fn describe(&self) -> String {
        let n = |x: f64| x as f32;
        match *self {
            Lens::Perspective {
                yfov,
                aspect,
                znear,
                zfar,
            } => format!(
                "perspective, yfov {:.2}°, aspect {}, znear {}, zfar {}",
                yfov.to_degrees(),
                aspect.map_or("of the viewport".into(), |a| n(a).to_string()),
                n(znear),
                zfar.map_or("infinite".into(), |f| n(f).to_string())
            ),
            Lens::Orthographic {
                xmag,
                ymag,
                znear,
                zfar,
            } => format!(
                "orthographic, xmag {}, ymag {}, znear {}, zfar {}",
                n(xmag),
                n(ymag),
                n(znear),
                n(zfar)
            ),
        }
    }
}

/// A camera of the scene file (glTF `cameras[i]`), placed by the nodes
/// that name it.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneCamera {
    pub name: Option<String>,
    pub lens: Lens,
}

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
    /// A scene camera's projection; `None`: the orbit camera's (`fov_y`,
    /// near and far planes from `distance`).
    pub lens: Option<Lens>,
}

impl Camera {
    /// Looking at the origin from +Z, slightly above.
    pub fn new() -> Camera {
        Camera {
            target: DVec3::ZERO,
            distance: 10.0,
            orientation: DQuat::from_rotation_y(0.55) * DQuat::from_rotation_x(-0.42),
            fov_y: 45f64.to_radians(),
            lens: None,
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
            lens: None,
        })
    }

    /// A scene camera placed at `world` (its node's world transform: the
    /// lens looks down local −Z with +Y up, glTF 2.0 §3.10.1; scale and
    /// shear are dropped by orthonormalising), orbiting a target
    /// `distance` ahead. `None` where the world is degenerate.
    pub fn from_world(world: &DAffine3, lens: Lens, distance: f64) -> Option<Camera> {
        let m = world.matrix3;
        let x = m.x_axis.try_normalize()?;
        let y = (m.y_axis - x * x.dot(m.y_axis)).try_normalize()?;
        let z = x.cross(y);
        let eye = world.translation;
        if !(eye.is_finite() && distance.is_finite() && distance > 0.0) {
            return None;
        }
        let orientation = DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize();
        let fov_y = match lens {
            Lens::Perspective { yfov, .. } => yfov,
            Lens::Orthographic { .. } => 45f64.to_radians(),
        };
        Some(Camera {
            target: eye - z * distance,
            distance,
            orientation,
            fov_y,
            lens: Some(lens),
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
        let nx = 2.0 * px / width.max(1.0) - 1.0;
        let ny = 1.0 - 2.0 * py / height.max(1.0);
        let mut tan_v = (self.fov_y * 0.5).tan();
        let mut aspect = width / height.max(1.0);
        match self.lens {
            // Parallel rays, from the pixel's point on the eye's plane.
            Some(Lens::Orthographic { xmag, ymag, .. }) => {
                let origin = self.eye() + self.orientation * DVec3::new(nx * xmag, ny * ymag, 0.0);
                return (origin, (self.orientation * DVec3::NEG_Z).normalize());
            }
            Some(Lens::Perspective {
                yfov, aspect: a, ..
            }) => {
                tan_v = (yfov * 0.5).tan();
                aspect = a.unwrap_or(aspect);
            }
            None => {}
        }
        let x = nx * tan_v * aspect;
        let y = ny * tan_v;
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
        if let Some(lens) = &self.lens {
            return lens.projection(aspect);
        }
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
            lens: None,
        })
    }
}

impl Default for Camera {
    fn default() -> Camera {
        Camera::new()
    }
}

/// `--camera gltf:N` or `--camera gltf:NAME`: the key after `gltf:`.
pub fn scene_camera_key(spec: &str) -> Option<&str> {
    spec.strip_prefix("gltf:")
}

/// A scene camera at its node's world `world` ([`Camera::from_world`]),
/// orbiting the point ahead nearest the centre of `bounds` (or one unit
/// ahead without bounds): the target a drag turns about.
pub fn scene_camera_at(
    world: &DAffine3,
    lens: Lens,
    bounds: Option<(DVec3, DVec3)>,
) -> Option<Camera> {
    let mut distance = 1.0;
    if let Some((lo, hi)) = bounds {
        let forward = (world.matrix3 * DVec3::NEG_Z).try_normalize()?;
        let ahead = ((lo + hi) * 0.5 - world.translation).dot(forward);
        let extent = (hi - lo).length().max(1e-3);
        distance = if ahead > 1e-3 * extent { ahead } else { extent };
    }
    Camera::from_world(world, lens, distance)
}
