//! Gateway addresses as users give them: `HOST:PORT`, where HOST is an IP address or a
//! host name (`localhost:4700`, `gw1.example:4700`).
//!
//! A name is resolved once, when the option is read. `localhost` usually resolves to both
//! `::1` and `127.0.0.1`; `fps sim` listens on 127.0.0.1 by default and the instrument's
//! gateways are IPv4, so an IPv4 address is preferred when the name has one.

use std::net::{SocketAddr, ToSocketAddrs};

/// One gateway address (a clap value parser); the error names what was given.
pub fn parse_gateway(s: &str) -> Result<SocketAddr, String> {
    let s = s.trim();
    if let Ok(a) = s.parse::<SocketAddr>() {
        return Ok(a);
    }
    let Some((host, port)) = s.rsplit_once(':') else {
        return Err(format!("`{s}`: give HOST:PORT, e.g. localhost:4700"));
    };
    if host.is_empty() {
        return Err(format!("`{s}`: the host name is missing"));
    }
    let port: u16 = port
        .parse()
        .map_err(|_| format!("`{s}`: port `{port}` is not a number 0..65535"))?;
    let all: Vec<SocketAddr> = (host, port)
        .to_socket_addrs()
        .map_err(|e| format!("`{s}`: cannot resolve host `{host}`: {e}"))?
        .collect();
    all.iter()
        .find(|a| a.is_ipv4())
        .or(all.first())
        .copied()
        .ok_or_else(|| format!("`{s}`: host `{host}` has no address"))
}

/// The live view's address (`--web`): `HOST:PORT` as for a gateway, or a bare port,
/// which listens on loopback only (`8080` is `127.0.0.1:8080`): the view is for the
/// people at this machine unless an address says otherwise.
pub fn parse_web(s: &str) -> Result<SocketAddr, String> {
    let t = s.trim();
    if !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()) {
        let port: u16 = t
            .parse()
            .map_err(|_| format!("`{t}`: port `{t}` is not a number 0..65535"))?;
        return Ok(SocketAddr::from(([127, 0, 0, 1], port)));
    }
    parse_gateway(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bare_port_is_loopback_and_bad_web_addresses_are_named() {
        assert_eq!(parse_web("8080").unwrap().to_string(), "127.0.0.1:8080");
        assert_eq!(parse_web("0.0.0.0:80").unwrap().to_string(), "0.0.0.0:80");
        assert!(parse_web("70000").unwrap_err().contains("`70000`"));
        assert!(parse_web("nowhere").unwrap_err().contains("HOST:PORT"));
    }

    #[test]
    fn addresses_and_names_resolve_and_bad_ones_are_named() {
        for (given, want) in [
            ("127.0.0.1:4700", "127.0.0.1:4700"),
            ("[::1]:4701", "[::1]:4701"),
            ("localhost:4702", "127.0.0.1:4702"),
            (" localhost:0 ", "127.0.0.1:0"),
        ] {
            assert_eq!(parse_gateway(given).unwrap().to_string(), want, "{given}");
        }
        for (given, word) in [
            ("localhost", "HOST:PORT"),
            (":4700", "host name is missing"),
            ("localhost:http", "port `http`"),
            ("localhost:70000", "port `70000`"),
            ("no-such-host.invalid:4700", "cannot resolve"),
        ] {
            let e = parse_gateway(given).unwrap_err();
            assert!(e.contains(word), "{given}: {e}");
        }
    }
}
