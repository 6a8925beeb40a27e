//! Instrument model of the MOONS focal plane (filled by the instrument-model issue).
