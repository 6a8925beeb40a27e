//! What goes wrong with CAN interfaces, said so that the reader knows what to do: the
//! backend's start-up errors, and the interface named on errors while it runs.

/// Why the backend could not start.
#[derive(Debug)]
pub enum VcanError {
    /// The grid itself.
    Grid(crate::grid::GridError),
    /// An interface could not be opened.
    Open {
        /// Interface name.
        interface: String,
        /// The error.
        error: std::io::Error,
    },
    /// Fewer interfaces than buses.
    Interfaces {
        /// Needed.
        needed: usize,
        /// Given.
        given: usize,
    },
    /// One interface given for two buses (their FPUs' CAN ids would collide).
    Shared {
        /// Interface name.
        interface: String,
        /// The two global buses.
        buses: (usize, usize),
    },
}

impl std::fmt::Display for VcanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VcanError::Grid(e) => write!(f, "{e}"),
            VcanError::Open { interface, error } => {
                write!(f, "cannot open CAN interface {interface}: {error}")?;
                match error.raw_os_error() {
                    // ENODEV: missing, or not a CAN device.
                    Some(19) => write!(
                        f,
                        " (no CAN interface of that name: `ip link add dev {interface} type vcan` and `ip link set {interface} up` make one)"
                    ),
                    // EAFNOSUPPORT: no SocketCAN in this kernel at all.
                    Some(97) => write!(
                        f,
                        " (this kernel has no SocketCAN: load the can, can-raw and vcan modules, or run in the VM of .ci/vm)"
                    ),
                    // EMFILE: the grid holds one socket per FPU.
                    Some(24) => write!(
                        f,
                        " (the grid opens one socket per FPU and one per bus: raise the limit with `ulimit -n`)"
                    ),
                    _ => Ok(()),
                }
            }
            VcanError::Interfaces { needed, given } => write!(
                f,
                "{needed} buses need {needed} CAN interfaces (--interfaces, one per bus, gateway 0 bus 0 first), {given} given"
            ),
            VcanError::Shared { interface, buses } => write!(
                f,
                "CAN interface {interface} is given for buses {} and {}: each bus needs its own (their FPUs' CAN ids would collide)",
                buses.0, buses.1
            ),
        }
    }
}

impl std::error::Error for VcanError {}

/// `e` from a socket on `interface`, with the interface named (a bare "Network is down"
/// from one of a thousand sockets says nothing of which bus).
pub(super) fn on_interface(interface: &str, e: std::io::Error) -> std::io::Error {
    // ENETDOWN.
    let hint = if e.raw_os_error() == Some(100) {
        format!(" (bring it up: `ip link set {interface} up`)")
    } else {
        String::new()
    };
    std::io::Error::new(e.kind(), format!("CAN interface {interface}: {e}{hint}"))
}
