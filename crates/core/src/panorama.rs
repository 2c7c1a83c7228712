//! A panorama on its way from the simulator to MASMap, kept in the form it arrived in.
//!
//! Over gRPC the orchestrator receives a panorama's frames from the simulator and sends them on
//! to the mapping service. Decoding the twelve frames and coding them again costs more than
//! everything else the relay does, and the orchestrator itself looks at the frames only now
//! and then (a target already in reach in one of the views). A [`Panorama`] therefore holds
//! the frames as the transport delivered them, decodes them only when someone asks for
//! [`Panorama::frames`], and lets the next transport find the form it can pass on unchanged
//! ([`Panorama::wire`]). In one process it simply holds the frames.

use std::any::Any;
use std::fmt;
use std::sync::{Arc, OnceLock};

use crate::{CoreError, Frame};

/// Decodes the transport's form a panorama holds (the errors say what was malformed).
type Decode = dyn Fn() -> Result<Vec<Frame>, CoreError> + Send + Sync;

/// A panorama's frames (camera frames in the world frame, as [`Frame`] says), decoded on first
/// use when they arrived in a transport's form. Cloning shares the frames. The default is a
/// panorama of no frames.
#[derive(Clone, Default)]
pub struct Panorama {
    /// The transport's form and its decoder; `None`: the frames were given decoded.
    wire: Option<(Arc<dyn Any + Send + Sync>, Arc<Decode>)>,
    /// The floor point (x, z) the transport's form is seen from ([`Panorama::relative_to`]):
    /// its decoded frames are moved by −`wire_origin_xz` ([`Frame::relative_to`]), and a
    /// transport passing the form on moves its poses so too.
    wire_origin_xz: [f64; 2],
    /// The decoded frames, or why they could not be decoded (set once).
    frames: Arc<OnceLock<Result<Vec<Frame>, CoreError>>>,
}

impl Panorama {
    /// A panorama of frames already decoded (in one process).
    pub fn from_frames(frames: Vec<Frame>) -> Self {
        Panorama {
            wire: None,
            wire_origin_xz: [0.0, 0.0],
            frames: Arc::new(OnceLock::from(Ok(frames))),
        }
    }

    /// A panorama in a transport's form `wire`, which `decode` turns into frames the first time
    /// [`Panorama::frames`] is called (its errors are returned then, and every time after).
    pub fn from_wire<W: Any + Send + Sync>(
        wire: W,
        decode: impl Fn(&W) -> Result<Vec<Frame>, CoreError> + Send + Sync + 'static,
    ) -> Self {
        let wire = Arc::new(wire);
        let held = Arc::clone(&wire);
        let decode: Arc<Decode> = Arc::new(move || decode(&held));
        Panorama {
            wire: Some((wire, decode)),
            wire_origin_xz: [0.0, 0.0],
            frames: Arc::new(OnceLock::new()),
        }
    }

    /// The frames, decoded now if they have not been yet; an error when the transport's form
    /// does not decode.
    pub fn frames(&self) -> Result<&[Frame], CoreError> {
        let decoded = self.frames.get_or_init(|| match &self.wire {
            Some((_, decode)) => decode().map(|frames| {
                frames
                    .into_iter()
                    .map(|f| f.relative_to(self.wire_origin_xz))
                    .collect()
            }),
            // Only the default panorama has neither frames nor a wire form.
            None => Ok(Vec::new()),
        });
        match decoded {
            Ok(frames) => Ok(frames),
            Err(e) => Err(e.clone()),
        }
    }

    /// The frames, owned: taken without a copy when no clone of this panorama shares them.
    pub fn into_frames(self) -> Result<Vec<Frame>, CoreError> {
        self.frames()?;
        match Arc::try_unwrap(self.frames) {
            Ok(lock) => lock.into_inner().unwrap_or_else(|| Ok(Vec::new())),
            Err(shared) => match shared.get() {
                Some(Ok(frames)) => Ok(frames.clone()),
                Some(Err(e)) => Err(e.clone()),
                None => Ok(Vec::new()),
            },
        }
    }

