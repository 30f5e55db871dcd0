//! Grasps from the point cloud, per object (base frame, metres): the table plane fitted once per view,
//! the object's principal axes from a decomposition of its points (faer), a top-down grasp closing
//! across the narrow axis, refined by a local search over (x, y, z, width, yaw) that maximises the
//! object's points between the finger pads, and rejected where a finger would land on a neighbour's
//! points, on the object itself or in the table. The opening stays within the Fetch gripper's 0-0.1 m.

use std::collections::HashMap;

use faer::{Mat, Side};
use serde::{Deserialize, Serialize};

/// The parallel gripper, as the grasp sees it: two pads closing along one axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gripper {
    /// Widest opening (Fetch: fingers 0-0.05 m each).
    pub max_width: f64,
    /// Pad extent along the jaw (across the closing axis).
    pub pad_length: f64,
    /// Pad extent along the fingers (vertical for a top-down grasp).
    pub pad_height: f64,
    /// Finger thickness along the closing axis: the volume that must be free outside the opening.
    pub finger_thickness: f64,
    /// How far above the pads the fingers and the gripper body reach (the volume that must be free).
    pub body_height: f64,
    /// Opening beyond the object's extent on each side.
    pub clearance: f64,
    /// Fingertips at least this far above the table.
    pub table_clearance: f64,
    /// Free space kept around each finger beyond the points seen: neighbours' far sides are hidden.
    pub margin: f64,
    /// With the camera's position known, the space this far behind every point seen (along the
    /// camera's ray through it) counts as solid for the fingers: the far side of an object is hidden
    /// but is there.
    pub hidden_depth: f64,
}

impl Default for Gripper {
    fn default() -> Self {
        Gripper {
            max_width: 0.10,
            pad_length: 0.02,
            pad_height: 0.03,
            finger_thickness: 0.012,
            body_height: 0.12,
            clearance: 0.01,
            table_clearance: 0.004,
            margin: 0.006,
            hidden_depth: HIDDEN_DEPTH,
        }
    }
}

/// How far past the points seen a partly hidden object's top may go on (`hidden_top`).
const HIDDEN_REACH: f64 = 0.1;

/// `Gripper::hidden_depth` by default: chosen on the simulator's tables of seed 2 (`grasp eval --seed
/// 2 --hidden-depth D`), not on the seed-1 tables the figures are reported on.
pub const HIDDEN_DEPTH: f64 = 0.01;

/// How far along the jaw the pads may leave the middle of the object, as a share of its longest
/// side: chosen on the tables of seed 2, like `HIDDEN_DEPTH`.
const MIDDLE_BAND: f64 = 0.25;

/// Points along the camera's rays behind `points`, every centimetre up to `depth`, kept above the
/// table: what the fingers must treat as solid although the camera cannot see it.
fn behind(points: &[[f64; 3]], eye: [f64; 3], depth: f64, table: &Plane) -> Vec<[f64; 3]> {
    let steps = ((depth / 0.01).round() as usize).max(1);
    let mut out = Vec::with_capacity(points.len() * steps);
    for p in points {
        let d = [p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if len < 1e-6 {
            continue;
        }
        for k in 1..=steps {
            let t = depth * k as f64 / steps as f64 / len;
            let q = [p[0] + d[0] * t, p[1] + d[1] * t, p[2] + d[2] * t];
            if table.height(&q) > 0.0 {
                out.push(q);
            }
        }
    }
    out
}

/// Where a partly hidden object may go on: the points of the plane through its highest point seen
/// that a neighbour hides from the camera (one of the neighbour's points lies between the eye and
/// that plane), within `reach` of the object's points seen. An object cut off in the image by
/// something in front of it continues under it; no more than a guess of where to.
fn hidden_top(
    object: &[[f64; 3]],
    others: &[[f64; 3]],
    eye: [f64; 3],
    table: &Plane,
    top: f64,
    reach: f64,
) -> Vec<[f64; 3]> {
    let h_eye = table.height(&eye);
    let near: Vec<[f64; 3]> = object
        .iter()
        .step_by((object.len() / 150).max(1))
        .copied()
        .collect();
    let (lo, hi) = near
        .iter()
        .fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1])],
                [hi[0].max(p[0]), hi[1].max(p[1])],
            )
        });
    let hits: Vec<[f64; 3]> = others
        .iter()
        .filter_map(|q| {
            let h_q = table.height(q);
            if !(h_q > top + 0.005 && h_q < h_eye) {
                return None;
            }
            // Just under the top: inside the pads' band over it.
            let t = (h_eye - (top - 0.005)) / (h_eye - h_q);
            let p = [0, 1, 2].map(|k| eye[k] + t * (q[k] - eye[k]));
            let boxed = p[0] > lo[0] - reach
                && p[0] < hi[0] + reach
                && p[1] > lo[1] - reach
                && p[1] < hi[1] + reach;
            boxed.then_some(p)
        })
        .collect();
    if hits.is_empty() {
        return vec![];
    }
    // Under a neighbour's surface seen from above is that neighbour (objects stand on what is under
    // them): the highest neighbour point per 1 cm cell, over where the hits are.
    let cell = |p: &[f64; 3]| ((p[0] / 0.01).floor() as i64, (p[1] / 0.01).floor() as i64);
    let (pad_lo, pad_hi) = (
        [lo[0] - reach - 0.02, lo[1] - reach - 0.02],
        [hi[0] + reach + 0.02, hi[1] + reach + 0.02],
    );
    let mut roof: HashMap<(i64, i64), f64> = Default::default();
    for q in others.iter().filter(|q| {
        q[0] > pad_lo[0]
            && q[0] < pad_hi[0]
            && q[1] > pad_lo[1]
            && q[1] < pad_hi[1]
            && q[2].is_finite()
    }) {
        let e = roof.entry(cell(q)).or_insert(f64::MIN);
        *e = e.max(table.height(q));
    }
    let under_a_neighbour = |p: &[f64; 3]| {
        let (i, j) = cell(p);
        let h = table.height(p);
        (-1..=1).any(|di| (-1..=1).any(|dj| roof.get(&(i + di, j + dj)).is_some_and(|&r| r > h)))
    };
    let free: Vec<[f64; 3]> = hits
        .iter()
        .step_by((hits.len() / 600).max(1))
        .filter(|p| !under_a_neighbour(p))
        .copied()
        .collect();
    // Only hidden space that goes on from the object's edge: the 1 cm cells of it within 1.5 cm of a
    // point seen, and those joined to them, up to `reach` from what was seen.
    let mut cells: HashMap<(i64, i64), bool> = free.iter().map(|p| (cell(p), false)).collect();
    let mut queue: Vec<(i64, i64)> = free
        .iter()
        .filter(|p| near.iter().any(|o| within(p, o, 0.015)))
        .map(cell)
        .collect();
    while let Some(c) = queue.pop() {
        match cells.get_mut(&c) {
            Some(reached) if !*reached => *reached = true,
            _ => continue,
        }
        queue.extend((-1..=1).flat_map(|di| (-1..=1).map(move |dj| (c.0 + di, c.1 + dj))));
    }
    free.into_iter()
        .filter(|p| cells[&cell(p)] && near.iter().any(|o| within(p, o, reach)))
        .collect()
}

