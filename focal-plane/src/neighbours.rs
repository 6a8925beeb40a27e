//! Which FPUs can touch each other, and the six nearest neighbours of each.

use crate::layout::Layout;

/// How far beyond the fibre an avoidance zone can reach (mm): half the closest fibre
/// approach plus the safety padding. Two FPUs can touch only if their centres are closer
/// than twice (reach + this).
pub fn zone_margin(layout: &Layout) -> f64 {
    layout.params.min_dist / 2.0 + layout.params.safety
}

/// Neighbour lists of a layout, by unit index.
#[derive(Debug, Clone)]
pub struct Neighbours {
    /// FPUs whose patrol envelopes overlap (up to 18 on a full hexagonal grid).
    pub reach: Vec<Vec<usize>>,
    /// The nearest neighbours (at most 6, within 1.25 × the smallest spacing).
    pub nearest: Vec<Vec<usize>>,
}

impl Neighbours {
    /// Every pair of FPUs that can touch, once, as `(a, b)` with `a < b`.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.reach
            .iter()
            .enumerate()
            .flat_map(|(a, l)| l.iter().filter(move |&&b| b > a).map(move |&b| (a, b)))
    }

    /// Computes both lists with a uniform spatial hash (O(n)).
    pub fn of(layout: &Layout) -> Neighbours {
        let reach_radius = 2.0 * (layout.params.max_reach() + zone_margin(layout));
        let centres: Vec<_> = layout.units.iter().map(|u| u.centre).collect();
        let n = centres.len();
        let cell = reach_radius;
        let key = |p: crate::Point| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64);
        let mut buckets: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
        for (i, &p) in centres.iter().enumerate() {
            buckets.entry(key(p)).or_default().push(i);
        }
        let mut reach = vec![Vec::new(); n];
        let mut spacing = f64::INFINITY;
        for (i, &p) in centres.iter().enumerate() {
            let (cx, cy) = key(p);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for &j in buckets.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                        let d = p.distance(centres[j]);
                        if j != i && d < reach_radius {
                            reach[i].push(j);
                            spacing = spacing.min(d);
                        }
                    }
                }
            }
            reach[i].sort_unstable();
        }
        let near_limit = 1.25 * spacing;
        let nearest = reach
            .iter()
            .enumerate()
            .map(|(i, list)| {
                let mut near: Vec<usize> = list
                    .iter()
                    .copied()
                    .filter(|&j| centres[i].distance(centres[j]) < near_limit)
                    .collect();
                near.sort_by(|&a, &b| {
                    centres[i]
                        .distance(centres[a])
                        .total_cmp(&centres[i].distance(centres[b]))
                });
                near.truncate(6);
                near.sort_unstable();
                near
            })
            .collect();
        Neighbours { reach, nearest }
    }
}
