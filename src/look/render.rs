//! `uvu render`: stick figures drawn in software (tiny-skia), as a PNG of chosen poses or a
//! GIF of the frames, several motions side by side on one timeline. No browser or GPU.
//!
//! Each figure has its own panel (the image split into equal columns), all at one scale in
//! diameter units, seen by an orthographic camera from an azimuth and an elevation, Y up.
//! A panel shows a grid on the figure's floor (its lowest point over the clip), the root's
//! trajectory on that floor, the bones (far ones first) and the joints; a figure compared
//! with the first ([`Figure::compare_with`]) has its joints coloured by their error.

use glam::DVec3;
use tiny_skia::{
    Color, FillRule, LineCap, Paint, PathBuilder, Pixmap, PixmapPaint, Stroke, Transform,
};

use super::Figure;

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("{0}")]
    Invalid(String),
    #[error("encoding the image: {0}")]
    Encode(String),
}

/// Where the camera looks from: `azimuth_deg` about +Y (0 looks from +Z, at a figure's
/// front when it faces +Z as BVH files usually do; 90 from +X), `elevation_deg` above the
/// floor (90 looks straight down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
}

impl Default for Camera {
    /// Three-quarter view, a little from above.
    fn default() -> Camera {
        Camera {
            azimuth_deg: 35.0,
            elevation_deg: 15.0,
        }
    }
}

impl std::str::FromStr for Camera {
    type Err = String;

    /// `front`, `side`, `back`, `top`, or `AZ,EL` in degrees (elevation in [-90, 90]).
    fn from_str(text: &str) -> Result<Camera, String> {
        let at = |azimuth_deg, elevation_deg| Camera {
            azimuth_deg,
            elevation_deg,
        };
        match text.trim() {
            "front" => return Ok(at(0.0, 0.0)),
            "side" => return Ok(at(90.0, 0.0)),
            "back" => return Ok(at(180.0, 0.0)),
            "top" => return Ok(at(0.0, 90.0)),
            _ => {}
        }
        let bad = || format!("{text:?}: give front, side, back, top or AZ,EL in degrees");
        let (az, el) = text.split_once(',').ok_or_else(bad)?;
        let (az, el): (f64, f64) = (
            az.trim().parse().map_err(|_| bad())?,
            el.trim().parse().map_err(|_| bad())?,
        );
        if !az.is_finite() || !(-90.0..=90.0).contains(&el) {
            return Err(bad());
        }
        Ok(at(az, el))
    }
}

impl Camera {
    /// The view's right, up and backward (towards the camera) unit vectors.
    #[must_use]
    pub fn basis(&self) -> [DVec3; 3] {
        let (az, el) = (
            self.azimuth_deg.to_radians(),
            self.elevation_deg.to_radians(),
        );
        let back = DVec3::new(az.sin() * el.cos(), el.sin(), az.cos() * el.cos());
        let right = DVec3::new(az.cos(), 0.0, -az.sin());
        [right, back.cross(right), back]
    }
}

/// What to draw and how big.
#[derive(Clone, Debug)]
pub struct Options {
    /// The whole image, every panel together, in pixels.
    pub width: u32,
    pub height: u32,
    pub camera: Camera,
    /// The frames shown, `start..end` of the first figure's timeline (clamped to it).
    pub frames: std::ops::Range<usize>,
    /// PNG: how many poses, evenly spaced over the frames (1: the middle frame); earlier
    /// ones are drawn fainter.
    pub poses: usize,
    /// GIF: frames per second (the motion is sampled at this rate; default: its own, at
    /// most 25).
    pub fps: Option<f64>,
}

/// Where each figure's points land in the image.
#[derive(Clone, Debug)]
pub struct Layout {
    basis: [DVec3; 3],
    panel_width: u32,
    height: u32,
    /// Pixels per diameter unit, the same for every panel.
    scale: f64,
    /// Per figure, the view-plane centre of its points over the frames shown.
    centres: Vec<(f64, f64)>,
    frames: std::ops::Range<usize>,
}

