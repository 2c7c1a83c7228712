//! Pictures for people: PNG encoding, false-colour depth and segmentation, and the labelled
//! top-down map of a house.

use std::io::Write;

use tpmddn_core::body::AGENT_BODY_HEIGHT_M;
use tpmddn_core::{AgentPose, Frame};

use crate::mesh::type_color;
use crate::nav::NavGrid;
use crate::scene::Scene;

/// Why an image could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The PNG encoder failed.
    #[error("png encoding: {0}")]
    Encode(#[from] png::EncodingError),
    /// The buffer does not match the size.
    #[error("image buffer has {got} bytes, {width}x{height} RGB needs {need}")]
    Size {
        /// Bytes given.
        got: usize,
        /// Bytes needed.
        need: usize,
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
    },
}

/// An RGB image, row-major, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct Canvas {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Pixels.
    pub rgb: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with `color`.
    pub fn new(width: u32, height: u32, color: [u8; 3]) -> Self {
        let mut rgb = Vec::with_capacity((width * height * 3) as usize);
        for _ in 0..width * height {
            rgb.extend_from_slice(&color);
        }
        Canvas { width, height, rgb }
    }

    /// Sets pixel (`x`, `y`) if it is on the canvas.
    pub fn put(&mut self, x: i64, y: i64, color: [u8; 3]) {
        if x >= 0 && y >= 0 && x < i64::from(self.width) && y < i64::from(self.height) {
            let i = ((y as usize) * self.width as usize + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&color);
        }
    }

    /// Blends `color` over pixel (`x`, `y`) with opacity `alpha` in [0, 1].
    pub fn blend(&mut self, x: i64, y: i64, color: [u8; 3], alpha: f64) {
        if x >= 0 && y >= 0 && x < i64::from(self.width) && y < i64::from(self.height) {
            let i = ((y as usize) * self.width as usize + x as usize) * 3;
            for (dst, src) in self.rgb[i..i + 3].iter_mut().zip(color) {
                let v = f64::from(*dst) * (1.0 - alpha) + f64::from(src) * alpha;
                *dst = v.round().clamp(0.0, 255.0) as u8;
            }
        }
    }

    /// Fills a polygon (pixel coordinates) by the even–odd rule, blended with `alpha`.
    pub fn fill_polygon(&mut self, points: &[[f64; 2]], color: [u8; 3], alpha: f64) {
        if points.len() < 3 {
            return;
        }
        let ymin = points
            .iter()
            .map(|p| p[1])
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as i64;
        let ymax = points
            .iter()
            .map(|p| p[1])
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .min(f64::from(self.height)) as i64;
        let n = points.len();
        for y in ymin..ymax {
            let yc = y as f64 + 0.5;
            let mut xs = Vec::new();
            for i in 0..n {
                let (a, b) = (points[i], points[(i + 1) % n]);
                if (a[1] > yc) != (b[1] > yc) {
                    xs.push(a[0] + (yc - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let (x0, x1) = (
                    (pair[0] - 0.5).ceil() as i64,
                    (pair[1] - 0.5).floor() as i64,
                );
                for x in x0..=x1 {
                    self.blend(x, y, color, alpha);
                }
            }
        }
    }

    /// Draws a line `thickness` pixels wide from `a` to `b` (pixel coordinates).
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], color: [u8; 3], thickness: f64) {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let steps = (len * 2.0).ceil().max(1.0) as usize;
        let r = (thickness / 2.0).max(0.5);
        for s in 0..=steps {
            let t = s as f64 / steps as f64;
            let (x, y) = (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t);
            self.disc([x, y], r, color);
        }
    }

    /// Fills a disc of radius `r` pixels at `c`.
    pub fn disc(&mut self, c: [f64; 2], r: f64, color: [u8; 3]) {
        let (x0, x1) = ((c[0] - r).floor() as i64, (c[0] + r).ceil() as i64);
        let (y0, y1) = ((c[1] - r).floor() as i64, (c[1] + r).ceil() as i64);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 + 0.5 - c[0], y as f64 + 0.5 - c[1]);
                if dx * dx + dy * dy <= r * r {
                    self.put(x, y, color);
                }
            }
        }
    }

    /// Writes `text` with an 8×8 bitmap font, its top-left corner at (`x`, `y`), on a
    /// half-transparent backing so it stays readable.
    pub fn text(&mut self, x: i64, y: i64, text: &str, color: [u8; 3]) {
        let w = 8 * text.chars().count() as i64;
        for yy in y - 1..y + 9 {
            for xx in x - 1..x + w + 1 {
                self.blend(xx, yy, [255, 255, 255], 0.6);
            }
        }
        for (k, ch) in text.chars().enumerate() {
            let code = if ch.is_ascii() {
                ch as usize
            } else {
                b'?' as usize
            };
            let glyph = font8x8::legacy::BASIC_LEGACY[code];
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        self.put(x + k as i64 * 8 + col, y + row as i64, color);
                    }
                }
            }
        }
    }

    /// Encodes the canvas as PNG.
    pub fn to_png(&self) -> Result<Vec<u8>, ImageError> {
        encode_rgb_png(self.width, self.height, &self.rgb)
    }
}

