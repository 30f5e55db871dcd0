//! An object's points inside its image box, from an organised cloud: the box also holds what stands
//! in front of the object, what shows behind it and what lies on it. The points above the table are
//! joined into surfaces (grid neighbours nearer each other than a few times the cloud's own spacing
//! at their range: a depth step parts them; a one-cell hole does not), and the box's object is the
//! surface that fills the box best (the IoU of its cells and the box's).

/// A cloud's points on a grid (row-major, `width` x `height`); None where no point is (invalid, the
/// table, or not sampled).
pub struct Grid<'a> {
    pub width: usize,
    pub height: usize,
    pub points: &'a [Option<[f64; 3]>],
    /// Cells where the camera measured nothing (a hole, not the table): a surface joins across one.
    /// Empty: none.
    pub holes: &'a [bool],
}

/// No label: no point there.
pub const NONE: u32 = u32::MAX;

/// Neighbours join where they lie within this many times the cloud's median neighbour spacing at
/// their range (per metre of range), and always within `MIN_JOIN_M`.
const SPACING_FACTOR: f64 = 3.0;
const MIN_JOIN_M: f64 = 0.01;

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The surfaces: a label per grid cell (`NONE` where no point is), labels 0.. in order of first
/// cell. `eye`: the camera's position in the cloud's frame (the cloud's origin when None).
pub fn surfaces(g: &Grid, eye: Option<[f64; 3]>) -> Vec<u32> {
    let (w, h) = (g.width, g.height);
    assert_eq!(g.points.len(), w * h, "grid of {w} x {h}");
    let eye = eye.unwrap_or([0.0; 3]);
    let range = |p: &[f64; 3]| dist(p, &eye).max(1e-3);
    // The cloud's spacing per metre of range: the median over neighbouring points (a sensor's
    // resolution and the grid's step, whatever they are).
    let mut ratios = vec![];
    for y in 0..h {
        for x in 0..w {
            let Some(p) = &g.points[y * w + x] else {
                continue;
            };
            for (nx, ny) in [(x + 1, y), (x, y + 1)] {
                if nx < w && ny < h {
                    if let Some(q) = &g.points[ny * w + nx] {
                        ratios.push(dist(p, q) / range(p));
                    }
                }
            }
        }
    }
    let mut labels = vec![NONE; w * h];
    if ratios.is_empty() {
        // Lone points: each its own surface.
        let mut next = 0;
        for (l, p) in labels.iter_mut().zip(g.points) {
            if p.is_some() {
                *l = next;
                next += 1;
            }
        }
        return labels;
    }
    let mid = ratios.len() / 2;
    let spacing = *ratios.select_nth_unstable_by(mid, f64::total_cmp).1;
    let joins = |p: &[f64; 3], q: &[f64; 3], cells: f64| {
        dist(p, q) <= cells * (SPACING_FACTOR * spacing * range(p).max(range(q))).max(MIN_JOIN_M)
    };
    let mut next = 0;
    let mut stack = vec![];
    for start in 0..w * h {
        if labels[start] != NONE || g.points[start].is_none() {
            continue;
        }
        labels[start] = next;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            let p = g.points[i].expect("labelled cells have points");
            // The four neighbours; across a one-cell hole (a depth camera's speckle of missing
            // points, not the table between two objects) the cell beyond it, at twice the reach.
            for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                for step in 1..=2i64 {
                    let (nx, ny) = (x as i64 + dx * step, y as i64 + dy * step);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        break;
                    }
                    let j = ny as usize * w + nx as usize;
                    let Some(q) = &g.points[j] else {
                        if g.holes.get(j).copied().unwrap_or(false) {
                            continue;
                        }
                        break;
                    };
                    if labels[j] == NONE && joins(&p, q, step as f64) {
                        labels[j] = next;
                        stack.push(j);
                    }
                    break;
                }
            }
        }
        next += 1;
    }
    labels
}

/// Each surface's cells (indexed by label; labels as `surfaces` numbers them, below the cell
/// count): once per view, for every box's choice.
pub fn sizes(labels: &[u32]) -> Vec<usize> {
    let mut n = vec![0usize; labels.len()];
    for &l in labels {
        if let Some(c) = n.get_mut(l as usize) {
            *c += 1;
        }
    }
    n
}