/// Whether `p` lies within `r` of `o` on the horizontal (squared: these tests run for every pair of
/// a hidden point and a point seen, and `hypot` was a tenth of a view's time).
fn within(p: &[f64; 3], o: &[f64; 3], r: f64) -> bool {
    let (dx, dy) = (p[0] - o[0], p[1] - o[1]);
    dx * dx + dy * dy <= r * r
}

/// `normal . p + offset = 0`, normal of unit length pointing up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    pub normal: [f64; 3],
    pub offset: f64,
}

impl Plane {
    /// Height of `p` above the plane.
    pub fn height(&self, p: &[f64; 3]) -> f64 {
        self.normal[0] * p[0] + self.normal[1] * p[1] + self.normal[2] * p[2] + self.offset
    }

    /// The horizontal plane at height `z`.
    pub fn level(z: f64) -> Plane {
        Plane {
            normal: [0.0, 0.0, 1.0],
            offset: -z,
        }
    }
}

/// Centroid, principal axes (largest spread first, unit length) and the spread (standard
/// deviation) along each.
#[derive(Clone, Debug, PartialEq)]
pub struct Axes {
    pub centroid: [f64; 3],
    pub axes: [[f64; 3]; 3],
    pub spread: [f64; 3],
}

/// The eigendecomposition of the points' covariance (faer); None under 3 points.
pub fn principal_axes(points: &[[f64; 3]]) -> Option<Axes> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mut c = [0.0; 3];
    for p in points {
        (0..3).for_each(|k| c[k] += p[k] / n);
    }
    let cov = Mat::<f64>::from_fn(3, 3, |i, j| {
        points
            .iter()
            .map(|p| (p[i] - c[i]) * (p[j] - c[j]))
            .sum::<f64>()
            / n
    });
    let e = cov.self_adjoint_eigen(Side::Lower).ok()?;
    let (s, u) = (e.S(), e.U());
    // faer sorts eigenvalues ascending: the largest spread is the last column.
    let col = |k: usize| [u[(0, k)], u[(1, k)], u[(2, k)]];
    Some(Axes {
        centroid: c,
        axes: [col(2), col(1), col(0)],
        spread: [s[2], s[1], s[0]].map(|v: f64| v.max(0.0).sqrt()),
    })
}

/// The least-squares plane through the points (normal: the axis of least spread, turned up).
pub fn fit_plane(points: &[[f64; 3]]) -> Option<Plane> {
    let a = principal_axes(points)?;
    let mut n = a.axes[2];
    if n[2] < 0.0 {
        n = n.map(|v| -v);
    }
    Some(Plane {
        normal: n,
        offset: -(n[0] * a.centroid[0] + n[1] * a.centroid[1] + n[2] * a.centroid[2]),
    })
}

/// The table: the plane (normal within 25 degrees of vertical) that the most points lie within
/// `tolerance` of, by RANSAC over point triples from a fixed seed, refitted on its inliers; None
/// when no such plane holds a fifth of the points.
pub fn fit_table(points: &[[f64; 3]], tolerance: f64) -> Option<Plane> {
    let pts: Vec<[f64; 3]> = points
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .copied()
        .collect();
    if pts.len() < 3 {
        return None;
    }
    // Inlier counts on at most ~4000 points: the table is most of the view.
    let step = (pts.len() / 4000).max(1);
    let sample: Vec<[f64; 3]> = pts.iter().step_by(step).copied().collect();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = |m: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % m as u64) as usize
    };
    let inliers = |pl: &Plane| {
        sample
            .iter()
            .filter(|p| pl.height(p).abs() < tolerance)
            .count()
    };
    let mut best: Option<(usize, Plane)> = None;
    for _ in 0..300 {
        let (a, b, c) = (
            sample[next(sample.len())],
            sample[next(sample.len())],
            sample[next(sample.len())],
        );
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let mut n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len < 1e-9 {
            continue;
        }
        n = n.map(|x| x / len);
        if n[2] < 0.0 {
            n = n.map(|x| -x);
        }
        if n[2] < 25f64.to_radians().cos() {
            continue;
        }
        let pl = Plane {
            normal: n,
            offset: -(n[0] * a[0] + n[1] * a[1] + n[2] * a[2]),
        };
        let k = inliers(&pl);
        if best.as_ref().is_none_or(|(b, _)| k > *b) {
            best = Some((k, pl));
        }
    }
    let (k, pl) = best?;
    if k * 5 < sample.len() {
        return None;
    }
    let on: Vec<[f64; 3]> = pts
        .iter()
        .filter(|p| pl.height(p).abs() < tolerance)
        .copied()
        .collect();
    fit_plane(&on).filter(|p| p.normal[2] >= 25f64.to_radians().cos())
}

/// A top-down grasp: the pads' centre, the yaw of the closing direction (radians, base frame), the
/// opening to close from, and how it holds the object's points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    pub position: [f64; 3],
    pub yaw: f64,
    pub width: f64,
    /// The object's points between the pads.
    pub held: usize,
    /// Of the object's points, the share between the pads.
    pub held_share: f64,
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NoGrasp {
    #[error("no points of the object above the table")]
    NoPoints,
    #[error("the object is {0:.3} m across its narrowest side, the gripper opens to {1:.3} m")]
    TooWide(f64, f64),
    #[error("every grasp within reach of the object's axes puts a finger on a neighbour, on the object or in the table")]
    Blocked,
}

