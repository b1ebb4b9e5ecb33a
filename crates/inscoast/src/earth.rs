//! WGS-84 Earth model: ellipsoid constants, radii of curvature, Somigliana normal gravity
//! with height correction, Earth rate and transport rate in the NED frame.
//!
//! Sources: NIMA TR8350.2 (WGS-84, 3rd ed.) §3–4; Groves (2013) §2.4, §5.4.

use crate::math;
use nalgebra::Vector3;

/// Semi-major axis a (m).
pub const A_M: f64 = 6_378_137.0;
/// Flattening f.
pub const F: f64 = 1.0 / 298.257_223_563;
/// Semi-minor axis b (m).
pub const B_M: f64 = A_M * (1.0 - F);
/// First eccentricity squared e².
pub const E2: f64 = F * (2.0 - F);
/// Earth rotation rate Ω (rad/s).
pub const OMEGA_IE_RPS: f64 = 7.292_115e-5;
/// Geocentric gravitational constant GM (m³/s²).
pub const GM_M3PS2: f64 = 3.986_004_418e14;
/// Normal gravity at the equator γ_e (m/s²).
pub const GAMMA_E_MPS2: f64 = 9.780_325_335_9;
/// Normal gravity at the poles γ_p (m/s²).
pub const GAMMA_P_MPS2: f64 = 9.832_184_937_8;
/// Somigliana constant k = b γ_p / (a γ_e) − 1, as TR8350.2 publishes it (the quotient of
/// the rounded γ values differs in the 12th digit).
pub const SOMIGLIANA_K: f64 = 0.001_931_852_652_41;
/// m = ω² a² b / GM, used by the height correction.
pub const M_RATIO: f64 = OMEGA_IE_RPS * OMEGA_IE_RPS * A_M * A_M * B_M / GM_M3PS2;
/// Standard gravity (m/s²), the unit of the "g" in accelerometer parameters.
pub const G0_MPS2: f64 = 9.806_65;

/// Which terms of the Earth model the mechanization applies. All on is the model; switching
/// one off is how the tests show that each term matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Terms {
    /// Coriolis acceleration 2 ω_ie × v.
    pub coriolis: bool,
    /// Transport rate ω_en of the NED frame over the ellipsoid.
    pub transport_rate: bool,
    /// Free-air decrease of gravity with height.
    pub gravity_height_correction: bool,
}

impl Default for Terms {
    fn default() -> Self {
        Self {
            coriolis: true,
            transport_rate: true,
            gravity_height_correction: true,
        }
    }
}

/// Meridian radius of curvature R_N (m) at latitude with sin = `sin_lat`.
#[inline]
pub fn meridian_radius_m(sin_lat: f64) -> f64 {
    let w2 = 1.0 - E2 * sin_lat * sin_lat;
    A_M * (1.0 - E2) / (w2 * w2.sqrt())
}

/// Transverse (prime-vertical) radius of curvature R_E (m).
#[inline]
pub fn transverse_radius_m(sin_lat: f64) -> f64 {
    A_M / (1.0 - E2 * sin_lat * sin_lat).sqrt()
}

/// Somigliana normal gravity on the ellipsoid (m/s²).
#[inline]
pub fn gravity_ellipsoid_mps2(sin_lat: f64) -> f64 {
    let s2 = sin_lat * sin_lat;
    GAMMA_E_MPS2 * (1.0 + SOMIGLIANA_K * s2) / (1.0 - E2 * s2).sqrt()
}

/// Normal gravity vector in NED (m/s²) at height `height_m` (TR8350.2 eq. 4-3 for the down
/// component; Groves eq. 2.140's small north component at height). With the height
/// correction off, the ellipsoid value is used at any height.
#[inline]
pub fn gravity_ned_mps2(
    sin_lat: f64,
    cos_lat: f64,
    height_m: f64,
    height_correction: bool,
) -> Vector3<f64> {
    let g0 = gravity_ellipsoid_mps2(sin_lat);
    // Local::from_sin_cos inlines the same formula for speed; a test keeps them equal.
    if !height_correction {
        return Vector3::new(0.0, 0.0, g0);
    }
    let s2 = sin_lat * sin_lat;
    let h = height_m;
    let down =
        g0 * (1.0 - 2.0 / A_M * (1.0 + F + M_RATIO - 2.0 * F * s2) * h + 3.0 * h * h / (A_M * A_M));
    let north = -8.08e-9 * h * 2.0 * sin_lat * cos_lat;
    Vector3::new(north, 0.0, down)
}