/// The surface that is the box's object: of the surfaces with cells in the box (`cells`: x0, y0,
/// x1, y1 in grid cells, end exclusive), the one whose cells best match the box's (most cells
/// inside for the fewest outside and the fewest of the box's left to others: the IoU of the two
/// cell sets; `sizes`: each surface's cells, from `sizes`). None where no surface has a cell in the
/// box.
pub fn object_in_box(
    labels: &[u32],
    sizes: &[usize],
    width: usize,
    cells: [usize; 4],
) -> Option<u32> {
    let height = labels.len() / width.max(1);
    let [x0, y0, x1, y1] = [
        cells[0].min(width),
        cells[1].min(height),
        cells[2].min(width),
        cells[3].min(height),
    ];
    let mut inside: std::collections::BTreeMap<u32, usize> = Default::default();
    let mut box_cells = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            let l = labels[y * width + x];
            if l != NONE {
                *inside.entry(l).or_default() += 1;
                box_cells += 1;
            }
        }
    }
    if inside.is_empty() {
        return None;
    }
    // Ties to the lower label: deterministic.
    inside
        .iter()
        .map(|(&l, &n)| (l, n as f64 / (sizes[l as usize] + box_cells - n) as f64))
        .fold(None, |best: Option<(u32, f64)>, c| match best {
            Some(b) if b.1 >= c.1 => Some(b),
            _ => Some(c),
        })
        .map(|(l, _)| l)
}

/// Where an object lies on another and touches it, one surface holds both: the support's top shows
/// around the object, inside its box. The height (above the table, by `height`) up to which the
/// points are that top: the lowest `LAYER_M`, where it holds at least `SUPPORT_SHARE` of the points
/// and at least `SUPPORT_SHARE` more stand over it by `LAYER_M` again. None where the points have no
/// such layer (an object on the table, a thin one, a box whose top shows whole). An object whose
/// own lowest centimetre holds a fifth of what is seen of it would lose it (none does on the
/// simulator's tables: a guard that the layer reach out beyond what stands on it lost 1-2 objects
/// on seeds 2 and 3).
pub fn support_top(points: &[[f64; 3]], height: impl Fn(&[f64; 3]) -> f64) -> Option<f64> {
    let heights: Vec<f64> = points.iter().map(height).collect();
    let lowest = heights.iter().copied().fold(f64::INFINITY, f64::min);
    if !lowest.is_finite() {
        return None;
    }
    let top = lowest + LAYER_M;
    let layer = heights.iter().filter(|&&h| h <= top).count();
    let over = heights.iter().filter(|&&h| h > top + LAYER_M).count();
    let n = heights.len() as f64;
    (layer as f64 >= SUPPORT_SHARE * n && over as f64 >= SUPPORT_SHARE * n).then_some(top)
}

