//! The agent's pose on the floor plane.

use serde::{Deserialize, Serialize};

/// Where the agent stands and where its camera points, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AgentPose {
    /// World x of the agent's centre, metres.
    pub x: f64,
    /// World z of the agent's centre, metres.
    pub z: f64,
    /// Rotation about +y, degrees in [0, 360); 0 faces +z, 90 faces +x.
    pub yaw_deg: f64,
    /// Camera pitch, degrees; positive looks down.
    pub horizon_deg: f64,
}

impl AgentPose {
    /// A pose at (`x`, `z`) metres with `yaw_deg` and a level camera.
    pub fn new(x: f64, z: f64, yaw_deg: f64) -> Self {
        AgentPose {
            x,
            z,
            yaw_deg: normalize_yaw_deg(yaw_deg),
            horizon_deg: 0.0,
        }
    }

    /// This pose seen from a frame whose origin is the floor point (x, z) = `origin_xz`, axes
    /// unchanged: the position moved by −`origin_xz`, yaw and horizon kept.
    pub fn relative_to(self, origin_xz: [f64; 2]) -> AgentPose {
        AgentPose {
            x: self.x - origin_xz[0],
            z: self.z - origin_xz[1],
            ..self
        }
    }

    /// The pose whose [`AgentPose::relative_to`] `origin_xz` is this one: the position moved
    /// by +`origin_xz`, yaw and horizon kept.
    pub fn from_relative(self, origin_xz: [f64; 2]) -> AgentPose {
        AgentPose {
            x: self.x + origin_xz[0],
            z: self.z + origin_xz[1],
            ..self
        }
    }

    /// Unit vector (x, z) the agent faces on the floor plane.
    pub fn forward_xz(&self) -> [f64; 2] {
        let yaw = self.yaw_deg.to_radians();
        [yaw.sin(), yaw.cos()]
    }

    /// Planar (x–z) Euclidean distance in metres to the point (`x`, `z`).
    pub fn distance_xz(&self, x: f64, z: f64) -> f64 {
        ((self.x - x).powi(2) + (self.z - z).powi(2)).sqrt()
    }

    /// Whether every field is a finite number.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite()
            && self.z.is_finite()
            && self.yaw_deg.is_finite()
            && self.horizon_deg.is_finite()
    }
}

/// `yaw_deg` brought into [0, 360), with values within 1e-9 of 360 mapped to 0.
pub fn normalize_yaw_deg(yaw_deg: f64) -> f64 {
    let y = yaw_deg.rem_euclid(360.0);
    if (360.0 - y).abs() < 1e-9 || y.abs() < 1e-9 {
        0.0
    } else {
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_follows_ai2thor_yaw() {
        let f0 = AgentPose::new(0.0, 0.0, 0.0).forward_xz();
        assert!((f0[0]).abs() < 1e-12 && (f0[1] - 1.0).abs() < 1e-12);
        let f90 = AgentPose::new(0.0, 0.0, 90.0).forward_xz();
        assert!((f90[0] - 1.0).abs() < 1e-12 && f90[1].abs() < 1e-12);
        assert_eq!(normalize_yaw_deg(-30.0), 330.0);
        assert_eq!(normalize_yaw_deg(720.0), 0.0);
    }
}
