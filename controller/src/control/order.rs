//! Gateways given in another order than before: every FPU answers, but as another
//! driver id, so a command for "FPU 0" would move someone else's. The status database
//! records where each serial number last answered; start compares.

use focal_plane::canmap::CanAddress;

/// FPUs answering at other driver ids than the database last saw them at.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GatewayOrder {
    /// (driver id now, driver id recorded, serial number), by driver id now.
    pub moved: Vec<(usize, usize, String)>,
}

fn gateway(fpu: usize) -> usize {
    CanAddress::of(fpu).map_or(usize::MAX, |a| usize::from(a.gateway))
}

impl GatewayOrder {
    /// For each gateway position now whose FPUs all were on one other gateway before:
    /// (position now, position before).
    pub fn swapped(&self) -> Vec<(usize, usize)> {
        let mut by: std::collections::BTreeMap<usize, std::collections::BTreeSet<usize>> =
            Default::default();
        for &(now, was, _) in &self.moved {
            by.entry(gateway(now)).or_default().insert(gateway(was));
        }
        by.into_iter()
            .filter(|(now, was)| was.len() == 1 && !was.contains(now))
            .map(|(now, was)| (now, *was.iter().next().expect("one")))
            .collect()
    }

    /// The gateway list in the order the database knows, where the swap is clear: each
    /// address moved to the position its FPUs had before.
    pub fn reordered<T: Clone>(&self, given: &[T]) -> Option<Vec<T>> {
        let swapped = self.swapped();
        if swapped.is_empty() {
            return None;
        }
        let mut out = given.to_vec();
        for &(now, was) in &swapped {
            *out.get_mut(was)? = given.get(now)?.clone();
        }
        Some(out)
    }
}

impl std::fmt::Display for GatewayOrder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} FPUs answer at other places than the status database last saw them",
            self.moved.len()
        )?;
        for (now, was, serial) in self.moved.iter().take(3) {
            write!(
                f,
                "; serial {serial} answers as driver FPU {now} (gateway {}) but was driver FPU {was} (gateway {})",
                gateway(*now),
                gateway(*was)
            )?;
        }
        if self.moved.len() > 3 {
            write!(f, "; …")?;
        }
        for (now, was) in self.swapped() {
            write!(
                f,
                "; the gateway given in position {now} holds the FPUs of gateway {was}"
            )?;
        }
        write!(
            f,
            ": are the gateways given in another order than before? Give them in the order of before (or, if the grid was re-cabled or the layout or --fpus changed, use another status database)"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::GatewayOrder;

    #[test]
    fn a_swap_of_two_gateways_is_named_and_undone() {
        let g = GatewayOrder {
            moved: vec![(0, 380, "S00380".into()), (380, 0, "S00000".into())],
        };
        assert_eq!(g.swapped(), vec![(0, 1), (1, 0)]);
        assert_eq!(g.reordered(&["a", "b", "c"]), Some(vec!["b", "a", "c"]));
        let s = g.to_string();
        assert!(
            s.contains("serial S00380 answers as driver FPU 0 (gateway 0)"),
            "{s}"
        );
        assert!(s.contains("position 0 holds the FPUs of gateway 1"), "{s}");
    }
}
