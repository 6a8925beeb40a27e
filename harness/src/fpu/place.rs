//! `fps fpu --db`: before one command goes to "FPU N", the serial number that answers
//! there is compared with where the status database last saw it, so that gateways given
//! in another order than before do not send the command to someone else's FPU.

use std::net::SocketAddr;
use std::path::Path;

use controller::db::StatusDb;
use controller::driver::GridDriver;
use focal_plane::canmap::CanAddress;

fn gateway(fpu: usize) -> usize {
    CanAddress::of(fpu).map_or(0, |a| usize::from(a.gateway))
}

/// Refuses if FPU `fpu` answers with a serial number the database knows at another
/// driver id; silent FPUs and serials the database does not know pass (the command
/// itself reports a missing reply).
pub async fn check(
    d: &mut GridDriver,
    fpu: usize,
    db: &Path,
    gateways: &[SocketAddr],
) -> Result<(), String> {
    let db = StatusDb::open(db).map_err(|e| e.to_string())?;
    let Ok(serials) = d.serial_numbers(&[fpu]).await else {
        return Ok(());
    };
    let Some(serial) = serials.first().filter(|s| !s.is_empty()) else {
        return Ok(());
    };
    let Some(was) = db
        .get(serial)
        .map_err(|e| e.to_string())?
        .and_then(|r| r.driver)
    else {
        return Ok(());
    };
    if was == fpu {
        return Ok(());
    }
    let (now_g, was_g) = (gateway(fpu), gateway(was));
    let given = |g: usize| gateways.get(g).map_or("?".to_string(), |a| a.to_string());
    Err(format!(
        "FPU {fpu} answers with serial number {serial}, which the status database last saw as FPU {was} (gateway {was_g}): nothing was sent. The gateway given in position {now_g} ({}) holds the FPUs of gateway {was_g}: are the gateways given in another order than before (--gateways {})?",
        given(now_g),
        gateways
            .iter()
            .map(|a| a.to_string())
            .collect::<Vec<_>>()
            .join(",")
    ))
}