impl Layout {
    /// One panel per figure, every figure's points over `o.frames` inside its panel.
    pub fn new(figures: &[Figure], o: &Options) -> Result<Layout, RenderError> {
        let invalid = |m: String| Err(RenderError::Invalid(m));
        let Some(first) = figures.first() else {
            return invalid("nothing to draw".into());
        };
        if let Some(f) = figures.iter().find(|f| f.frames == 0 || f.points() == 0) {
            return invalid(format!("{}: no frames to draw", f.label));
        }
        let n = figures.len() as u32;
        if o.width < 16 * n || o.height < 16 || o.width > 8192 || o.height > 8192 {
            return invalid(format!(
                "{}x{} pixels: give 16x16 to 8192x8192, at least 16 wide per motion",
                o.width, o.height
            ));
        }
        let frames = o.frames.start..o.frames.end.min(first.frames);
        if frames.is_empty() {
            return invalid(format!(
                "frames {}:{} are outside {} (it has {} frames)",
                o.frames.start, o.frames.end, first.label, first.frames
            ));
        }
        let basis = o.camera.basis();
        let panel_width = o.width / n;
        let mut scale = f64::INFINITY;
        let mut centres = Vec::new();
        for f in figures {
            let (mut lo, mut hi) = (
                (f64::INFINITY, f64::INFINITY),
                (f64::NEG_INFINITY, f64::NEG_INFINITY),
            );
            for t in frames.clone() {
                for p in f.frame(t) {
                    let (x, y) = (p.dot(basis[0]), p.dot(basis[1]));
                    lo = (lo.0.min(x), lo.1.min(y));
                    hi = (hi.0.max(x), hi.1.max(y));
                }
            }
            let fit_x = 0.85 * f64::from(panel_width) / (hi.0 - lo.0).max(0.05);
            let fit_y = 0.85 * f64::from(o.height) / (hi.1 - lo.1).max(0.05);
            scale = scale.min(fit_x).min(fit_y);
            centres.push(((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0));
        }
        Ok(Layout {
            basis,
            panel_width,
            height: o.height,
            scale,
            centres,
            frames,
        })
    }

    /// Where point `p` of figure `figure` lands in the whole image, in pixels from the top
    /// left corner.
    #[must_use]
    pub fn project(&self, figure: usize, p: DVec3) -> (f32, f32) {
        let (x, y) = self.in_panel(figure, p);
        (x + (figure as u32 * self.panel_width) as f32, y)
    }

    fn in_panel(&self, figure: usize, p: DVec3) -> (f32, f32) {
        let (cx, cy) = self.centres[figure];
        let x = f64::from(self.panel_width) / 2.0 + (p.dot(self.basis[0]) - cx) * self.scale;
        let y = f64::from(self.height) / 2.0 - (p.dot(self.basis[1]) - cy) * self.scale;
        (x as f32, y as f32)
    }

    /// The frames shown.
    #[must_use]
    pub fn frames(&self) -> std::ops::Range<usize> {
        self.frames.clone()
    }
}

const BONE_COLOURS: [[u8; 3]; 4] = [[47, 111, 176], [217, 98, 43], [58, 154, 91], [128, 79, 168]];

/// The whole image at the given frames of the first figure's timeline (one frame: a pose;
/// several: faint to solid).
fn draw(figures: &[Figure], layout: &Layout, poses: &[usize]) -> Pixmap {
    let mut image = Pixmap::new(layout.panel_width * figures.len() as u32, layout.height)
        .expect("Layout::new checked the size");
    image.fill(Color::WHITE);
    for (i, f) in figures.iter().enumerate() {
        let mut panel = Pixmap::new(layout.panel_width, layout.height).expect("checked size");
        panel.fill(Color::WHITE);
        draw_floor(&mut panel, layout, i, f);
        for (k, &t) in poses.iter().enumerate() {
            let alpha = if poses.len() == 1 {
                1.0
            } else {
                0.25 + 0.75 * k as f32 / (poses.len() - 1) as f32
            };
            draw_pose(&mut panel, layout, i, f, t, alpha);
        }
        image.draw_pixmap(
            (i as u32 * layout.panel_width) as i32,
            0,
            panel.as_ref(),
            &PixmapPaint::default(),
            Transform::identity(),
            None,
        );
    }
    image
}

fn paint(rgb: [u8; 3], alpha: f32) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color_rgba8(rgb[0], rgb[1], rgb[2], (alpha * 255.0).round() as u8);
    paint.anti_alias = true;
    paint
}

