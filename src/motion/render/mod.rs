//! Drawing motion: a BVH's skeleton by forward kinematics, seen from the front (or front and
//! side by side), anti-aliased, one picture per BVH frame; written as an animated GIF or,
//! through the system `ffmpeg`, as an H.264 MP4 with the speech muxed in as AAC
//! ([`encode`]).

pub mod canvas;
pub mod encode;

use crate::motion::bvh::Bvh;
use crate::motion::stats::world_transforms;
use canvas::{Canvas, Rgb};
use glam::DVec3;

const BACKGROUND: Rgb = [24, 26, 32];
/// A joint's disc radius, in bone half-widths.
const JOINT_DISC: f32 = 1.6;
/// Centre line, left side, right side (the BVH's own Left/Right names).
const INKS: [Rgb; 3] = [[225, 225, 230], [90, 170, 255], [255, 140, 70]];

/// What to draw.
#[derive(Clone, Copy, Debug)]
pub struct RenderOptions {
    /// Picture height in pixels (each view is 3/4 of it wide; both rounded to even for video).
    pub height: usize,
    /// A side view next to the front view.
    pub side: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            height: 480,
            side: false,
        }
    }
}

/// A point of the skeleton: a joint, or a joint's end site.
#[derive(Clone, Copy)]
enum Point {
    Joint(usize),
    EndSite(usize),
}

/// The skeleton's points in every frame and the bones between them, framed for the views.
pub struct Renderer {
    /// `[frame][point]` world positions.
    points: Vec<Vec<DVec3>>,
    /// (from point, to point, ink).
    bones: Vec<(usize, usize, usize)>,
    views: Vec<View>,
    view_width: usize,
    canvas: Canvas,
    radius: f32,
}

/// An orthographic view: screen x from world (x, z), screen y from world y (up), placed in
/// its panel.
struct View {
    /// Screen x = `x_of_x * x + x_of_z * z`.
    x_of_x: f64,
    x_of_z: f64,
    /// The panel's left edge in the picture.
    left: f64,
    /// World (u, v) at the panel's centre, and pixels per world unit.
    centre: (f64, f64),
    scale: f64,
}

impl View {
    fn uv(&self, p: DVec3) -> (f64, f64) {
        (self.x_of_x * p.x + self.x_of_z * p.z, p.y)
    }

    fn to_pixel(&self, p: DVec3, width: usize, height: usize) -> [f32; 2] {
        let (u, v) = self.uv(p);
        [
            (self.left + width as f64 / 2.0 + (u - self.centre.0) * self.scale) as f32,
            (height as f64 / 2.0 - (v - self.centre.1) * self.scale) as f32,
        ]
    }
}

fn even(n: usize) -> usize {
    (n.max(2) + 1) & !1
}

fn ink_of(name: &str) -> usize {
    let name = name.to_ascii_lowercase();
    if name.contains("left") {
        1
    } else if name.contains("right") {
        2
    } else {
        0
    }
}

impl Renderer {
    pub fn new(bvh: &Bvh, opts: RenderOptions) -> Renderer {
        // The points: every joint, then every end site.
        let mut layout: Vec<Point> = (0..bvh.joints.len()).map(Point::Joint).collect();
        let mut bones = Vec::new();
        for (j, joint) in bvh.joints.iter().enumerate() {
            if let Some(p) = joint.parent {
                bones.push((p, j, ink_of(&joint.name)));
            }
            if joint.end_site.is_some() {
                bones.push((j, layout.len(), ink_of(&joint.name)));
                layout.push(Point::EndSite(j));
            }
        }
        let points: Vec<Vec<DVec3>> = (0..bvh.frames())
            .map(|f| {
                let world = world_transforms(bvh, f);
                layout
                    .iter()
                    .map(|pt| match *pt {
                        Point::Joint(j) => world[j].0,
                        Point::EndSite(j) => {
                            let end = DVec3::from_array(bvh.joints[j].end_site.unwrap_or_default());
                            world[j].0 + world[j].1 * end
                        }
                    })
                    .collect()
            })
            .collect();

        let height = even(opts.height);
        let view_width = even(height * 3 / 4);
        let mut views = vec![View {
            x_of_x: 1.0,
            x_of_z: 0.0,
            left: 0.0,
            centre: (0.0, 0.0),
            scale: 1.0,
        }];
        if opts.side {
            // Seen from the character's left (+x), looking towards -x.
            views.push(View {
                x_of_x: 0.0,
                x_of_z: -1.0,
                left: view_width as f64,
                centre: (0.0, 0.0),
                scale: 1.0,
            });
        }
        // Frame every view on the bounds of all points over all frames, at one scale.
        let mut scale = f64::INFINITY;
        for view in &mut views {
            let (mut lo, mut hi) = (
                (f64::INFINITY, f64::INFINITY),
                (f64::NEG_INFINITY, f64::NEG_INFINITY),
            );
            for p in points.iter().flatten() {
                let (u, v) = view.uv(*p);
                lo = (lo.0.min(u), lo.1.min(v));
                hi = (hi.0.max(u), hi.1.max(v));
            }
            if !(lo.0.is_finite() && hi.0.is_finite()) {
                lo = (-1.0, -1.0);
                hi = (1.0, 1.0);
            }
            view.centre = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
            let fit_u = 0.85 * view_width as f64 / (hi.0 - lo.0).max(1e-9);
            let fit_v = 0.85 * height as f64 / (hi.1 - lo.1).max(1e-9);
            scale = scale.min(fit_u).min(fit_v);
        }
        for view in &mut views {
            view.scale = scale;
        }
        let width = view_width * views.len();
        Renderer {
            points,
            bones,
            views,
            view_width,
            canvas: Canvas::new(width, height, BACKGROUND, &INKS),
            radius: (height as f32 / 160.0).max(1.2),
        }
    }

    /// Every bone of frame `f` as drawn in view `view` (0 front, 1 side): its two ends in
    /// pixels (x right, y down), in the same order in every frame.
    pub fn bone_pixels(&self, view: usize, f: usize) -> Vec<[[f32; 2]; 2]> {
        let v = &self.views[view];
        let at = |i: usize| v.to_pixel(self.points[f][i], self.view_width, self.canvas.height);
        self.bones.iter().map(|&(a, b, _)| [at(a), at(b)]).collect()
    }

    /// The half-width of a drawn bone and the radius of a joint's disc, in pixels.
    pub fn ink_radius(&self) -> (f32, f32) {
        (self.radius, self.radius * JOINT_DISC)
    }

    pub fn frames(&self) -> usize {
        self.points.len()
    }

    pub fn width(&self) -> usize {
        self.canvas.width
    }

    pub fn height(&self) -> usize {
        self.canvas.height
    }

    /// The picture of frame `f`.
    pub fn draw(&mut self, f: usize) -> &Canvas {
        self.canvas.clear();
        let (w, h) = (self.view_width, self.canvas.height);
        for view in &self.views {
            let px: Vec<[f32; 2]> = self.points[f]
                .iter()
                .map(|&p| view.to_pixel(p, w, h))
                .collect();
            for &(a, b, ink) in &self.bones {
                self.canvas.line(px[a], px[b], self.radius, ink);
            }
            for &(_, b, ink) in &self.bones {
                self.canvas.disc(px[b], self.radius * JOINT_DISC, ink);
            }
        }
        &self.canvas
    }
}