/// A candidate grasp in the search: centre (x, y), pads' centre height above the table, width, yaw.
#[derive(Clone, Copy, Debug)]
struct Pose {
    x: f64,
    y: f64,
    h: f64,
    width: f64,
    yaw: f64,
}

/// Where a point stands to the gripper at `pose`: across the closing axis (a), along the jaw (b),
/// height above the table.
fn local(p: &[f64; 3], pose: &Pose, table: &Plane) -> (f64, f64, f64) {
    let (c, s) = (pose.yaw.cos(), pose.yaw.sin());
    let (dx, dy) = (p[0] - pose.x, p[1] - pose.y);
    (dx * c + dy * s, -dx * s + dy * c, table.height(p))
}

/// Points bucketed on a horizontal grid, so that a pose visits only those under its footprint (a
/// neighbour's thousands of points against the few a finger could meet).
struct Buckets {
    cell: f64,
    x0: f64,
    y0: f64,
    nx: usize,
    ny: usize,
    /// Cell `k`'s points: `points[start[k]..start[k + 1]]`.
    start: Vec<usize>,
    points: Vec<[f64; 3]>,
}

impl Buckets {
    fn new(points: &[[f64; 3]]) -> Buckets {
        Buckets::with_cell(points, 0.01)
    }

    /// `cell` metres square (a cell larger than the points' spread: one bucket, a scan of all).
    fn with_cell(points: &[[f64; 3]], cell: f64) -> Buckets {
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        // No points: one empty cell (`any_near` looks at none).
        let nx = ((hi[0] - lo[0]).max(0.0) / cell) as usize + 1;
        let ny = ((hi[1] - lo[1]).max(0.0) / cell) as usize + 1;
        let cell_of = |p: &[f64; 3]| {
            let x = (((p[0] - lo[0]) / cell) as usize).min(nx - 1);
            let y = (((p[1] - lo[1]) / cell) as usize).min(ny - 1);
            y * nx + x
        };
        let mut start = vec![0usize; nx * ny + 1];
        for p in points {
            start[cell_of(p) + 1] += 1;
        }
        for k in 0..nx * ny {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut sorted = vec![[0.0; 3]; points.len()];
        for p in points {
            let c = cell_of(p);
            sorted[fill[c]] = *p;
            fill[c] += 1;
        }
        Buckets {
            cell,
            x0: lo[0],
            y0: lo[1],
            nx,
            ny,
            start,
            points: sorted,
        }
    }

    /// Whether any point within `half` (x, y) of `centre` satisfies `f`.
    fn any_near(&self, centre: [f64; 2], half: [f64; 2], f: impl Fn(&[f64; 3]) -> bool) -> bool {
        if self.points.is_empty() {
            return false;
        }
        let range = |c: f64, h: f64, o: f64, n: usize| {
            let a = ((c - h - o) / self.cell).floor().max(0.0) as usize;
            let b = ((c + h - o) / self.cell).floor();
            if b < 0.0 {
                return (1, 0);
            }
            (a, (b as usize).min(n - 1))
        };
        let (xa, xb) = range(centre[0], half[0], self.x0, self.nx);
        let (ya, yb) = range(centre[1], half[1], self.y0, self.ny);
        (ya..=yb).any(|y| {
            (xa..=xb).any(|x| {
                let k = y * self.nx + x;
                self.points[self.start[k]..self.start[k + 1]].iter().any(&f)
            })
        })
    }
}

/// Object points between the pads; None where a finger would hit the table or the object's own points
/// (seen, or hidden behind what was seen), or where a neighbour's point lies over a finger or between
/// the fingers at any height above the pads' bottom. With `maybe` (where the object may go on unseen,
/// not solid for the fingers), each seen point between the pads worth two and each of `maybe` one.
fn evaluate_with(
    object: &[[f64; 3]],
    hidden_self: &[[f64; 3]],
    maybe: &[[f64; 3]],
    others: &Buckets,
    table: &Plane,
    g: &Gripper,
    pose: &Pose,
) -> Option<usize> {
    let bottom = pose.h - g.pad_height / 2.0;
    if bottom < g.table_clearance || pose.width > g.max_width || pose.width <= 0.0 {
        return None;
    }
    let finger = |(a, b, h): (f64, f64, f64)| {
        a.abs() > pose.width / 2.0
            && a.abs() <= pose.width / 2.0 + g.finger_thickness + g.margin
            && b.abs() <= g.pad_length / 2.0 + g.margin
            && h >= bottom
            && h <= bottom + g.body_height
    };
    // No neighbour's point above the pads' bottom over the fingers or between them (closing would
    // take the neighbour too or push it), however high: the gripper comes down from above, and
    // what is under a surface seen is that object's.
    let over = |(a, b, h): (f64, f64, f64)| {
        a.abs() <= pose.width / 2.0 + g.finger_thickness + g.margin
            && b.abs() <= g.pad_length / 2.0 + g.margin
            && h >= bottom
    };
    // The footprint `over` reaches, as a horizontal box around the pose.
    let (ea, eb) = (
        pose.width / 2.0 + g.finger_thickness + g.margin,
        g.pad_length / 2.0 + g.margin,
    );
    let (c, s) = (pose.yaw.cos().abs(), pose.yaw.sin().abs());
    let half = [c * ea + s * eb + 1e-9, s * ea + c * eb + 1e-9];
    if others.any_near([pose.x, pose.y], half, |p| over(local(p, pose, table)))
        || object
            .iter()
            .chain(hidden_self)
            .any(|p| finger(local(p, pose, table)))
    {
        return None;
    }
    let held = |p: &&[f64; 3]| {
        let (a, b, h) = local(p, pose, table);
        a.abs() <= pose.width / 2.0
            && b.abs() <= g.pad_length / 2.0
            && h >= bottom
            && h <= bottom + g.pad_height
    };
    let seen = object.iter().filter(held).count();
    if maybe.is_empty() {
        return Some(seen);
    }
    // Drawn towards where the object may go on, the opening still keeps the margin clear of what was
    // seen of it (the fingers come down open), and holds some of it.
    let crowded = object.iter().any(|p| {
        let (a, b, h) = local(p, pose, table);
        a.abs() > pose.width / 2.0 - g.margin
            && a.abs() <= pose.width / 2.0
            && b.abs() <= g.pad_length / 2.0 + g.margin
            && h >= bottom
            && h <= bottom + g.body_height
    });
    if crowded {
        return None;
    }
    Some(match seen {
        0 => 0,
        _ => 2 * seen + maybe.iter().filter(held).count(),
    })
}

/// Coordinate ascent over (x, y, pad height, width, yaw) from `start` (worth `score`) on `eval`, the
/// object's points between the pads (None: the pose collides).
fn climb(start: Pose, score: usize, eval: &dyn Fn(&Pose) -> Option<usize>) -> (usize, Pose) {
    let (mut pose, mut score) = (start, score);
    for _ in 0..60 {
        let mut improved = false;
        for (k, step) in [
            (0, 0.005),
            (0, -0.005),
            (1, 0.005),
            (1, -0.005),
            (2, 0.005),
            (2, -0.005),
            (3, 0.005),
            (3, -0.005),
            (4, 5f64.to_radians()),
            (4, -(5f64.to_radians())),
        ] {
            let mut p = pose;
            let (c, s) = (pose.yaw.cos(), pose.yaw.sin());
            match k {
                0 => (p.x, p.y) = (p.x + step * c, p.y + step * s),
                1 => (p.x, p.y) = (p.x - step * s, p.y + step * c),
                2 => p.h += step,
                3 => p.width += step,
                _ => p.yaw += step,
            }
            let Some(v) = eval(&p) else {
                continue;
            };
            // Strictly more points only: narrowing the opening onto what the camera saw would
            // put a finger on the side it did not see.
            if v > score {
                (pose, score, improved) = (p, v, true);
                break;
            }
        }
        if !improved {
            break;
        }
    }
    (score, pose)
}

/// The grasp of `object`'s points (those above the table) among `others` (every other point above
/// the table the fingers could meet); `eye`, the camera's position in the points' frame where known,
/// lets the fingers keep out of what lies hidden behind the points (`Gripper::hidden_depth`).
pub fn plan_grasp(
    object: &[[f64; 3]],
    others: &[[f64; 3]],
    table: &Plane,
    g: &Gripper,
    eye: Option<[f64; 3]>,
) -> Result<Grasp, NoGrasp> {
    let object: Vec<[f64; 3]> = object
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()) && table.height(p) > 0.0)
        .copied()
        .collect();
    // The footprint's axes: the points flattened onto the horizontal (a tall object's largest
    // spread is vertical and says nothing about which way to close).
    let flat: Vec<[f64; 3]> = object.iter().map(|p| [p[0], p[1], 0.0]).collect();
    let axes = principal_axes(&flat).ok_or(NoGrasp::NoPoints)?;
    // At most ~600 of the object's points, and only the neighbours' points a finger could reach.
    let full = object;
    let object: Vec<[f64; 3]> = full
        .iter()
        .step_by((full.len() / 600).max(1))
        .copied()
        .collect();
    let radius = object
        .iter()
        .map(|p| (p[0] - axes.centroid[0]).hypot(p[1] - axes.centroid[1]))
        .fold(0.0, f64::max)
        + g.max_width
        + g.finger_thickness;
    let others_all = others;
    let mut others: Vec<[f64; 3]> = others
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()) && within(p, &axes.centroid, radius))
        .copied()
        .collect();
    let top = full
        .iter()
        .map(|p| table.height(p))
        .fold(f64::MIN, f64::max);
    // Where a neighbour in front hides the object's top, the object may go on: worth half a seen
    // point between the pads, so that the opening reaches over as much of it as it can.
    let maybe = match eye {
        Some(eye) => hidden_top(&full, others_all, eye, table, top, HIDDEN_REACH),
        None => vec![],
    };
    // The object's own hidden side is solid for the fingers too, and it widens the opening.
    let mut hidden_self = vec![];
    if let Some(eye) = eye.filter(|_| g.hidden_depth > 0.0) {
        let behind_others = behind(&others, eye, g.hidden_depth, table);
        others.extend(behind_others);
        hidden_self = behind(&object, eye, g.hidden_depth, table);
    }
    // The horizontal direction of least spread closes the fingers: the narrow side.
    let major = axes.axes[0];
    let yaw_major = major[1].atan2(major[0]);
    // The pads' bottom no lower than the object's lowest point seen: under an object lying on
    // another is the support, whose top the object hides (chosen on seed 2 against 3 mm above and
    // below it).
    let lowest = full
        .iter()
        .map(|p| table.height(p))
        .fold(f64::MAX, f64::min);
    // Unless only the object's top was seen (within 5 mm) and a neighbour in front hides its sides
    // (the space a pad's height below its top is hidden by the neighbour, not by the object): then
    // the pads may go as low as the table lets (chosen on seeds 2 and 3 against a pad's height of
    // seen sides).
    let sides_hidden = lowest > top - 0.005
        && eye.is_some_and(|eye| {
            !hidden_top(&full, others_all, eye, table, top - g.pad_height, 0.01).is_empty()
        });
    let floor = if sides_hidden { 0.0 } else { lowest };
    let extent_over = |points: &mut dyn Iterator<Item = &[f64; 3]>, yaw: f64| {
        let pose = Pose {
            x: axes.centroid[0],
            y: axes.centroid[1],
            h: 0.0,
            width: 0.0,
            yaw,
        };
        points.fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            let a = local(p, &pose, table).0;
            (lo.min(a), hi.max(a))
        })
    };
    // Over every point, the hidden side too: the extremes decide whether the fingers clear it.
    let extent = |yaw: f64| extent_over(&mut full.iter().chain(&hidden_self), yaw);
    let start_at = |yaw: f64| {
        let (lo, hi) = extent(yaw);
        let width = hi - lo + 2.0 * g.clearance;
        let (c, s) = (yaw.cos(), yaw.sin());
        let mid = 0.5 * (lo + hi);
        Pose {
            x: axes.centroid[0] + mid * c,
            y: axes.centroid[1] + mid * s,
            // Pads over the object's top 3 cm, or down to just above the table for a low object.
            h: (top - g.pad_height / 2.0).max(floor.max(g.table_clearance) + g.pad_height / 2.0),
            width,
            yaw,
        }
    };
    let across = yaw_major + std::f64::consts::FRAC_PI_2;
    // The principal axes of a square footprint point anywhere: the narrowest direction of what was
    // seen (a caliper turned in 5 degree steps) is a third start where it differs from both.
    let width_seen = |yaw: f64| {
        let (lo, hi) = extent_over(&mut full.iter(), yaw);
        hi - lo
    };
    let (caliper, narrowest) = (0..36)
        .map(|i| {
            (
                i as f64 * 5f64.to_radians(),
                width_seen(i as f64 * 5f64.to_radians()),
            )
        })
        .fold((0.0, f64::MAX), |b, c| if c.1 < b.1 { c } else { b });
    // Too wide by what was seen: the guessed hidden side and the clearance may shrink to fit.
    if narrowest > g.max_width {
        return Err(NoGrasp::TooWide(narrowest, g.max_width));
    }
    let mut starts = vec![start_at(across), start_at(yaw_major)];
    if [across, yaw_major]
        .iter()
        .all(|&y| wrap(caliper - y).abs() > 10f64.to_radians())
    {
        starts.push(start_at(caliper));
    }
    // The pads stay near the middle of the object's length along the jaw, where a round object is
    // widest and a long one balances: the points the camera saw crowd on the faces turned to it.
    let (mid, band) = {
        let (lo_a, hi_a) = extent(across);
        let (lo_m, hi_m) = extent(yaw_major);
        let (c, s) = (yaw_major.cos(), yaw_major.sin());
        let (m, a) = (0.5 * (lo_m + hi_m), 0.5 * (lo_a + hi_a));
        (
            [
                axes.centroid[0] + m * c - a * s,
                axes.centroid[1] + m * s + a * c,
            ],
            (MIDDLE_BAND * (hi_m - lo_m).max(hi_a - lo_a)).max(0.01),
        )
    };
    // Seeds slid along the jaw over the object's length (1 cm steps); the local search climbs from
    // the three best that no finger collides in.
    let buckets = Buckets::new(&others);
    let search = |starts: &[Pose], middle: bool| -> Option<(usize, Pose)> {
        let eval = |p: &Pose| {
            let along_jaw = -(p.x - mid[0]) * p.yaw.sin() + (p.y - mid[1]) * p.yaw.cos();
            if (middle && along_jaw.abs() > band) || p.h - g.pad_height / 2.0 < floor - 1e-9 {
                return None;
            }
            evaluate_with(&object, &hidden_self, &maybe, &buckets, table, g, p)
        };
        let mut seeds: Vec<(usize, Pose)> = vec![];
        for start in starts {
            let jaw = start.yaw + std::f64::consts::FRAC_PI_2;
            let (lo, hi) = extent(jaw);
            let (c, s) = (jaw.cos(), jaw.sin());
            let steps = ((hi - lo) / 2.0 / 0.01).floor() as i64;
            // At each place the widest free opening (what was seen of a partly hidden object
            // may be less than it is), the pads raised in 5 mm steps where they are not free (a
            // thin object lying on another leaves them no room below its top's 3 cm).
            let base = start.width.min(g.max_width);
            for k in -steps..=steps {
                let d = 0.5 * (lo + hi) + k as f64 * 0.01;
                let free = (0..5).find_map(|lift| {
                    [g.max_width, 0.5 * (base + g.max_width), base]
                        .iter()
                        .find_map(|&width| {
                            let pose = Pose {
                                x: start.x + d * c,
                                y: start.y + d * s,
                                h: start.h + 0.005 * lift as f64,
                                width,
                                ..*start
                            };
                            eval(&pose).map(|v| (v, pose))
                        })
                });
                seeds.extend(free);
            }
        }
        seeds.sort_by_key(|s| std::cmp::Reverse(s.0));
        seeds
            .iter()
            .take(3)
            .map(|&(v, start)| climb(start, v, &eval))
            .filter(|(score, _)| *score > 0)
            .fold(None, |best: Option<(usize, Pose)>, c| match best {
                Some(b) if b.0 >= c.0 => Some(b),
                _ => Some(c),
            })
    };
    // Turned off the narrow axis only where no straight grasp is free: closing slanted across the
    // sides, the pads hold by friction alone, within about 30 degrees of their normals. Off the
    // middle likewise only where the middle is blocked.
    let turned: Vec<Pose> = [-15.0, 15.0, -30.0, 30.0f64]
        .iter()
        .map(|d| start_at(across + d.to_radians()))
        .collect();
    // Where the clearance fits the opening first: the pads' count favours closing across the long
    // side, whose points are more, even where the opening is then too tight for the hidden side.
    let (roomy, tight): (Vec<Pose>, Vec<Pose>) =
        starts.iter().partition(|p| p.width <= g.max_width);
    let best = [&roomy, &tight, &turned]
        .iter()
        .find_map(|s| search(s, true).or_else(|| search(s, false)));
    let (_, pose) = best.ok_or(NoGrasp::Blocked)?;
    let held = evaluate_with(&object, &hidden_self, &[], &buckets, table, g, &pose).unwrap_or(0);
    // The pads' centre in the base frame: the plane point under (x, y) raised by h along the normal.
    let n = table.normal;
    let below = -(n[0] * pose.x + n[1] * pose.y + table.offset) / n[2];
    Ok(Grasp {
        position: [
            pose.x + n[0] * pose.h,
            pose.y + n[1] * pose.h,
            below + n[2] * pose.h,
        ],
        yaw: wrap(pose.yaw),
        width: pose.width,
        held,
        held_share: held as f64 / object.len() as f64,
    })
}

