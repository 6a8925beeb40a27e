//! The 7-voltage collision-protection assignment (seed §2.2): every FPU and its six
//! nearest neighbours are on different voltages, so any contact between neighbours lets
//! current flow.
//!
//! On a hexagonal lattice with axial coordinates (q, r) the colour (q + 3r) mod 7 does
//! this. The real layout is slightly irregular (curved plate), so lattice coordinates are
//! not computed from positions but propagated along nearest-neighbour links, each link's
//! direction rounded to one of the six lattice directions; the result is then verified.

use std::collections::VecDeque;

use crate::layout::Layout;
use crate::neighbours::Neighbours;

/// Number of protection voltages.
pub const VOLTAGES: u8 = 7;

/// Why no valid assignment was found.
#[derive(Debug, Clone, PartialEq)]
pub enum VoltageError {
    /// Two FPUs that must differ got the same voltage.
    Clash {
        /// Layout ids.
        a: u32,
        /// Layout ids.
        b: u32,
    },
}

/// A voltage 0..7 per unit index, checked against `neighbours`.
pub fn assign(layout: &Layout, neighbours: &Neighbours) -> Result<Vec<u8>, VoltageError> {
    let n = layout.units.len();
    let mut axial: Vec<Option<(i64, i64)>> = vec![None; n];
    // Axial steps for link directions 0°, 60°, …, 300° (x axis along the first lattice
    // vector).
    const STEPS: [(i64, i64); 6] = [(1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1)];
    let orientation = lattice_orientation(layout, neighbours);
    for start in 0..n {
        if axial[start].is_some() {
            continue;
        }
        axial[start] = Some((0, 0));
        let mut queue = VecDeque::from([start]);
        while let Some(i) = queue.pop_front() {
            let (q, r) = axial[i].expect("queued units have coordinates");
            for &j in &neighbours.nearest[i] {
                if axial[j].is_some() {
                    continue;
                }
                let d = layout.units[j].centre - layout.units[i].centre;
                let sector = ((d.angle_deg() - orientation) / 60.0)
                    .round()
                    .rem_euclid(6.0) as usize;
                let (dq, dr) = STEPS[sector];
                axial[j] = Some((q + dq, r + dr));
                queue.push_back(j);
            }
        }
    }
    let colours: Vec<u8> = axial
        .iter()
        .map(|c| {
            let (q, r) = c.expect("every unit reached");
            (q + 3 * r).rem_euclid(VOLTAGES as i64) as u8
        })
        .collect();
    verify(layout, neighbours, &colours)?;
    Ok(colours)
}

/// Checks that each FPU and its nearest neighbours all differ pairwise.
pub fn verify(
    layout: &Layout,
    neighbours: &Neighbours,
    colours: &[u8],
) -> Result<(), VoltageError> {
    for (i, near) in neighbours.nearest.iter().enumerate() {
        let group: Vec<usize> = std::iter::once(i).chain(near.iter().copied()).collect();
        for (k, &a) in group.iter().enumerate() {
            for &b in &group[k + 1..] {
                if colours[a] == colours[b] {
                    return Err(VoltageError::Clash {
                        a: layout.units[a].id,
                        b: layout.units[b].id,
                    });
                }
            }
        }
    }
    Ok(())
}

/// The direction (deg, 0..60) of the lattice, from the links of the first unit with a
/// full set of neighbours.
fn lattice_orientation(layout: &Layout, neighbours: &Neighbours) -> f64 {
    let i = (0..layout.units.len())
        .find(|&i| neighbours.nearest[i].len() == 6)
        .unwrap_or(0);
    neighbours.nearest[i]
        .first()
        .map(|&j| {
            (layout.units[j].centre - layout.units[i].centre)
                .angle_deg()
                .rem_euclid(60.0)
        })
        .unwrap_or(0.0)
}
