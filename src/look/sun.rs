//! The sun's direction from an azimuth and an elevation.

use super::LookError;
use glam::Vec3;

/// Where the sun stands. Azimuth in degrees clockwise from north, where north is −Z
/// (row 0 of a north-up map is its northern edge) and east is +X; elevation in
/// degrees above the horizon (0–90).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Sun {
    /// Degrees clockwise from north (−Z): 90 east (+X), 180 south (+Z), 270 west.
    pub azimuth_deg: f32,
    /// Degrees above the horizon, 0 to 90.
    pub elevation_deg: f32,
}

impl Default for Sun {
    /// Afternoon sun from the south-west, 35° up: long enough shadows to read the
    /// relief, high enough to light the valleys.
    fn default() -> Self {
        Self {
            azimuth_deg: 225.0,
            elevation_deg: 35.0,
        }
    }
}

impl Sun {
    /// A sun at `azimuth_deg`, `elevation_deg` (see [`Sun`]). Errors: a non-finite
    /// value or an elevation outside 0–90.
    pub fn new(azimuth_deg: f32, elevation_deg: f32) -> Result<Self, LookError> {
        let ok = azimuth_deg.is_finite() && (0.0..=90.0).contains(&elevation_deg);
        if !ok {
            return Err(LookError::Invalid(format!(
                "sun azimuth {azimuth_deg}°, elevation {elevation_deg}°: both finite, the \
                 elevation from 0 to 90"
            )));
        }
        Ok(Self {
            azimuth_deg: azimuth_deg.rem_euclid(360.0),
            elevation_deg,
        })
    }

    /// Parse `"AZ,EL"` (degrees, e.g. `"225,35"`), as `--sun` takes it.
    pub fn parse(s: &str) -> Result<Self, LookError> {
        let bad = || {
            LookError::Invalid(format!(
                "sun {s:?}: write AZIMUTH,ELEVATION in degrees, e.g. 225,35"
            ))
        };
        let (a, e) = s.split_once(',').ok_or_else(bad)?;
        let a: f32 = a.trim().parse().map_err(|_| bad())?;
        let e: f32 = e.trim().parse().map_err(|_| bad())?;
        Self::new(a, e)
    }

    /// Unit vector towards the sun (terrain-local axes, Y up).
    pub fn direction(&self) -> Vec3 {
        let (sa, ca) = self.azimuth_deg.to_radians().sin_cos();
        let (se, ce) = self.elevation_deg.to_radians().sin_cos();
        Vec3::new(sa * ce, se, -ca * ce)
    }

    /// The sun that stands in direction `d` (any length; straight up if zero or
    /// below the horizon's lower half).
    pub fn from_direction(d: Vec3) -> Self {
        let d = d.normalize_or(Vec3::Y);
        let el = d.y.clamp(0.0, 1.0).asin().to_degrees();
        let az = d.x.atan2(-d.z).to_degrees().rem_euclid(360.0);
        Self {
            azimuth_deg: az,
            elevation_deg: el,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_follow_the_compass() {
        let d = Sun::new(90.0, 0.0).unwrap().direction();
        assert!((d - Vec3::X).length() < 1e-6, "{d}");
        let d = Sun::new(0.0, 0.0).unwrap().direction();
        assert!((d + Vec3::Z).length() < 1e-6, "{d}");
        let d = Sun::new(180.0, 90.0).unwrap().direction();
        assert!((d - Vec3::Y).length() < 1e-6, "{d}");
        let s = Sun::parse(" 225 , 35 ").unwrap();
        let back = Sun::from_direction(s.direction());
        assert!(
            (back.azimuth_deg - 225.0).abs() < 1e-3 && (back.elevation_deg - 35.0).abs() < 1e-3
        );
        for bad in ["", "1", "a,b", "10,91", "10,-1", "nan,10"] {
            assert!(Sun::parse(bad).is_err(), "{bad}");
        }
    }
}