/// An angle in (-pi/2, pi/2]: a parallel gripper closes the same way at yaw and yaw + pi.
fn wrap(yaw: f64) -> f64 {
    let pi = std::f64::consts::PI;
    let mut y = yaw.rem_euclid(pi);
    if y > pi / 2.0 {
        y -= pi;
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The search's pose of a grasp over `table`.
    fn pose_of(gr: &Grasp, table: &Plane) -> Pose {
        Pose {
            x: gr.position[0],
            y: gr.position[1],
            h: table.height(&gr.position),
            width: gr.width,
            yaw: gr.yaw,
        }
    }

    /// The visible surface of a box lying on the table at height `z0`: a grid of points on its
    /// top and on its sides, the box turned by `yaw` about the vertical.
    fn bar(centre: [f64; 2], size: [f64; 3], yaw: f64, z0: f64) -> Vec<[f64; 3]> {
        let (c, s) = (yaw.cos(), yaw.sin());
        let mut out = vec![];
        let step = 0.004;
        let n = |l: f64| (l / step).round().max(1.0) as usize;
        let to_base =
            |u: f64, v: f64, h: f64| [centre[0] + u * c - v * s, centre[1] + u * s + v * c, z0 + h];
        for i in 0..=n(size[0]) {
            let u = -size[0] / 2.0 + size[0] * i as f64 / n(size[0]) as f64;
            for j in 0..=n(size[1]) {
                let v = -size[1] / 2.0 + size[1] * j as f64 / n(size[1]) as f64;
                out.push(to_base(u, v, size[2]));
            }
            for k in 0..n(size[2]) {
                let h = size[2] * k as f64 / n(size[2]) as f64;
                out.push(to_base(u, -size[1] / 2.0, h));
                out.push(to_base(u, size[1] / 2.0, h));
            }
        }
        out
    }

    #[test]
    fn principal_axes_of_a_turned_bar_follow_it() {
        let yaw = 30f64.to_radians();
        let pts = bar([0.6, 0.1], [0.20, 0.03, 0.02], yaw, 0.75);
        let a = principal_axes(&pts).unwrap();
        // The long axis is the bar's, to a degree.
        let along = (a.axes[0][0] * yaw.cos() + a.axes[0][1] * yaw.sin()).abs();
        assert!(along > 1f64.to_radians().cos(), "{:?}", a.axes[0]);
        // A uniform spread over 0.2 m has a standard deviation of 0.2 / sqrt(12).
        assert!(
            (a.spread[0] - 0.2 / 12f64.sqrt()).abs() < 0.004,
            "{:?}",
            a.spread
        );
        assert!((a.centroid[0] - 0.6).abs() < 1e-3 && (a.centroid[1] - 0.1).abs() < 1e-3);
        assert!(principal_axes(&pts[..2]).is_none());
    }

    #[test]
    fn the_table_is_found_under_the_objects_and_the_noise() {
        // A table tilted by 2 degrees about y at 0.75 m, 2 mm noise, a box and stray points above.
        let tilt = 2f64.to_radians();
        let mut pts = vec![];
        let mut s = 1u64;
        let mut noise = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.004
        };
        for i in 0..60 {
            for j in 0..60 {
                let (x, y) = (0.4 + i as f64 * 0.01, -0.3 + j as f64 * 0.01);
                pts.push([x, y, 0.75 + (x - 0.4) * tilt.tan() + noise()]);
            }
        }
        pts.extend(bar([0.6, 0.0], [0.1, 0.1, 0.1], 0.0, 0.76));
        pts.extend((0..200).map(|k| [0.5 + k as f64 * 1e-3, 0.2, 1.2]));
        let t = fit_table(&pts, 0.01).unwrap();
        let want = [-tilt.sin(), 0.0, tilt.cos()];
        let dot: f64 = (0..3).map(|k| t.normal[k] * want[k]).sum();
        assert!(dot > 0.3f64.to_radians().cos(), "{:?}", t.normal);
        assert!(t.height(&[0.4, 0.0, 0.75]).abs() < 0.002, "{t:?}");
        assert!(t.height(&[0.6, 0.0, 0.86]) > 0.09);
        // A wall (vertical points) is no table.
        let wall: Vec<[f64; 3]> = (0..400)
            .map(|k| [1.0, (k % 20) as f64 * 0.01, 0.5 + (k / 20) as f64 * 0.01])
            .collect();
        assert!(fit_table(&wall, 0.01).is_none());
    }

    #[test]
    fn a_knife_is_grasped_across_its_blade_wherever_it_points() {
        let table = Plane::level(0.75);
        let g = Gripper::default();
        for deg in [0.0, 40.0, 90.0, -65.0] {
            let yaw = f64::to_radians(deg);
            let knife = bar([0.7, -0.05], [0.20, 0.02, 0.015], yaw, 0.75);
            let grasp = plan_grasp(&knife, &[], &table, &g, None).unwrap();
            // Closing across the blade: the closing direction is perpendicular to the knife.
            let across =
                (grasp.yaw - yaw - std::f64::consts::FRAC_PI_2).rem_euclid(std::f64::consts::PI);
            let off = across.min(std::f64::consts::PI - across);
            assert!(
                off < 6f64.to_radians(),
                "{deg}: yaw {}",
                grasp.yaw.to_degrees()
            );
            // Nothing around it: the gripper opens as wide as it can over a knife that needs
            // 0.02 m and the clearance.
            assert!((grasp.width - g.max_width).abs() < 1e-9, "{}", grasp.width);
            // Low object: the fingertips stay above the table.
            assert!(grasp.position[2] - g.pad_height / 2.0 >= 0.75 + g.table_clearance - 1e-9);
            assert!(grasp.held > 10);
        }
    }

    #[test]
    fn a_tall_object_closes_across_its_narrow_footprint_side() {
        // 4 x 9 cm footprint, 22 cm tall, turned 30 degrees: the points' largest spread is
        // vertical, the footprint's narrow side is the bar's v axis.
        let table = Plane::level(0.75);
        let g = Gripper::default();
        let yaw = 30f64.to_radians();
        let bottle = bar([0.7, 0.0], [0.09, 0.04, 0.22], yaw, 0.75);
        let a = principal_axes(&bottle).unwrap();
        assert!(a.axes[0][2].abs() > 0.9, "{:?}", a.axes[0]);
        let grasp = plan_grasp(&bottle, &[], &table, &g, None).unwrap();
        let off = wrap(grasp.yaw - yaw - std::f64::consts::FRAC_PI_2).abs();
        assert!(off < 6f64.to_radians(), "yaw {}", grasp.yaw.to_degrees());
    }

    #[test]
    fn a_thin_object_lying_on_another_is_held_above_its_hidden_support() {
        // A spoon 2 cm thick on a box 10 cm tall whose top, under and around the spoon, the camera
        // does not see: the pads may not reach below the spoon's lowest point into the box.
        let table = Plane::level(0.75);
        let g = Gripper::default();
        let spoon = bar([0.7, 0.0], [0.03, 0.15, 0.02], 0.0, 0.85);
        let grasp = plan_grasp(&spoon, &[], &table, &g, None).unwrap();
        let bottom = grasp.position[2] - g.pad_height / 2.0;
        assert!(bottom >= 0.85 - 1e-9, "pads' bottom {bottom}");
        // Still across the spoon and holding it: the pads' band meets its 2 cm.
        assert!(bottom < 0.87 && grasp.held > 10, "{grasp:?}");
        assert!(grasp.yaw.abs() < 6f64.to_radians(), "{}", grasp.yaw);
    }

    #[test]
    fn too_wide_and_empty_objects_get_no_grasp_and_say_why() {
        let table = Plane::level(0.75);
        let g = Gripper::default();
        let wide = bar([0.7, 0.0], [0.16, 0.14, 0.05], 0.0, 0.75);
        match plan_grasp(&wide, &[], &table, &g, None) {
            Err(NoGrasp::TooWide(w, max)) => assert!((w - 0.14).abs() < 0.01 && max == 0.1, "{w}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            plan_grasp(&[], &[], &table, &g, None),
            Err(NoGrasp::NoPoints)
        );
        // Points under the table are not the object's.
        assert_eq!(
            plan_grasp(&[[0.7, 0.0, 0.7]; 10], &[], &table, &g, None),
            Err(NoGrasp::NoPoints)
        );
    }

    /// The gripper comes down from above: a neighbour's surface over a finger blocks it however high
    /// it is (its side below, towards the finger, is not seen), over the pads or well above them.
    #[test]
    fn a_neighbour_high_over_a_finger_blocks_it() {
        let table = Plane::level(0.75);
        let g = Gripper::default();
        let object = bar([0.7, 0.0], [0.04, 0.12, 0.06], 0.0, 0.75);
        let pose = Pose {
            x: 0.7,
            y: 0.0,
            h: 0.06 - g.pad_height / 2.0,
            width: 0.06,
            yaw: 0.0,
        };
        assert!(evaluate(&object, &[], &[], &table, &g, &pose).is_some());
        // A point of a tall neighbour's top over the +x finger (x 0.73-0.742), at 0.05 m and at
        // 0.3 m above the pads' bottom (the fingers and the body reach 0.12 m).
        for above in [0.05, 0.3] {
            let top = [[0.735, 0.0, 0.75 + 0.045 + above]];
            assert!(
                evaluate(&object, &[], &top, &table, &g, &pose).is_none(),
                "{above}"
            );
        }
        // Beside the finger, beyond its thickness and margin, it does not.
        let beside = [[0.76, 0.0, 0.75 + 0.3]];
        assert!(evaluate(&object, &[], &beside, &table, &g, &pose).is_some());
    }

    #[test]
    fn fingers_keep_off_a_neighbour() {
        let table = Plane::level(0.75);
        let g = Gripper::default();
        // A 4 cm wide box, 12 cm long along y: fingers close along x. A neighbour stands 1 cm
        // to its +x side over the box's middle: the grasp moves along the box past the neighbour.
        let object = bar([0.7, 0.0], [0.04, 0.12, 0.06], 0.0, 0.75);
        let neighbour = bar([0.74, 0.0], [0.02, 0.04, 0.08], 0.0, 0.75);
        let grasp = plan_grasp(&object, &neighbour, &table, &g, None).unwrap();
        assert!(grasp.yaw.abs() < 6f64.to_radians(), "{}", grasp.yaw);
        let pose = pose_of(&grasp, &table);
        assert!(evaluate(&object, &[], &neighbour, &table, &g, &pose).is_some());
        // The jaw left the neighbour's 4 cm (|y| < 0.02 + pad/2 would put the finger on it).
        assert!(
            grasp.position[1].abs() >= 0.02 + g.pad_length / 2.0 - 1e-9,
            "{:?}",
            grasp.position
        );
        // Walled in on both sides along its whole length: no grasp.
        let mut walls = bar([0.74, 0.0], [0.02, 0.2, 0.08], 0.0, 0.75);
        walls.extend(bar([0.66, 0.0], [0.02, 0.2, 0.08], 0.0, 0.75));
        walls.extend(bar([0.7, 0.075], [0.1, 0.02, 0.08], 0.0, 0.75));
        walls.extend(bar([0.7, -0.075], [0.1, 0.02, 0.08], 0.0, 0.75));
        assert_eq!(
            plan_grasp(&object, &walls, &table, &g, None),
            Err(NoGrasp::Blocked)
        );
    }

    #[test]
    fn what_lies_behind_a_neighbours_face_is_solid_when_the_camera_is_known() {
        let table = Plane::level(0.75);
        let g = Gripper::default();
        let eye = [0.15, 0.0, 1.25];
        // 4 cm across x, 12 cm along y: the near finger closes from x in [0.652, 0.67). A wall seen
        // only by its face towards the camera, at x = 0.645 along the whole box: its face misses the
        // finger, the 1 cm behind it (along the camera's rays) does not.
        let object = bar([0.7, 0.0], [0.04, 0.12, 0.06], 0.0, 0.75);
        let mut face = vec![];
        for i in 0..=50 {
            for k in 0..=30 {
                face.push([0.645, -0.1 + 0.004 * i as f64, 0.75 + 0.004 * k as f64]);
            }
        }
        let pose = |gr: &Grasp| pose_of(gr, &table);
        let mut hidden = face.clone();
        hidden.extend(behind(&face, eye, 0.01, &table));
        // Blind to it, the near finger lands in the wall.
        let blind = plan_grasp(&object, &face, &table, &g, None).unwrap();
        assert!(evaluate(&object, &[], &hidden, &table, &g, &pose(&blind)).is_none());
        // Knowing the camera: no grasp, or one whose fingers keep out of the wall's hidden side.
        match plan_grasp(&object, &face, &table, &g, Some(eye)) {
            Err(e) => assert_eq!(e, NoGrasp::Blocked),
            Ok(gr) => {
                assert!(
                    evaluate(&object, &[], &hidden, &table, &g, &pose(&gr)).is_some(),
                    "{gr:?}"
                );
                assert!(
                    (gr.yaw - blind.yaw).abs() > 10f64.to_radians()
                        || (gr.position[0] - blind.position[0])
                            .hypot(gr.position[1] - blind.position[1])
                            > 0.01,
                    "{gr:?} vs {blind:?}"
                );
            }
        }
        // Behind: along the ray from the eye, 1 cm further, none under the table.
        let b = behind(&[[0.645, 0.0, 0.8]], eye, 0.01, &table);
        assert_eq!(b.len(), 1);
        let d = [0.645 - eye[0], 0.0, 0.8 - eye[2]];
        let len = (d[0] * d[0] + d[2] * d[2]).sqrt();
        assert!((b[0][0] - (0.645 + 0.01 * d[0] / len)).abs() < 1e-12);
        assert!((b[0][2] - (0.8 + 0.01 * d[2] / len)).abs() < 1e-12);
        assert!(behind(&[[0.645, 0.0, 0.752]], eye, 0.01, &table).is_empty());
    }

    /// `evaluate_with` without hidden space, the neighbours bucketed here.
    fn evaluate(
        object: &[[f64; 3]],
        hidden_self: &[[f64; 3]],
        others: &[[f64; 3]],
        table: &Plane,
        g: &Gripper,
        pose: &Pose,
    ) -> Option<usize> {
        evaluate_with(
            object,
            hidden_self,
            &[],
            &Buckets::new(others),
            table,
            g,
            pose,
        )
    }

    /// Numbers in [0, 1) from a fixed xorshift generator.
    fn uniform(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn buckets_find_what_a_scan_of_every_point_finds() {
        // 2000 points over 0.4 x 0.3 m from a fixed generator; 500 boxes anywhere around them (some
        // off the grid, some thinner than a cell).
        let mut next = uniform(0x2545_F491_4F6C_DD1D);
        let pts: Vec<[f64; 3]> = (0..2000)
            .map(|_| [0.5 + 0.4 * next(), -0.15 + 0.3 * next(), 0.7 + 0.1 * next()])
            .collect();
        let b = Buckets::new(&pts);
        let mut found = 0;
        for _ in 0..500 {
            let c = [0.4 + 0.6 * next(), -0.25 + 0.5 * next()];
            let half = [0.03 * next(), 0.03 * next()];
            let high = 0.7 + 0.1 * next();
            let f = |p: &[f64; 3]| p[2] > high;
            let near =
                |p: &&[f64; 3]| (p[0] - c[0]).abs() <= half[0] && (p[1] - c[1]).abs() <= half[1];
            let scan = pts.iter().filter(near).any(f);
            let kept = |p: &[f64; 3]| near(&p) && f(p);
            assert_eq!(b.any_near(c, half, kept), scan, "box at {c:?} +- {half:?}");
            found += scan as usize;
        }
        assert!(found > 50 && found < 450, "{found} boxes hold a point");
        assert!(!Buckets::new(&[]).any_near([0.0, 0.0], [1.0, 1.0], |_| true));
    }

    #[test]
    fn a_pose_turned_any_way_sees_through_the_buckets_what_it_sees_in_every_point() {
        // Neighbours' points scattered round a small box; poses at random places, widths, heights and
        // turns (some within a degree of 45): the buckets' answer against one bucket of every point.
        let mut next = uniform(0x9E37_79B9_7F4A_7C15);
        let table = Plane::level(0.72);
        let g = Gripper::default();
        let object = bar([0.8, 0.0], [0.04, 0.06, 0.05], 0.3, 0.72);
        let others: Vec<[f64; 3]> = (0..80)
            .map(|_| {
                [
                    0.65 + 0.3 * next(),
                    -0.15 + 0.3 * next(),
                    0.72 + 0.12 * next(),
                ]
            })
            .collect();
        // One bucket holding every point: a scan of all of them.
        let every = Buckets::with_cell(&others, 10.0);
        assert_eq!((every.nx, every.ny), (1, 1));
        let buckets = Buckets::new(&others);
        let (mut free, mut blocked) = (0, 0);
        for i in 0..2000 {
            let yaw = if i % 4 == 0 {
                std::f64::consts::FRAC_PI_4 + (next() - 0.5).to_radians()
            } else {
                std::f64::consts::PI * (next() - 0.5)
            };
            let pose = Pose {
                x: 0.78 + 0.04 * next(),
                y: -0.02 + 0.04 * next(),
                h: 0.02 + 0.06 * next(),
                width: 0.02 + 0.08 * next(),
                yaw,
            };
            let a = evaluate_with(&object, &[], &[], &buckets, &table, &g, &pose);
            let b = evaluate_with(&object, &[], &[], &every, &table, &g, &pose);
            assert_eq!(a, b, "{pose:?}");
            match a {
                Some(_) => free += 1,
                None => blocked += 1,
            }
        }
        assert!(free > 50 && blocked > 50, "{free} free, {blocked} blocked");
    }

    #[test]
    fn no_neighbour_is_left_between_the_fingers() {
        let table = Plane::level(0.75);
        let g = Gripper::default();
        // A thin slat 3 mm off the box's +x side along its whole length, a little lower than the box: closing
        // across the box would take it too.
        let object = bar([0.7, 0.0], [0.04, 0.12, 0.06], 0.0, 0.75);
        let slat = bar([0.7245, 0.0], [0.003, 0.14, 0.05], 0.0, 0.75);
        match plan_grasp(&object, &slat, &table, &g, None) {
            Err(e) => assert_eq!(e, NoGrasp::Blocked),
            Ok(gr) => {
                let pose = pose_of(&gr, &table);
                let bottom = pose.h - g.pad_height / 2.0;
                let inside = slat.iter().filter(|p| {
                    let (a, b, h) = local(p, &pose, &table);
                    a.abs() <= gr.width / 2.0
                        && b.abs() <= g.pad_length / 2.0
                        && h >= bottom
                        && h <= bottom + g.body_height
                });
                assert_eq!(inside.count(), 0, "{gr:?}");
            }
        }
    }
}
