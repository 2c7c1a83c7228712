//! Camera observations: RGB, depth and instance segmentation with the camera's intrinsics and pose.

use std::collections::BTreeMap;

use nalgebra::Isometry3;

use crate::{AgentPose, CoreError};

/// Pinhole intrinsics in pixels. The camera frame is x right, y up, z forward (metres); pixel
/// (col, row) has row 0 at the top and its centre at (col + 0.5, row + 0.5), so the camera-frame
/// direction through it is ((col + 0.5 − cx) / fx, −(row + 0.5 − cy) / fy, 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point column, pixels.
    pub cx: f64,
    /// Principal point row, pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

impl Intrinsics {
    /// Square-pixel intrinsics for a `width` × `height` image with horizontal field of view
    /// `hfov_deg` degrees and the principal point at the image centre.
    pub fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> Self {
        let fx = (f64::from(width) / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        Intrinsics {
            fx,
            fy: fx,
            cx: f64::from(width) / 2.0,
            cy: f64::from(height) / 2.0,
            width,
            height,
        }
    }

    /// The camera-frame point (metres) seen at pixel centre (`col`, `row`) at planar depth
    /// `depth_m` (the camera-frame z).
    pub fn unproject(&self, col: u32, row: u32, depth_m: f64) -> [f64; 3] {
        let u = f64::from(col) + 0.5;
        let v = f64::from(row) + 0.5;
        [
            (u - self.cx) / self.fx * depth_m,
            -(v - self.cy) / self.fy * depth_m,
            depth_m,
        ]
    }
}

/// One camera frame. Buffers are row-major, `height` rows of `width` pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// RGB, 3 bytes a pixel (`width * height * 3` bytes).
    pub rgb: Vec<u8>,
    /// Planar depth (camera-frame z) in metres a pixel; 0.0 where nothing was hit.
    pub depth_m: Vec<f32>,
    /// Instance id a pixel; 0 where nothing was hit. Ids are the scene's object ids.
    pub instance: Vec<u32>,
    /// The object type of every instance id present in `instance` (the ground-truth labels a
    /// segmentation sensor gives).
    pub instance_types: BTreeMap<u32, String>,
    /// The camera intrinsics.
    pub intrinsics: Intrinsics,
    /// Maps camera-frame points (x right, y up, z forward; metres) to the world frame.
    pub world_from_camera: Isometry3<f64>,
    /// The agent's pose when the frame was taken.
    pub agent_pose: AgentPose,
}

impl Frame {
    /// This frame seen from a frame whose origin is the world's floor point (x, z) =
    /// `origin_xz`, axes unchanged (a translation along the floor): `world_from_camera` and
    /// `agent_pose` are moved by −`origin_xz`; the images are untouched.
    pub fn relative_to(mut self, origin_xz: [f64; 2]) -> Frame {
        let t = &mut self.world_from_camera.translation.vector;
        t.x -= origin_xz[0];
        t.z -= origin_xz[1];
        self.agent_pose = self.agent_pose.relative_to(origin_xz);
        self
    }

    /// Checks the buffer sizes against the shape and the depth values (finite, non-negative);
    /// the error names the first thing wrong.
    pub fn validate(&self) -> Result<(), CoreError> {
        let pixels = (self.width as usize) * (self.height as usize);
        if self.width == 0 || self.height == 0 {
            return Err(CoreError::invalid_argument(format!(
                "frame shape {}x{} is empty",
                self.width, self.height
            )));
        }
        if self.rgb.len() != pixels * 3 {
            return Err(CoreError::invalid_argument(format!(
                "rgb has {} bytes but a {}x{} frame needs {}",
                self.rgb.len(),
                self.width,
                self.height,
                pixels * 3
            )));
        }
        if self.depth_m.len() != pixels {
            return Err(CoreError::invalid_argument(format!(
                "depth has {} values but a {}x{} frame needs {}",
                self.depth_m.len(),
                self.width,
                self.height,
                pixels
            )));
        }
        if self.instance.len() != pixels {
            return Err(CoreError::invalid_argument(format!(
                "segmentation has {} values but a {}x{} frame needs {}",
                self.instance.len(),
                self.width,
                self.height,
                pixels
            )));
        }
        if self.intrinsics.width != self.width || self.intrinsics.height != self.height {
            return Err(CoreError::invalid_argument(format!(
                "intrinsics are for {}x{} but the frame is {}x{}",
                self.intrinsics.width, self.intrinsics.height, self.width, self.height
            )));
        }
        // Finite and >= 0 is `0 <= d < inf` (NaN fails it). In the bits: +0.0 up to the
        // largest finite value are the patterns below +inf's (0x7f80_0000), and -0.0
        // (0x8000_0000) compares equal to 0; every other pattern is negative, infinite or NaN.
        // A branch-free pass over the integers first (it vectorises; the float comparisons
        // ran three times slower), the position of the first bad value only when there is one.
        let bad = self.depth_m.iter().fold(0u32, |acc, &d| {
            let bits = d.to_bits();
            acc | u32::from((bits >= 0x7f80_0000) & (bits != 0x8000_0000))
        }) != 0;
        if let Some(i) = bad
            .then(|| self.depth_m.iter().position(|d| !d.is_finite() || *d < 0.0))
            .flatten()
        {
            return Err(CoreError::invalid_argument(format!(
                "depth at pixel (col {}, row {}) is {} (must be finite and >= 0)",
                i % self.width as usize,
                i / self.width as usize,
                self.depth_m[i]
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(width: u32, height: u32) -> Frame {
        let n = (width * height) as usize;
        Frame {
            width,
            height,
            rgb: vec![0; n * 3],
            depth_m: vec![1.0; n],
            instance: vec![0; n],
            instance_types: BTreeMap::new(),
            intrinsics: Intrinsics::from_hfov(width, height, 90.0),
            world_from_camera: Isometry3::identity(),
            agent_pose: AgentPose::new(0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn intrinsics_for_90_degrees() {
        let k = Intrinsics::from_hfov(300, 300, 90.0);
        assert!((k.fx - 150.0).abs() < 1e-9);
        assert_eq!(k.cx, 150.0);
        let p = k.unproject(299, 0, 2.0);
        assert!((p[0] - (149.5 / 150.0) * 2.0).abs() < 1e-12);
        assert!((p[1] - (149.5 / 150.0) * 2.0).abs() < 1e-12);
    }

    #[test]
    fn validation_names_what_is_wrong() {
        assert!(frame(4, 3).validate().is_ok());
        let mut f = frame(4, 3);
        f.rgb.pop();
        assert!(f.validate().unwrap_err().message.contains("rgb"));
        let mut f = frame(4, 3);
        f.depth_m[5] = f32::NAN;
        let e = f.validate().unwrap_err();
        assert!(e.message.contains("col 1, row 1"), "{}", e.message);
    }

    #[test]
    fn depth_is_checked_as_finite_and_not_negative_at_the_edges() {
        let depth_ok = |d: f32| {
            let mut f = frame(4, 3);
            f.depth_m[11] = d;
            f.validate().is_ok()
        };
        for good in [0.0, -0.0, f32::MIN_POSITIVE, 1e-45, 3.5, f32::MAX] {
            assert!(depth_ok(good), "{good:e} should be accepted");
        }
        let negative_nan = f32::from_bits(0xffc0_0000);
        for bad in [
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            negative_nan,
            -1e-45,
            -2.0,
            f32::MIN,
        ] {
            assert!(!depth_ok(bad), "{bad:e} should be rejected");
        }
    }
}