/// Encodes an RGB buffer (row-major, 3 bytes a pixel) as PNG.
pub fn encode_rgb_png(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, ImageError> {
    let need = (width as usize) * (height as usize) * 3;
    if rgb.len() != need {
        return Err(ImageError::Size {
            got: rgb.len(),
            need,
            width,
            height,
        });
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header()?;
        w.write_image_data(rgb)?;
        w.finish()?;
    }
    out.flush().ok();
    Ok(out)
}

/// Depth as a picture: near is bright, `max_m` and beyond dark, no return black.
pub fn depth_to_rgb(depth_m: &[f32], max_m: f32) -> Vec<u8> {
    let mut out = Vec::with_capacity(depth_m.len() * 3);
    for &d in depth_m {
        if d <= 0.0 || !d.is_finite() {
            out.extend_from_slice(&[0, 0, 0]);
            continue;
        }
        let t = (1.0 - (d / max_m).min(1.0)).clamp(0.0, 1.0);
        // A warm ramp: dark blue far to yellow near.
        let r = (255.0 * t.powf(0.8)) as u8;
        let g = (230.0 * t.powf(1.5)) as u8;
        let b = (90.0 + 100.0 * (1.0 - t)) as u8;
        out.extend_from_slice(&[r, g, b]);
    }
    out
}

/// Instance segmentation as a picture: a stable colour per instance id, black for id 0.
pub fn segmentation_to_rgb(instance: &[u32]) -> Vec<u8> {
    let mut out = Vec::with_capacity(instance.len() * 3);
    for &id in instance {
        if id == 0 {
            out.extend_from_slice(&[0, 0, 0]);
        } else {
            let h = id.wrapping_mul(2_654_435_761);
            out.extend_from_slice(&[
                (h >> 24) as u8 | 0x30,
                (h >> 16) as u8 | 0x30,
                (h >> 8) as u8 | 0x30,
            ]);
        }
    }
    out
}

/// The three pictures of one frame, PNG-encoded.
#[derive(Debug, Clone, PartialEq)]
pub struct FramePngs {
    /// The RGB image.
    pub rgb: Vec<u8>,
    /// Depth in false colour (near bright, 8 m and beyond dark, no return black).
    pub depth: Vec<u8>,
    /// Instance segmentation, a stable colour per id.
    pub segmentation: Vec<u8>,
}

/// The PNGs of one frame.
pub fn frame_pngs(frame: &Frame) -> Result<FramePngs, ImageError> {
    let (w, h) = (frame.width, frame.height);
    Ok(FramePngs {
        rgb: encode_rgb_png(w, h, &frame.rgb)?,
        depth: encode_rgb_png(w, h, &depth_to_rgb(&frame.depth_m, 8.0))?,
        segmentation: encode_rgb_png(w, h, &segmentation_to_rgb(&frame.instance))?,
    })
}

fn room_color(room_type: &str) -> [u8; 3] {
    match room_type {
        "Kitchen" => [250, 236, 200],
        "LivingRoom" => [214, 236, 214],
        "Bedroom" => [214, 222, 246],
        "Bathroom" => [236, 214, 240],
        _ => [230, 230, 230],
    }
}

/// Maps floor coordinates (x, z) to top-down map pixels: x to the right, z up.
#[derive(Debug, Clone, Copy)]
pub struct TopDownView {
    /// Pixels per metre.
    pub scale: f64,
    /// World (min x, min z, max x, max z) shown, metres.
    pub bounds: [f64; 4],
    /// Margin around the house, pixels.
    pub margin: f64,
}

impl TopDownView {
    /// A view of `scene` at `scale` pixels per metre.
    pub fn of(scene: &Scene, scale: f64) -> Self {
        TopDownView {
            scale,
            bounds: scene.bounds_xz(),
            margin: 24.0,
        }
    }
    /// Canvas size, pixels.
    pub fn size(&self) -> (u32, u32) {
        let w = (self.bounds[2] - self.bounds[0]) * self.scale + 2.0 * self.margin;
        let h = (self.bounds[3] - self.bounds[1]) * self.scale + 2.0 * self.margin;
        (w.ceil() as u32, h.ceil() as u32)
    }
    /// The pixel of floor point (`x`, `z`).
    pub fn px(&self, x: f64, z: f64) -> [f64; 2] {
        [
            self.margin + (x - self.bounds[0]) * self.scale,
            self.margin + (self.bounds[3] - z) * self.scale,
        ]
    }
}

/// Draws the top-down map of `scene`: rooms tinted by type and named, the navigable grid (if
/// given) as a light overlay, walls (with door gaps and windows), objects in their type colour
/// with labels, and the agent (disc and heading) when `agent` is given.
pub fn top_down_map(
    scene: &Scene,
    grid: Option<&NavGrid>,
    agent: Option<(&AgentPose, f64)>,
) -> Canvas {
    top_down_map_at(scene, grid, agent, 60.0)
}

/// [`top_down_map`] at `scale` pixels per metre (labels keep their size); draw over it with
/// `TopDownView::of(scene, scale)`.
pub fn top_down_map_at(
    scene: &Scene,
    grid: Option<&NavGrid>,
    agent: Option<(&AgentPose, f64)>,
    scale: f64,
) -> Canvas {
    let view = TopDownView::of(scene, scale);
    let (w, h) = view.size();
    let mut canvas = Canvas::new(w, h, [250, 250, 250]);
    for room in &scene.rooms {
        let pts: Vec<[f64; 2]> = room.polygon.iter().map(|p| view.px(p[0], p[1])).collect();
        canvas.fill_polygon(&pts, room_color(&room.room_type), 1.0);
    }
    if let Some(g) = grid {
        for r in 0..g.rows {
            for c in 0..g.cols {
                if g.is_free(c, r) {
                    let [x, z] = g.center_of(c, r);
                    let hc = g.cell_m / 2.0;
                    let pts = [
                        view.px(x - hc, z - hc),
                        view.px(x + hc, z - hc),
                        view.px(x + hc, z + hc),
                        view.px(x - hc, z + hc),
                    ];
                    canvas.fill_polygon(&pts, [120, 200, 120], 0.25);
                }
            }
        }
    }
    let mut labels = Vec::new();
    for o in scene.items() {
        let Some(b) = scene.boxes.get(&o.id) else {
            continue;
        };
        let pts: Vec<[f64; 2]> = b.footprint().iter().map(|p| view.px(p[0], p[1])).collect();
        let color = type_color(&o.object_type);
        canvas.fill_polygon(&pts, color, if o.parent.is_some() { 0.9 } else { 0.65 });
        for k in 0..4 {
            canvas.line(pts[k], pts[(k + 1) % 4], [60, 60, 60], 1.0);
        }
        if o.parent.is_none() {
            labels.push((view.px(b.center[0], b.center[2]), o.object_type.clone()));
        }
    }
    for wall in &scene.walls {
        for (s0, s1) in wall.blocking_spans(AGENT_BODY_HEIGHT_M) {
            let (a, b) = (wall.point_at(s0), wall.point_at(s1));
            canvas.line(view.px(a[0], a[1]), view.px(b[0], b[1]), [40, 40, 40], 3.0);
        }
        for o in &wall.openings {
            if o.y_min > 0.05 {
                let (a, b) = (wall.point_at(o.along_min), wall.point_at(o.along_max));
                canvas.line(
                    view.px(a[0], a[1]),
                    view.px(b[0], b[1]),
                    [90, 170, 230],
                    3.0,
                );
            }
        }
    }
    for room in &scene.rooms {
        let n = room.polygon.len() as f64;
        let cx = room.polygon.iter().map(|p| p[0]).sum::<f64>() / n;
        let cz = room.polygon.iter().map(|p| p[1]).sum::<f64>() / n;
        let p = view.px(cx, cz);
        let text = format!("{} ({})", room.room_type, room.id);
        canvas.text(
            p[0] as i64 - 4 * text.len() as i64,
            p[1] as i64 - 20,
            &text,
            [120, 60, 0],
        );
    }
    for (p, text) in labels {
        canvas.text(
            p[0] as i64 - 4 * text.len() as i64,
            p[1] as i64 - 4,
            &text,
            [20, 20, 20],
        );
    }
    if let Some((pose, radius)) = agent {
        let c = view.px(pose.x, pose.z);
        canvas.disc(c, radius * view.scale, [220, 30, 30]);
        let f = pose.forward_xz();
        let tip = view.px(pose.x + f[0] * 0.5, pose.z + f[1] * 0.5);
        canvas.line(c, tip, [220, 30, 30], 3.0);
    }
    canvas
}
