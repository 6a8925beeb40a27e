//! Sky to focal plane: the gnomonic (tangent-plane) projection about the field centre,
//! rotated by the position angle and scaled by the plate scale.
//!
//! Conventions (what the tests pin down): standard coordinates ξ (east) and η (north) in
//! radians on the tangent plane; at position angle 0 north is +y and east is −x (the sky
//! as seen looking up, north up, east left); a position angle θ turns the plate's +y from
//! north towards east by θ. Not modelled: optical distortion, atmospheric refraction and
//! differential refraction, the plate's curvature, proper motion and aberration. A
//! catalogue whose plate frame differs (a mirror flip, say) should be given in x/y.

use focal_plane::geometry::Point;

/// Arcseconds per radian.
pub const ARCSEC_PER_RAD: f64 = 180.0 * 3600.0 / std::f64::consts::PI;

/// Where the telescope points and how the instrument is turned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldCentre {
    /// Right ascension of the centre (deg).
    pub ra_deg: f64,
    /// Declination of the centre (deg).
    pub dec_deg: f64,
    /// Position angle of the plate's +y axis, north through east (deg).
    pub pa_deg: f64,
}

impl FieldCentre {
    /// Parses `RA,DEC[,PA]` (degrees).
    pub fn parse(s: &str) -> Result<FieldCentre, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|p| p.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| format!("--field {s:?}: give RA,DEC,PA in degrees"))?;
        let (ra, dec, pa) = match v[..] {
            [ra, dec] => (ra, dec, 0.0),
            [ra, dec, pa] => (ra, dec, pa),
            _ => return Err(format!("--field {s:?}: give RA,DEC,PA in degrees")),
        };
        if !(-90.0..=90.0).contains(&dec) {
            return Err(format!("--field: declination {dec} is not within −90..90°"));
        }
        Ok(FieldCentre {
            ra_deg: ra,
            dec_deg: dec,
            pa_deg: pa,
        })
    }
}

/// Standard coordinates (ξ east, η north; radians) of a sky position, or `None` for one
/// 90° or more from the centre (it has no image on the tangent plane).
pub fn standard(centre: &FieldCentre, ra_deg: f64, dec_deg: f64) -> Option<(f64, f64)> {
    let (a0, d0) = (centre.ra_deg.to_radians(), centre.dec_deg.to_radians());
    let (a, d) = (ra_deg.to_radians(), dec_deg.to_radians());
    let cos_c = d0.sin() * d.sin() + d0.cos() * d.cos() * (a - a0).cos();
    if cos_c.is_nan() || cos_c <= 1e-9 {
        return None;
    }
    let xi = d.cos() * (a - a0).sin() / cos_c;
    let eta = (d0.cos() * d.sin() - d0.sin() * d.cos() * (a - a0).cos()) / cos_c;
    Some((xi, eta))
}

/// A sky offset (east, north; arcsec) as a focal-plane vector (mm) at position angle
/// `pa_deg` and `plate_scale` arcsec/mm.
pub fn plate_vector(east: f64, north: f64, pa_deg: f64, plate_scale: f64) -> Point {
    let (s, c) = pa_deg.to_radians().sin_cos();
    let y = north * c + east * s;
    let x = north * s - east * c;
    Point::new(x / plate_scale, y / plate_scale)
}

/// The focal-plane position (mm) of a sky position, or `None` off the tangent plane.
pub fn to_plate(
    centre: &FieldCentre,
    plate_scale: f64,
    ra_deg: f64,
    dec_deg: f64,
) -> Option<Point> {
    let (xi, eta) = standard(centre, ra_deg, dec_deg)?;
    Some(plate_vector(
        xi * ARCSEC_PER_RAD,
        eta * ARCSEC_PER_RAD,
        centre.pa_deg,
        plate_scale,
    ))
}

/// The XSWITCH nod as given on the command line: `ARCSEC[,PA_DEG]`, the offset's length
/// and its direction on the sky (north through east; default north).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Offset {
    /// Length (arcsec).
    pub arcsec: f64,
    /// Direction, north through east (deg).
    pub pa_deg: f64,
}

impl Offset {
    /// Parses `ARCSEC[,PA_DEG]`.
    pub fn parse(s: &str) -> Result<Offset, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|p| p.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| format!("--offset {s:?}: give ARCSEC[,PA_DEG]"))?;
        let (arcsec, pa_deg) = match v[..] {
            [a] => (a, 0.0),
            [a, p] => (a, p),
            _ => return Err(format!("--offset {s:?}: give ARCSEC[,PA_DEG]")),
        };
        if !(arcsec > 0.0 && arcsec <= 600.0) {
            return Err(format!(
                "--offset {arcsec}″: give a length above 0 and at most 600″"
            ));
        }
        Ok(Offset { arcsec, pa_deg })
    }

    /// The nod on the plate (mm), for a plate at `field_pa_deg`.
    pub fn on_plate(&self, field_pa_deg: f64, plate_scale: f64) -> Point {
        let (s, c) = self.pa_deg.to_radians().sin_cos();
        plate_vector(self.arcsec * s, self.arcsec * c, field_pa_deg, plate_scale)
    }
}
