//! `fps fpu` without `--db`: a cheap check that the gateways are given in their order,
//! from how many FPUs each one holds.
//!
//! The driver numbers FPUs by gateway, bus and CAN id (`focal_plane::canmap`), filling
//! each gateway from its first bus: the generated MOONS-like grid has 380, 380 and 302
//! FPUs on gateways 0, 1 and 2. A gateway given in a place where the layout expects more
//! FPUs than it holds leaves the top of that place silent. So before the command is sent,
//! the FPUs that only the fuller places have (on the MOONS grid: the 303rd to the 380th
//! of gateways 0 and 1) are pinged; a place where none of them answers holds a smaller
//! gateway. Gateways of the same population cannot be told apart this way (gateways 0
//! and 1 swapped both hold 380): `--db DIR` checks the serial number that answers
//! against where the status database last saw it.

use std::net::SocketAddr;

use controller::driver::GridDriver;
use focal_plane::canmap::CanAddress;
use fpu_firmware::wire::FpuState;

/// FPUs (driver ids) of each gateway of a grid of `fpus`, in gateway order.
pub fn by_gateway(fpus: usize) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = vec![Vec::new(); CanAddress::gateways_for(fpus)];
    for f in 0..fpus {
        if let Some(a) = CanAddress::of(f) {
            out[usize::from(a.gateway)].push(f);
        }
    }
    out
}

/// Pings, on every gateway that should hold more FPUs than the smallest one, the FPUs
/// beyond the smallest population; refuses, naming the addresses, when none of them
/// answers at some place. Nothing else is sent; one silent FPU among them is not enough
/// to refuse (it may be switched off).
pub async fn check(d: &mut GridDriver, gateways: &[SocketAddr]) -> Result<(), String> {
    let expected = by_gateway(d.core.fpus.len());
    let Some(fewest) = expected.iter().map(Vec::len).min() else {
        return Ok(());
    };
    let probes: Vec<(usize, &[usize])> = expected
        .iter()
        .enumerate()
        .filter(|(_, fpus)| fpus.len() > fewest)
        .map(|(g, fpus)| (g, &fpus[fewest..]))
        .collect();
    if probes.is_empty() {
        return Ok(());
    }
    let all: Vec<usize> = probes.iter().flat_map(|(_, p)| p.iter().copied()).collect();
    // Silence is the finding here, not a failure: time-outs are read from the mirror.
    let _ = d.ping(&all).await;
    let answered = |f: &usize| d.core.fpus[*f].state != FpuState::Unknown;
    let Some(&(g, silent)) = probes.iter().find(|(_, p)| !p.iter().any(answered)) else {
        return Ok(());
    };
    let at = |g: usize| gateways.get(g).map_or("?".to_string(), |a| a.to_string());
    let smaller: Vec<String> = expected
        .iter()
        .enumerate()
        .filter(|(_, f)| f.len() == fewest)
        .map(|(h, _)| format!("gateway {h} ({})", at(h)))
        .collect();
    let given: Vec<String> = gateways.iter().map(|a| a.to_string()).collect();
    Err(format!(
        "gateway {g} ({}): the layout puts {} FPUs there, but none of FPUs {}..={} (its {}th to {}th) answers a ping: it holds at most {fewest}, as {} should. Are the gateways given in another order (--gateways {}), or does the grid have fewer FPUs than {n} (--fpus)? Nothing was sent. This check tells only gateways of different populations apart (two gateways of the same population swapped pass it, as gateways 0 and 1 of the MOONS grid, 380 each); --db DIR checks the FPU's serial number against the status database, also when those FPUs are merely switched off",
        at(g),
        expected[g].len(),
        silent[0],
        silent[silent.len() - 1],
        fewest + 1,
        expected[g].len(),
        smaller.join(" or "),
        given.join(","),
        n = d.core.fpus.len()
    ))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_moons_grid_holds_380_380_and_302() {
        let sizes: Vec<usize> = super::by_gateway(1062).iter().map(Vec::len).collect();
        assert_eq!(sizes, [380, 380, 302]);
        let sizes: Vec<usize> = super::by_gateway(390).iter().map(Vec::len).collect();
        assert_eq!(sizes, [380, 10]);
    }
}
