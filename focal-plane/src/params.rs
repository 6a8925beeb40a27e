//! The `INS.POS.*` parameters every positioner of a layout shares, apart from the layout
//! so that the checks of their sizes (`sizes`) and the reading of the file (`layout`) both
//! build on them without importing each other.

use std::collections::BTreeMap;

/// `INS.POS.*` parameters common to every positioner.
#[derive(Debug, Clone, PartialEq)]
pub struct PositionerParams {
    /// Alpha arm length (mm).
    pub length1: f64,
    /// Beta arm length (mm).
    pub length2: f64,
    /// Alpha arm width (mm).
    pub width1: f64,
    /// Beta arm width (mm).
    pub width2: f64,
    /// Alpha travel limits (deg).
    pub alpha_limits: (f64, f64),
    /// Beta travel limits (deg).
    pub beta_limits: (f64, f64),
    /// Closest fibre approach (mm).
    pub min_dist: f64,
    /// Fibre positioning tolerance (µm).
    pub tolerance_um: f64,
    /// Focal-plane radius of curvature (mm).
    pub curvature_radius: f64,
    /// Safety padding on every avoidance zone (mm).
    pub safety: f64,
    /// Plate scale (arcsec/mm), where the file gives it.
    pub plate_scale: Option<f64>,
    /// Focal-plane diameter (mm), where given.
    pub fp_diameter: Option<f64>,
    /// Default arm angles (deg), where given.
    pub default_angles: Option<(f64, f64)>,
    /// Speed limits (RPM) and maximum relative change per arm, where given:
    /// `[(slow, fast, change); 2]`.
    pub speed_limits: Option<[(f64, f64, f64); 2]>,
    /// Maximum steps per waveform, where given.
    pub max_steps: Option<u32>,
    /// Every numeric `INS.POS.<NAME>` by name, including the avoidance-zone sizes
    /// (`B1`, `TB2`, `DW`, … which differ between file generations).
    pub all: BTreeMap<String, f64>,
}
