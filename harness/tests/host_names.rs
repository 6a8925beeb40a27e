//! Issue 16, fix 3: `--gateways` takes host names (`localhost:4700`), resolved when the
//! option is read; a name that does not resolve is refused naming it.

mod common;

use common::{Sim, fps, refused, succeed};

#[test]
fn gateways_given_by_host_name_are_resolved() {
    let sim = Sim::start("7");
    let port = sim.address.rsplit_once(':').unwrap().1;
    let by_name = format!("localhost:{port}");
    let out = succeed(fps().args([
        "fpu",
        "--gateways",
        &by_name,
        "--fpus",
        "7",
        "--fpu",
        "3",
        "ping",
    ]));
    assert!(out.contains("PingFpu"), "{out}");
    refused(
        fps().args([
            "fpu",
            "--gateways",
            "no-such-gateway.invalid:4700",
            "--fpus",
            "7",
            "--fpu",
            "3",
            "ping",
        ]),
        30,
        &["no-such-gateway.invalid", "cannot resolve"],
    );
}
