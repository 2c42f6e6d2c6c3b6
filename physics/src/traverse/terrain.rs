//! The course profile: a polyline of flat runs, walls, ramps and logs, its heights and the
//! signed distance the fragile-part clearance is measured with.

use super::Course;

/// The terrain: polyline vertices (x increasing; a vertical wall is two vertices at one x).
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    points: Vec<[f64; 2]>,
    end_x: f64,
}

impl Terrain {
    /// Build the course profile.
    pub fn new(c: &Course) -> Terrain {
        let s = c.scale;
        let on = |k: u32| c.only == 0 || c.only == k;
        let mut b = Builder { points: vec![[-1.0, 0.0]], x: -1.0, y: 0.0 };
        b.flat(2.4);
        if on(1) {
            b.wall(c.step_up * s);
            b.flat(1.0);
        }
        if on(2) {
            b.wall(-c.step_down * s);
            b.flat(1.2);
        }
        if on(3) {
            b.wall(c.pallet * s);
            b.flat(1.2);
            b.wall(-c.pallet * s);
            b.flat(1.0);
        }
        if on(4) {
            b.log(c.log * s / 2.0);
            b.flat(0.8 - c.log * s);
            b.log(c.log * s / 2.0);
            b.flat(1.0);
        }
        if on(5) {
            b.ramp(1.0, c.ramp * s);
            b.flat(0.5);
            b.wall(-c.ramp * s);
            b.flat(1.0);
        }
        let end_x = b.x - 0.2;
        b.flat(3.0);
        Terrain { points: b.points, end_x }
    }

    /// The body-centre x at which the course is done.
    pub fn end_x(&self) -> f64 {
        self.end_x
    }

    /// The polyline vertices.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Highest terrain height over `[x0, x1]`.
    pub fn max_height(&self, x0: f64, x1: f64) -> f64 {
        let mut best = f64::NEG_INFINITY;
        for w in self.points.windows(2) {
            let [a, b] = [w.first(), w.get(1)];
            let (Some(a), Some(b)) = (a, b) else { continue };
            let (lo, hi) = (a[0].max(x0), b[0].min(x1));
            if lo > hi {
                continue;
            }
            let at = |x: f64| if b[0] > a[0] { a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0]) } else { a[1].max(b[1]) };
            best = best.max(at(lo)).max(at(hi));
        }
        if best.is_finite() {
            best
        } else {
            0.0
        }
    }

    /// Terrain height at `x` (the top of a wall at a wall).
    pub fn height(&self, x: f64) -> f64 {
        self.max_height(x, x)
    }

    /// Signed distance from `p` to the terrain polyline: negative below it.
    pub fn sdf(&self, p: [f64; 2]) -> f64 {
        let mut d = f64::INFINITY;
        for w in self.points.windows(2) {
            let (Some(a), Some(b)) = (w.first(), w.get(1)) else { continue };
            if b[0] < p[0] - 1.0 || a[0] > p[0] + 1.0 {
                continue;
            }
            d = d.min(segment_distance(p, *a, *b));
        }
        if p[1] < self.height(p[0]) {
            -d
        } else {
            d
        }
    }
}

fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ab, ap) = ([b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]);
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 { ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (ap[0] - t * ab[0]).hypot(ap[1] - t * ab[1])
}

struct Builder {
    points: Vec<[f64; 2]>,
    x: f64,
    y: f64,
}

impl Builder {
    fn to(&mut self, x: f64, y: f64) {
        let same = self.points.last().is_some_and(|q| (q[0] - x).abs() < 1e-9 && (q[1] - y).abs() < 1e-9);
        if !same {
            self.points.push([x, y]);
        }
        self.x = x;
        self.y = y;
    }
    fn flat(&mut self, len: f64) {
        if len > 0.0 {
            self.to(self.x + len, self.y);
        }
    }
    fn wall(&mut self, dy: f64) {
        self.to(self.x, self.y + dy);
    }
    fn ramp(&mut self, len: f64, dy: f64) {
        self.to(self.x + len, self.y + dy);
    }
    /// A log of radius `r` lying on the current level: its upper half-circle, with the space
    /// under its lower half filled (a height profile cannot undercut).
    fn log(&mut self, r: f64) {
        if r <= 0.0 {
            return;
        }
        let (x0, y0) = (self.x, self.y);
        self.to(x0, y0 + r);
        for i in 1..=12 {
            let a = std::f64::consts::PI * (1.0 - f64::from(i) / 12.0);
            self.to(x0 + r + r * a.cos(), y0 + r + r * a.sin());
        }
        self.to(x0 + 2.0 * r, y0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_sdf(t: &Terrain, p: [f64; 2]) -> f64 {
        let mut d = f64::INFINITY;
        for w in t.points().windows(2) {
            for i in 0..=2000 {
                let s = f64::from(i) / 2000.0;
                let q = [w[0][0] + s * (w[1][0] - w[0][0]), w[0][1] + s * (w[1][1] - w[0][1])];
                d = d.min((q[0] - p[0]).hypot(q[1] - p[1]));
            }
        }
        if p[1] < t.height(p[0]) {
            -d
        } else {
            d
        }
    }

    #[test]
    fn terrain_distance_matches_brute_force() {
        let t = Terrain::new(&Course::default());
        for i in 0..60 {
            for j in 0..8 {
                let p = [1.0 + 0.17 * f64::from(i), -0.3 + 0.1 * f64::from(j)];
                let (a, b) = (t.sdf(p), brute_sdf(&t, p));
                assert!((a - b).abs() < 2e-3, "{p:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn heights_follow_the_layout() {
        let c = Course::default();
        let t = Terrain::new(&c);
        assert_eq!(t.height(1.0), 0.0);
        assert!((t.height(1.9) - c.step_up).abs() < 1e-12);
        assert!((t.height(2.9) - (c.step_up - c.step_down)).abs() < 1e-12);
        let half = Terrain::new(&Course { scale: 0.5, ..c });
        assert!((half.height(1.9) - 0.5 * c.step_up).abs() < 1e-12);
        assert!(t.end_x() > half.end_x() - 1e-9);
    }
}
