//! An indexed-colour canvas with anti-aliased round-capped lines and discs.
//!
//! Every pixel holds one palette index: an ink and a coverage level (16 steps from the
//! background to the ink), so that the same frame is exact both as a GIF (whose palette this
//! is) and as RGB for video. Where two inks overlap, the one covering more of the pixel wins.

/// Coverage steps between the background and an ink (the last is the full ink).
pub const LEVELS: usize = 16;

/// An RGB colour.
pub type Rgb = [u8; 3];

pub struct Canvas {
    pub width: usize,
    pub height: usize,
    /// Palette index per pixel, row-major.
    pub pixels: Vec<u8>,
    palette: Vec<Rgb>,
}

impl Canvas {
    /// A canvas of `background`, able to draw with up to 15 `inks` (index 0 is the first).
    pub fn new(width: usize, height: usize, background: Rgb, inks: &[Rgb]) -> Canvas {
        assert!(
            inks.len() * LEVELS < 256,
            "at most 15 inks in a 256-colour palette"
        );
        let mut palette = vec![background];
        for ink in inks {
            for level in 1..=LEVELS {
                let t = level as f32 / LEVELS as f32;
                let mix = |c: usize| (background[c] as f32 * (1.0 - t) + ink[c] as f32 * t).round();
                palette.push([mix(0) as u8, mix(1) as u8, mix(2) as u8]);
            }
        }
        Canvas {
            width,
            height,
            pixels: vec![0; width * height],
            palette,
        }
    }

    /// The palette (background first), as a GIF wants it.
    pub fn palette(&self) -> &[Rgb] {
        &self.palette
    }

    pub fn clear(&mut self) {
        self.pixels.fill(0);
    }

    /// The pixels as RGB, row-major, 3 bytes each.
    pub fn to_rgb(&self, out: &mut Vec<u8>) {
        out.clear();
        out.extend(self.pixels.iter().flat_map(|&i| self.palette[i as usize]));
    }

    fn coverage_of(index: u8) -> usize {
        if index == 0 {
            0
        } else {
            (index as usize - 1) % LEVELS + 1
        }
    }

    /// Puts `coverage` (0..=1) of `ink` at (x, y), unless the pixel is covered more already.
    fn cover(&mut self, x: usize, y: usize, ink: usize, coverage: f32) {
        let level = (coverage * LEVELS as f32).round() as usize;
        if level == 0 {
            return;
        }
        let i = y * self.width + x;
        if level > Self::coverage_of(self.pixels[i]) {
            self.pixels[i] = (1 + ink * LEVELS + level.min(LEVELS) - 1) as u8;
        }
    }

    /// A line from `a` to `b` (pixel coordinates, y down) of half-width `radius`, with round
    /// ends. Coverage falls from 1 to 0 over the one pixel at the edge (the distance from the
    /// pixel's centre to the segment), which is what makes it smooth.
    pub fn line(&mut self, a: [f32; 2], b: [f32; 2], radius: f32, ink: usize) {
        let reach = radius + 1.0;
        let x0 = (a[0].min(b[0]) - reach).floor().max(0.0) as usize;
        let y0 = (a[1].min(b[1]) - reach).floor().max(0.0) as usize;
        let x1 = ((a[0].max(b[0]) + reach).ceil() as usize).min(self.width);
        let y1 = ((a[1].max(b[1]) + reach).ceil() as usize).min(self.height);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        for y in y0..y1 {
            for x in x0..x1 {
                let (px, py) = (x as f32 + 0.5 - a[0], y as f32 + 0.5 - a[1]);
                let t = if len2 > 0.0 {
                    ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (ex, ey) = (px - t * dx, py - t * dy);
                let d = (ex * ex + ey * ey).sqrt();
                self.cover(x, y, ink, (radius + 0.5 - d).clamp(0.0, 1.0));
            }
        }
    }

    /// A filled disc.
    pub fn disc(&mut self, centre: [f32; 2], radius: f32, ink: usize) {
        self.line(centre, centre, radius, ink);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_covers_its_core_fully_and_fades_at_the_edge() {
        let mut c = Canvas::new(40, 20, [0, 0, 0], &[[255, 255, 255]]);
        c.line([5.0, 10.3], [35.0, 10.3], 2.0, 0);
        let at = |x: usize, y: usize| Canvas::coverage_of(c.pixels[y * 40 + x]);
        assert_eq!(at(20, 9), LEVELS, "centre row");
        assert_eq!(at(20, 11), LEVELS, "inside the half-width");
        let edge = at(20, 12);
        assert!(edge > 0 && edge < LEVELS, "anti-aliased edge: {edge}");
        assert_eq!(at(20, 15), 0, "beyond the line");
        assert_eq!(at(1, 10), 0, "beyond the round cap");
        let mut rgb = Vec::new();
        c.to_rgb(&mut rgb);
        assert_eq!(rgb.len(), 40 * 20 * 3);
        assert_eq!(&rgb[(9 * 40 + 20) * 3..][..3], &[255, 255, 255]);
    }
}