    /// This panorama seen from a frame whose origin is the floor point `origin_xz` of its own
    /// ([`Frame::relative_to`] of every frame). A panorama in a transport's form keeps that
    /// form, undecoded, with [`Panorama::wire_origin_xz`] set; moving it a second time decodes
    /// it.
    pub fn relative_to(self, origin_xz: [f64; 2]) -> Panorama {
        match self.wire {
            Some(wire) if self.wire_origin_xz == [0.0, 0.0] && !self.is_decoded() => Panorama {
                wire: Some(wire),
                wire_origin_xz: origin_xz,
                frames: Arc::new(OnceLock::new()),
            },
            wire => match (Panorama { wire, ..self }).into_frames() {
                Ok(frames) => Panorama::from_frames(
                    frames
                        .into_iter()
                        .map(|f| f.relative_to(origin_xz))
                        .collect(),
                ),
                Err(e) => Panorama {
                    wire: None,
                    wire_origin_xz: [0.0, 0.0],
                    frames: Arc::new(OnceLock::from(Err(e))),
                },
            },
        }
    }

    /// The floor point the transport's form ([`Panorama::wire`]) is seen from: a transport
    /// passing the form on moves its poses by −this, as [`Frame::relative_to`] does.
    pub fn wire_origin_xz(&self) -> [f64; 2] {
        self.wire_origin_xz
    }

    /// The transport's form, when the panorama arrived as a `W` (for a transport of the same
    /// kind to pass on without decoding); `None` otherwise.
    pub fn wire<W: Any>(&self) -> Option<&W> {
        self.wire.as_ref().and_then(|(w, _)| w.downcast_ref::<W>())
    }

    /// Whether the frames have been decoded (or were given decoded).
    pub fn is_decoded(&self) -> bool {
        self.frames.get().is_some()
    }
}

impl fmt::Debug for Panorama {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let frames = match self.frames.get() {
            Some(Ok(frames)) => format!("{} frames", frames.len()),
            Some(Err(e)) => format!("undecodable: {}", e.message),
            None => "not decoded yet".to_string(),
        };
        f.debug_struct("Panorama")
            .field("frames", &frames)
            .field("wire", &self.wire.is_some())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicUsize, Ordering};

    use super::*;

    fn frame(width: u32) -> Frame {
        let n = width as usize * 2;
        Frame {
            width,
            height: 2,
            rgb: vec![0; n * 3],
            depth_m: vec![1.0; n],
            instance: vec![0; n],
            instance_types: Default::default(),
            intrinsics: crate::Intrinsics::from_hfov(width, 2, 90.0),
            world_from_camera: nalgebra::Isometry3::identity(),
            agent_pose: crate::AgentPose::new(0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn decoded_frames_are_given_back_and_have_no_wire_form() {
        let p = Panorama::from_frames(vec![frame(3), frame(4)]);
        assert!(p.is_decoded());
        assert_eq!(p.frames().unwrap().len(), 2);
        assert_eq!(p.frames().unwrap()[1].width, 4);
        assert!(p.wire::<Vec<u32>>().is_none());
        assert!(Panorama::default().frames().unwrap().is_empty());
    }

    #[test]
    fn a_wire_form_is_decoded_once_on_first_use_and_shared_by_clones() {
        let calls = Arc::new(AtomicUsize::new(0));
        let counter = Arc::clone(&calls);
        let p = Panorama::from_wire(vec![5u32, 6], move |widths: &Vec<u32>| {
            counter.fetch_add(1, Ordering::SeqCst);
            Ok(widths.iter().map(|w| frame(*w)).collect())
        });
        let q = p.clone();
        assert!(!p.is_decoded());
        assert_eq!(p.wire::<Vec<u32>>(), Some(&vec![5, 6]));
        assert!(p.wire::<String>().is_none());
        assert_eq!(
            calls.load(Ordering::SeqCst),
            0,
            "nothing decoded before it is asked for"
        );
        assert_eq!(q.frames().unwrap()[0].width, 5);
        assert_eq!(p.frames().unwrap()[1].width, 6);
        assert!(p.is_decoded());
        assert_eq!(calls.load(Ordering::SeqCst), 1);
    }

    #[test]
    fn a_wire_form_that_does_not_decode_says_why_every_time() {
        let p = Panorama::from_wire((), |_: &()| {
            Err(CoreError::invalid_argument("frames[3].rgb_runs: bad"))
        });
        for _ in 0..2 {
            let e = p.frames().unwrap_err();
            assert!(e.message.contains("frames[3]"), "{e}");
        }
        assert!(format!("{p:?}").contains("undecodable"));
    }
}