/// Earth rate ω_ie resolved in NED (rad/s).
#[inline]
pub fn earth_rate_ned_rps(sin_lat: f64, cos_lat: f64) -> Vector3<f64> {
    Vector3::new(OMEGA_IE_RPS * cos_lat, 0.0, -OMEGA_IE_RPS * sin_lat)
}

/// A scalar or SIMD lane type the mechanization runs on: `f64` for one run, a SIMD vector
/// of f64 for several runs at once. Every operation used is IEEE-exact lane by lane, so a
/// SIMD lane produces the same bits as the scalar code.
pub trait LaneF64: nalgebra::SimdRealField<Element = f64> + Copy {}
impl<T: nalgebra::SimdRealField<Element = f64> + Copy> LaneF64 for T {}

/// Everything about the Earth at one point that a mechanization step needs, computed once
/// (one square root serves both radii and gravity; reciprocals are taken once).
#[derive(Debug, Clone, Copy)]
pub struct Local<T = f64> {
    /// sin φ.
    pub sin_lat: T,
    /// cos φ.
    pub cos_lat: T,
    /// 1 / cos φ.
    pub inv_cos: T,
    /// tan φ.
    pub tan_lat: T,
    /// Meridian radius of curvature R_N (m).
    pub r_n_m: T,
    /// Prime-vertical radius of curvature R_E (m).
    pub r_e_m: T,
    /// Height h (m).
    pub height_m: T,
    /// 1 / (R_N + h) and 1 / (R_E + h) (1/m).
    pub inv_rn_h: T,
    /// 1 / (R_E + h) (1/m).
    pub inv_re_h: T,
    /// Normal gravity in NED (m/s²).
    pub gravity_ned_mps2: Vector3<T>,
    /// Earth rate ω_ie in NED (rad/s).
    pub earth_rate_ned_rps: Vector3<T>,
}

impl Local<f64> {
    #[inline]
    /// The quantities at latitude `lat_rad` (rad) and height `height_m` (m), with `terms` applied.
    pub fn new(lat_rad: f64, height_m: f64, terms: &Terms) -> Self {
        let (sin_lat, cos_lat) = math::sin_cos(lat_rad);
        Self::from_sin_cos(sin_lat, cos_lat, height_m, terms)
    }
}

impl<T: LaneF64> Local<T> {
    /// As [`Local::new`] from the sine and cosine of the latitude.
    #[inline(always)]
    pub fn from_sin_cos(sin_lat: T, cos_lat: T, height_m: T, terms: &Terms) -> Self {
        let c = |x: f64| T::splat(x);
        let s2 = sin_lat * sin_lat;
        let w2 = c(1.0) - c(E2) * s2;
        // One square root and one division for both radii and gravity (independent
        // reciprocals after that), which keeps the step's dependency chain short.
        let inv_w = c(1.0) / w2.simd_sqrt();
        let r_e_m = c(A_M) * inv_w;
        let r_n_m = c(A_M * (1.0 - E2)) * inv_w * inv_w * inv_w;
        let g0 = c(GAMMA_E_MPS2) * (c(1.0) + c(SOMIGLIANA_K) * s2) * inv_w;
        let gravity_ned_mps2 = if terms.gravity_height_correction {
            let h = height_m;
            Vector3::new(
                c(-8.08e-9) * h * c(2.0) * sin_lat * cos_lat,
                c(0.0),
                g0 * (c(1.0) - c(2.0 / A_M) * (c(1.0 + F + M_RATIO) - c(2.0 * F) * s2) * h
                    + c(3.0) * h * h * c(1.0 / (A_M * A_M))),
            )
        } else {
            Vector3::new(c(0.0), c(0.0), g0)
        };
        let inv_cos = c(1.0) / cos_lat;
        Self {
            sin_lat,
            cos_lat,
            inv_cos,
            tan_lat: sin_lat * inv_cos,
            r_n_m,
            r_e_m,
            height_m,
            inv_rn_h: c(1.0) / (r_n_m + height_m),
            inv_re_h: c(1.0) / (r_e_m + height_m),
            gravity_ned_mps2,
            earth_rate_ned_rps: Vector3::new(
                c(OMEGA_IE_RPS) * cos_lat,
                c(0.0),
                -(c(OMEGA_IE_RPS) * sin_lat),
            ),
        }
    }