const LAYER_M: f64 = 0.01;
const SUPPORT_SHARE: f64 = 0.2;

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera at the origin looking down +z; `depth(x, y)` per cell, None for no point; cells 2 mm
    /// apart at 1 m.
    fn grid(
        w: usize,
        h: usize,
        depth: &dyn Fn(usize, usize) -> Option<f64>,
    ) -> Vec<Option<[f64; 3]>> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                depth(x, y).map(|z| {
                    [
                        (x as f64 - w as f64 / 2.0) * 0.002 * z,
                        (y as f64 - h as f64 / 2.0) * 0.002 * z,
                        z,
                    ]
                })
            })
            .collect()
    }

    fn labels_of(
        pts: &[Option<[f64; 3]>],
        width: usize,
        height: usize,
        holes: &[bool],
    ) -> Vec<u32> {
        surfaces(
            &Grid {
                width,
                height,
                points: pts,
                holes,
            },
            None,
        )
    }

    #[test]
    fn a_step_in_depth_parts_surfaces_and_a_slope_does_not() {
        // A slope of 2 mm per cell (as steep as a table top seen at 45 degrees) left, a wall 5 cm
        // nearer right.
        let pts = grid(40, 20, &|x, _| {
            Some(if x < 20 { 1.0 + 0.002 * x as f64 } else { 0.95 })
        });
        let labels = labels_of(&pts, 40, 20, &[]);
        assert!(labels[..20].iter().all(|&l| l == labels[0]));
        assert!(labels[20..40].iter().all(|&l| l == labels[20]));
        assert_ne!(labels[0], labels[20]);
        assert_eq!(labels.iter().filter(|&&l| l == labels[0]).count(), 20 * 20);
    }

    #[test]
    fn the_box_goes_to_the_object_not_to_what_stands_in_front_of_it() {
        // The object (1 m) fills cells 10..30 x 5..25; a long occluder in front (0.8 m) crosses its
        // lower part from the image's left edge; the wall behind (1.3 m) shows around it.
        let (w, h) = (60, 40);
        let pts = grid(w, h, &|x, y| {
            if (18..24).contains(&y) && x < 40 {
                Some(0.8)
            } else if (10..30).contains(&x) && (5..25).contains(&y) {
                Some(1.0)
            } else if y < 30 {
                Some(1.3)
            } else {
                None
            }
        });
        let labels = labels_of(&pts, w, h, &[]);
        let object = labels[10 * w + 15];
        let occluder = labels[20 * w + 15];
        let wall = labels[2 * w + 2];
        assert_eq!(
            [object, occluder, wall]
                .iter()
                .collect::<std::collections::BTreeSet<_>>()
                .len(),
            3
        );
        // The object's box (its whole outline, as an amodal detector draws it), and a looser one.
        let n = sizes(&labels);
        assert_eq!(object_in_box(&labels, &n, w, [10, 5, 30, 25]), Some(object));
        assert_eq!(object_in_box(&labels, &n, w, [8, 3, 32, 27]), Some(object));
        // The occluder's own box finds the occluder.
        assert_eq!(
            object_in_box(&labels, &n, w, [0, 18, 40, 24]),
            Some(occluder)
        );
        // A box over nothing, and a box off the grid.
        let empty = vec![NONE; w * h];
        assert_eq!(
            object_in_box(&empty, &sizes(&empty), w, [10, 5, 30, 25]),
            None
        );
        assert_eq!(object_in_box(&labels, &n, w, [70, 50, 90, 60]), None);
        // Numbered the other way round, the same surfaces are chosen.
        let top = labels
            .iter()
            .filter(|&&l| l != NONE)
            .max()
            .copied()
            .unwrap();
        let turned: Vec<u32> = labels
            .iter()
            .map(|&l| if l == NONE { NONE } else { top - l })
            .collect();
        for b in [[10, 5, 30, 25], [8, 3, 32, 27], [0, 18, 40, 24]] {
            assert_eq!(
                object_in_box(&turned, &sizes(&turned), w, b),
                object_in_box(&labels, &n, w, b).map(|l| top - l)
            );
        }
    }

    #[test]
    fn lone_points_are_each_their_own_surface() {
        let pts = grid(5, 5, &|x, y| (x == y && x % 2 == 0).then_some(1.0));
        let labels = labels_of(&pts, 5, 5, &[]);
        assert_eq!(labels.iter().filter(|&&l| l != NONE).count(), 3);
        assert_eq!((labels[0], labels[12], labels[24]), (0, 1, 2));
    }

    #[test]
    fn a_support_top_shows_as_the_lowest_layer_under_what_stands_on_it() {
        let z = |p: &[f64; 3]| p[2];
        // 40 points of a support's top at 4-4.5 cm over 20 cm, 60 of an object over it up to 10 cm
        // and 6 cm across.
        let mut pts: Vec<[f64; 3]> = (0..40)
            .map(|i| [0.005 * i as f64, 0.0, 0.04 + 0.005 * i as f64 / 40.0])
            .collect();
        // (Its points' places along x do not follow their heights: every height spans it.)
        pts.extend((0..60).map(|i| {
            [
                0.07 + 0.001 * ((i * 7) % 60) as f64,
                0.01,
                0.045 + 0.055 * i as f64 / 60.0,
            ]
        }));
        let top = support_top(&pts, z).unwrap();
        assert!((top - 0.05).abs() < 1e-12, "{top}");
        // A box on the table: its front face from 1 cm up evenly, its top at 8 cm.
        let mut b: Vec<[f64; 3]> = (0..30)
            .map(|i| [0.0, 0.0, 0.01 + 0.07 * i as f64 / 30.0])
            .collect();
        b.extend((0..50).map(|i| [0.002 * i as f64, 0.05, 0.08]));
        assert_eq!(support_top(&b, z), None);
        // A thin object: everything in one layer.
        let thin: Vec<[f64; 3]> = [0.012, 0.015, 0.018, 0.02]
            .iter()
            .map(|&h| [h * 5.0, 0.0, h])
            .collect();
        assert_eq!(support_top(&thin, z), None);
        assert_eq!(support_top(&[], z), None);
    }

    #[test]
    fn the_join_follows_the_clouds_own_spacing() {
        // Cells 8 mm apart at 1 m (a coarse cloud): neighbours join within 3 x 8 mm. A 2 cm step
        // in depth joins, a 4 cm one parts.
        let coarse = |w: usize, h: usize, step: f64| -> Vec<Option<[f64; 3]>> {
            (0..w * h)
                .map(|i| {
                    let (x, y) = (i % w, i / w);
                    let z = if x < w / 2 { 1.0 } else { 1.0 - step };
                    Some([
                        (x as f64 - w as f64 / 2.0) * 0.008 * z,
                        (y as f64 - h as f64 / 2.0) * 0.008 * z,
                        z,
                    ])
                })
                .collect()
        };
        for (step, parted) in [(0.02, false), (0.04, true)] {
            let pts = coarse(40, 20, step);
            let labels = labels_of(&pts, 40, 20, &[]);
            assert_eq!(labels[0] != labels[39], parted, "a step of {step} m");
        }
    }

    #[test]
    fn the_box_goes_to_the_surface_that_fills_it_not_to_the_one_with_most_cells_in_it() {
        // A wall at 1.3 m fills the grid; a thin bar at 1 m lies along the box's diagonal, holding
        // less of the box than the wall shows around it.
        let (w, h) = (60, 40);
        let pts = grid(w, h, &|x, y| {
            let on_bar = (10..30).contains(&x) && (y as i64 - (x as i64 - 5)).abs() <= 3;
            Some(if on_bar { 1.0 } else { 1.3 })
        });
        let labels = labels_of(&pts, w, h, &[]);
        let bar = labels[12 * w + 15];
        let wall = labels[0];
        assert_ne!(bar, wall);
        let cells = [10, 5, 30, 25];
        let in_box = |l: u32| {
            (5..25)
                .flat_map(|y| (10..30).map(move |x| (x, y)))
                .filter(|&(x, y)| labels[y * w + x] == l)
                .count()
        };
        assert!(
            in_box(wall) > in_box(bar),
            "wall {} bar {}",
            in_box(wall),
            in_box(bar)
        );
        assert_eq!(object_in_box(&labels, &sizes(&labels), w, cells), Some(bar));
    }

    #[test]
    fn a_one_cell_hole_does_not_part_a_surface_and_a_wider_gap_does() {
        // A fronto-parallel plate at 1 m with a column of missing cells across it and speckle, and
        // a second plate beside it past a gap of 3 missing columns.
        let pts = grid(40, 20, &|x, y| {
            let hole = x == 10 || (y % 2 == 0 && x % 3 == 1);
            let gap = (20..23).contains(&x);
            (!hole && !gap).then_some(1.0)
        });
        let holes: Vec<bool> = pts.iter().map(Option::is_none).collect();
        let labels = labels_of(&pts, 40, 20, &holes);
        let left = labels[40 + 2];
        let right = labels[40 + 30];
        assert_ne!(left, right);
        for (i, l) in labels.iter().enumerate() {
            if pts[i].is_some() {
                assert_eq!(*l, if i % 40 < 20 { left } else { right }, "cell {i}");
            }
        }
        // Where the missing column is the table (not a hole), it parts the plate.
        let labels = labels_of(&pts, 40, 20, &[]);
        assert_ne!(labels[40 + 2], labels[40 + 12]);
    }
}