fn line(panel: &mut Pixmap, from: (f32, f32), to: (f32, f32), width: f32, paint: &Paint) {
    let mut path = PathBuilder::new();
    path.move_to(from.0, from.1);
    path.line_to(to.0, to.1);
    if let Some(path) = path.finish() {
        let stroke = Stroke {
            width,
            line_cap: LineCap::Round,
            ..Stroke::default()
        };
        panel.stroke_path(&path, paint, &stroke, Transform::identity(), None);
    }
}

/// The grid on the floor around the root's path (lines a quarter diameter apart) and the
/// path itself.
fn draw_floor(panel: &mut Pixmap, layout: &Layout, i: usize, f: &Figure) {
    let floor = f.floor();
    let root: Vec<DVec3> = layout.frames().map(|t| f.frame(t)[0]).collect();
    let (lo, hi) = root.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let step = 0.25;
    let (x0, x1) = (
        ((lo.x - 0.75) / step).floor() as i64,
        ((hi.x + 0.75) / step).ceil() as i64,
    );
    let (z0, z1) = (
        ((lo.z - 0.75) / step).floor() as i64,
        ((hi.z + 0.75) / step).ceil() as i64,
    );
    let grey = paint([221, 221, 221], 1.0);
    let at = |x: f64, z: f64| layout.in_panel(i, DVec3::new(x, floor, z));
    let s = |k: i64| k as f64 * step;
    for k in x0..=x1 {
        line(panel, at(s(k), s(z0)), at(s(k), s(z1)), 1.0, &grey);
    }
    for k in z0..=z1 {
        line(panel, at(s(x0), s(k)), at(s(x1), s(k)), 1.0, &grey);
    }
    let path = paint([235, 150, 60], 1.0);
    for pair in root.windows(2) {
        let (a, b) = (pair[0].with_y(floor), pair[1].with_y(floor));
        line(
            panel,
            layout.in_panel(i, a),
            layout.in_panel(i, b),
            1.5,
            &path,
        );
    }
}

/// Green (no error) to red (a quarter of the diameter or more).
fn error_colour(e: f64) -> [u8; 3] {
    let k = (e / 0.25).clamp(0.0, 1.0);
    let mix = |a: f64, b: f64| (a + (b - a) * k).round() as u8;
    [mix(40.0, 215.0), mix(160.0, 40.0), mix(70.0, 40.0)]
}

fn draw_pose(panel: &mut Pixmap, layout: &Layout, i: usize, f: &Figure, t: usize, alpha: f32) {
    let points = f.frame(t);
    let back = layout.basis[2];
    let width = (layout.height as f32 / 120.0).max(2.0);
    let colour = BONE_COLOURS[i % BONE_COLOURS.len()];
    let mut bones: Vec<(usize, usize)> = f
        .parents
        .iter()
        .enumerate()
        .filter_map(|(j, p)| p.map(|p| (p, j)))
        .collect();
    // Far bones first, so near ones cover them.
    let depth = |(a, b): (usize, usize)| (points[a] + points[b]).dot(back);
    bones.sort_by(|x, y| depth(*x).total_cmp(&depth(*y)));
    let bone = paint(colour, alpha);
    for (a, b) in bones {
        line(
            panel,
            layout.in_panel(i, points[a]),
            layout.in_panel(i, points[b]),
            width,
            &bone,
        );
    }
    let dark = colour.map(|c| (f32::from(c) * 0.6) as u8);
    let n = f.points();
    let t = t.min(f.frames - 1);
    for (j, p) in points.iter().enumerate() {
        let rgb = f.errors.get(t * n + j).map_or(dark, |e| error_colour(*e));
        let (x, y) = layout.in_panel(i, *p);
        if let Some(dot) = PathBuilder::from_circle(x, y, width * 0.9) {
            panel.fill_path(
                &dot,
                &paint(rgb, alpha),
                FillRule::Winding,
                Transform::identity(),
                None,
            );
        }
    }
}