    /// Transport rate at this point for velocity `v`.
    #[inline(always)]
    pub fn transport_rate(&self, v: &Vector3<T>) -> Vector3<T> {
        Vector3::new(
            v.y * self.inv_re_h,
            -v.x * self.inv_rn_h,
            -v.y * self.inv_re_h * self.tan_lat,
        )
    }

    /// Rates of latitude, longitude (rad/s) and height (m/s) for velocity `v`.
    #[inline(always)]
    pub fn position_rates(&self, v: &Vector3<T>) -> (T, T, T) {
        (
            v.x * self.inv_rn_h,
            v.y * self.inv_re_h * self.inv_cos,
            -v.z,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_gravity_matches_published_values() {
        // TR8350.2 Table 3.4: γ_e and γ_p; Somigliana must reproduce both.
        assert!((gravity_ellipsoid_mps2(0.0) - 9.780_325_335_9).abs() < 1e-10);
        assert!((gravity_ellipsoid_mps2(1.0) - 9.832_184_937_8).abs() < 1e-9);
        // TR8350.2 publishes k = 0.001 931 852 652 41 and e² = 0.006 694 379 990 14; our
        // derived constants must agree, and so must the gravity they give (45°: 9.806 197 77).
        assert!((SOMIGLIANA_K - (B_M * GAMMA_P_MPS2 / (A_M * GAMMA_E_MPS2) - 1.0)).abs() < 1e-11);
        assert!((E2 - 0.006_694_379_990_14).abs() < 1e-14);
        let s45 = math::sin(std::f64::consts::FRAC_PI_4);
        assert!((gravity_ellipsoid_mps2(s45) - 9.806_197_77).abs() < 1e-8);
    }

    #[test]
    fn gravity_at_the_study_site() {
        let lat = (48.0 + 4.88 / 60.0_f64).to_radians();
        let (s, c) = math::sin_cos(lat);
        let g0 = gravity_ellipsoid_mps2(s);
        // Published-constant closed form at the site (48°04.88' N): 9.808 982 m/s².
        assert!((g0 - 9.808_982_02).abs() < 1e-8, "{g0}");
        // Free-air gradient: about −3.086e-6 s⁻² so 1000 m lowers g by ≈ 3.09 mm/s².
        let g1000 = gravity_ned_mps2(s, c, 1000.0, true).z;
        let dg = g0 - g1000;
        assert!((dg - 3.086e-3).abs() < 1.5e-5, "free-air drop {dg}");
        assert!((g1000 - 9.805_897).abs() < 1e-6, "{g1000}");
    }

    #[test]
    fn local_agrees_with_the_reference_formulas() {
        let t = Terms::default();
        for &(lat, h) in &[(0.3_f64, 0.0), (0.84, 1000.0), (-1.2, 12_000.0)] {
            let l = Local::new(lat, h, &t);
            let (s, c) = math::sin_cos(lat);
            assert!((l.gravity_ned_mps2 - gravity_ned_mps2(s, c, h, true)).norm() < 1e-14);
            assert!((l.r_n_m - meridian_radius_m(s)).abs() < 1e-8);
            assert!((l.r_e_m - transverse_radius_m(s)).abs() < 1e-8);
        }
    }

    #[test]
    fn radii_at_equator_and_pole() {
        assert!((transverse_radius_m(0.0) - A_M).abs() < 1e-6);
        assert!((meridian_radius_m(0.0) - A_M * (1.0 - E2)).abs() < 1e-6);
        // At the pole both radii equal a²/b.
        let polar = A_M * A_M / B_M;
        assert!((meridian_radius_m(1.0) - polar).abs() < 1e-5);
        assert!((transverse_radius_m(1.0) - polar).abs() < 1e-5);
    }
}
