//! Free moves on two axes at once, for a collided FPU whose free commands on one arm
//! cannot part it: two FPUs whose beta arms are caught so that each one's way out runs
//! along the other's arm may part when both betas turn; an FPU whose beta arm lies over
//! a neighbour that cannot be freed (not collided itself) may part when its alpha turns
//! with its beta. The search is in the model; the controller sends the free commands of
//! the two axes in turn.

use crate::model::geometry::Geometry;
use crate::planners::recovery::{
    FREE_APPROACH, FREE_CLEARANCE, FREE_COMMAND_STEPS, FREE_LIMIT, in_travel, nearest, separation,
};

/// One arm of one FPU: `(fpu, arm)`, arm 0 alpha, 1 beta.
pub type Axis = (usize, usize);

/// Grid (steps) of the search.
const STEP: i32 = 50;

/// The turns (steps, of each axis) that leave the FPUs of `axes` at least
/// [`FREE_CLEARANCE`] from every neighbour, fewest steps first, with the way there (the
/// free commands in one of the [`Order`]s, one by one) never closing on a neighbour
/// nearer than [`FREE_APPROACH`] (a contact opened is not closed again). `None` if no
/// turns of at most [`FREE_LIMIT`] each do.
pub fn joint_free(g: &Geometry, at: &[[i32; 2]], axes: [Axis; 2]) -> Option<([i32; 2], Order)> {
    let sizes: Vec<i32> = (-FREE_LIMIT / STEP..=FREE_LIMIT / STEP)
        .map(|k| k * STEP)
        .collect();
    let mut turns: Vec<[i32; 2]> = sizes
        .iter()
        .flat_map(|&da| sizes.iter().map(move |&db| [da, db]))
        .filter(|&d| d != [0, 0])
        .collect();
    turns.sort_by_key(|d| (d[0].abs() + d[1].abs(), d[0].abs().max(d[1].abs())));
    let fpus = [axes[0].0, axes[1].0];
    turns.into_iter().find_map(|d| {
        let mut end = at.to_vec();
        for (k, &(f, arm)) in axes.iter().enumerate() {
            end[f][arm] += d[k];
        }
        let clear = fpus.iter().all(|&f| {
            in_travel(g, f, at[f], end[f]) && nearest(g, &end, f, end[f]) >= FREE_CLEARANCE
        });
        if !clear {
            return None;
        }
        [
            Order::Together,
            Order::FirstThenSecond,
            Order::SecondThenFirst,
        ]
        .into_iter()
        .find(|&order| never_closes(g, at, axes, d, order))
        .map(|order| (d, order))
    })
}

/// In which order a joint free sends its two axes' commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// In turn, each axis's share of the way kept in proportion (both arrive together).
    Together,
    /// All of the first axis's, then the second's.
    FirstThenSecond,
    /// All of the second axis's, then the first's.
    SecondThenFirst,
}

/// The axis of each free command of a joint free of `commands` per axis, in `order`.
pub fn schedule(commands: [u32; 2], order: Order) -> Vec<usize> {
    let each = |i: usize| std::iter::repeat_n(i, commands[i] as usize);
    match order {
        Order::FirstThenSecond => return each(0).chain(each(1)).collect(),
        Order::SecondThenFirst => return each(1).chain(each(0)).collect(),
        Order::Together => {}
    }
    let longest = commands[0].max(commands[1]);
    let mut sent = [0u32; 2];
    let mut order = Vec::new();
    for k in 1..=longest {
        for i in 0..2 {
            if sent[i] < commands[i] * k / longest {
                order.push(i);
                sent[i] += 1;
            }
        }
    }
    order
}

/// Whether the free commands of turns `d`, in `order`, never bring an FPU of
/// `axes` nearer a neighbour (or each other) while nearer than [`FREE_APPROACH`].
fn never_closes(g: &Geometry, at: &[[i32; 2]], axes: [Axis; 2], d: [i32; 2], order: Order) -> bool {
    let commands = d.map(|x| x.unsigned_abs() / FREE_COMMAND_STEPS as u32);
    let mut now = at.to_vec();
    for i in schedule(commands, order) {
        let (f, arm) = axes[i];
        let mut next = now[f];
        next[arm] += d[i].signum() * FREE_COMMAND_STEPS;
        for &j in &g.reach[f] {
            let after = separation(g, f, next, j, now[j]);
            if after < FREE_APPROACH && after < separation(g, f, now[f], j, now[j]) {
                return false;
            }
        }
        now[f] = next;
    }
    true
}