/// The PNG: `o.poses` poses evenly spaced over the frames shown.
pub fn picture(figures: &[Figure], o: &Options) -> Result<Vec<u8>, RenderError> {
    let layout = Layout::new(figures, o)?;
    let image = draw(figures, &layout, &pose_frames(&layout.frames(), o.poses));
    image
        .encode_png()
        .map_err(|e| RenderError::Encode(e.to_string()))
}

/// The frames of `n` poses evenly spaced over `frames` (one: the middle).
#[must_use]
pub fn pose_frames(frames: &std::ops::Range<usize>, n: usize) -> Vec<usize> {
    let last = frames.end - 1;
    match n {
        0 | 1 => vec![(frames.start + last) / 2],
        n => (0..n)
            .map(|k| frames.start + ((last - frames.start) * k + (n - 1) / 2) / (n - 1))
            .collect(),
    }
}

/// The GIF: every frame shown, sampled at `o.fps` (default the first figure's rate, at
/// most 25), looping. Colours are those of a fixed 6x6x6 palette, so the bytes depend on
/// the motion only.
pub fn animation(figures: &[Figure], o: &Options) -> Result<Vec<u8>, RenderError> {
    let layout = Layout::new(figures, o)?;
    let clip_fps = figures[0].fps;
    let fps = o.fps.unwrap_or(clip_fps.min(25.0));
    if !(fps > 0.0 && fps <= 100.0) {
        return Err(RenderError::Invalid(format!("{fps} fps: give (0, 100]")));
    }
    let frames = layout.frames();
    let times: Vec<usize> = (0..)
        .map(|k| frames.start + (f64::from(k) * clip_fps / fps).round() as usize)
        .take_while(|t| *t < frames.end)
        .collect();
    let palette: Vec<u8> = (0..256u32)
        .flat_map(|i| {
            let level = |c: u32| if i < 216 { (c * 51) as u8 } else { 0 };
            [level(i / 36), level(i / 6 % 6), level(i % 6)]
        })
        .collect();
    let (w, h) = (layout.panel_width * figures.len() as u32, layout.height);
    let encode = |e: gif::EncodingError| RenderError::Encode(e.to_string());
    let mut encoder =
        gif::Encoder::new(Vec::new(), w as u16, h as u16, &palette).map_err(encode)?;
    encoder.set_repeat(gif::Repeat::Infinite).map_err(encode)?;
    let delay = (100.0 / fps).round().max(1.0) as u16;
    for t in times {
        let image = draw(figures, &layout, &[t]);
        let level = |c: u8| (u32::from(c) * 5 + 127) / 255;
        let indexed: Vec<u8> = image
            .pixels()
            .iter()
            .map(|p| (level(p.red()) * 36 + level(p.green()) * 6 + level(p.blue())) as u8)
            .collect();
        let mut frame = gif::Frame::from_indexed_pixels(w as u16, h as u16, indexed, None);
        frame.delay = delay;
        encoder.write_frame(&frame).map_err(encode)?;
    }
    encoder.into_inner().map_err(encode)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cameras_parse_and_have_orthonormal_bases() {
        let front: Camera = "front".parse().unwrap();
        assert_eq!(front.basis()[2], DVec3::Z);
        let c: Camera = " 30, -20 ".parse().unwrap();
        let [r, u, b] = c.basis();
        for (x, y) in [(r, u), (u, b), (b, r)] {
            assert!(x.dot(y).abs() < 1e-12);
        }
        assert!(r.cross(u).abs_diff_eq(b, 1e-12), "right-handed");
        assert!("30".parse::<Camera>().is_err());
        assert!("0,91".parse::<Camera>().is_err());
    }

    #[test]
    fn poses_are_spread_over_the_frames() {
        assert_eq!(pose_frames(&(0..9), 1), [4]);
        assert_eq!(pose_frames(&(0..9), 3), [0, 4, 8]);
        assert_eq!(pose_frames(&(10..11), 4), [10, 10, 10, 10]);
    }
}
