//! Selections of particles and facets by geometry or by id: the particle sets a scene names
//! for boundary conditions and monitors, and the regions that assign materials.

use glam::DVec3;
use serde::Deserialize;

/// A region of space, or an explicit list of particle ids.
///
/// In a scene: `Box(min: (0, 0, 0), max: (0.1, 0.1, 0.001))`, `Plane(point: (0, 0, 0),
/// normal: (1, 0, 0), tol: 1e-6)`, `Sphere(centre: (0, 0, 0), radius: 0.01)`,
/// `Cylinder(base: (0,0,0), axis: (0,0,1), radius: 0.05, length: 0.1)`, `Ids([0, 5, 7])`,
/// `All`, or `Set("name")` (a set defined in `sets:`; only in material regions).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Selector {
    /// Everything.
    All,
    /// Axis-aligned box, bounds included [m].
    Box {
        /// Lower corner [m].
        min: [f64; 3],
        /// Upper corner [m].
        max: [f64; 3],
    },
    /// Points within `tol` of a plane [m].
    Plane {
        /// A point of the plane [m].
        point: [f64; 3],
        /// Plane normal (need not be unit).
        normal: [f64; 3],
        /// Distance tolerance [m]; default 1e-9.
        #[serde(default = "default_tol")]
        tol: f64,
    },
    /// Ball [m].
    Sphere {
        /// Centre [m].
        centre: [f64; 3],
        /// Radius [m].
        radius: f64,
    },
    /// Finite cylinder from `base` along `axis` [m].
    Cylinder {
        /// Centre of the base disc [m].
        base: [f64; 3],
        /// Axis direction (need not be unit).
        axis: [f64; 3],
        /// Radius [m].
        radius: f64,
        /// Length along the axis [m].
        length: f64,
    },
    /// Explicit particle ids (0-based).
    Ids(Vec<u32>),
    /// A named particle set (material regions only: facets whose two particles are both in it).
    Set(String),
}

/// What is wrong with a [`Selector`], or with what it selects.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SetError {
    /// A `Box` whose lower corner exceeds its upper corner along some axis.
    #[error("Box min {min:?} exceeds max {max:?}")]
    BoxInverted {
        /// Lower corner [m].
        min: [f64; 3],
        /// Upper corner [m].
        max: [f64; 3],
    },
    /// A `Plane` with a zero normal.
    #[error("Plane normal must be non-zero")]
    PlaneNormalZero,
    /// A `Plane` with a negative tolerance.
    #[error("Plane tol must be >= 0 m, got {tol}")]
    PlaneTolNegative {
        /// The tolerance given [m].
        tol: f64,
    },
    /// A `Sphere` with a radius ≤ 0.
    #[error("Sphere radius must be > 0 m, got {radius}")]
    SphereRadius {
        /// The radius given [m].
        radius: f64,
    },
    /// A `Cylinder` with a zero axis.
    #[error("Cylinder axis must be non-zero")]
    CylinderAxisZero,
    /// A `Cylinder` with a radius or length ≤ 0.
    #[error("Cylinder radius and length must be > 0 m")]
    CylinderSize,
    /// An `Ids` entry beyond the last particle.
    #[error("particle id {id} is out of range: the mesh has {particles} particles")]
    IdOutOfRange {
        /// The id given.
        id: u32,
        /// Number of particles of the mesh.
        particles: usize,
    },
    /// `Set("name")` used where particles are selected (it only names a material region).
    #[error("Set(\"{name}\") can only be used as a material region")]
    SetOutsideRegion {
        /// The set named.
        name: String,
    },
}

fn default_tol() -> f64 {
    1e-9
}

impl Selector {
    /// Whether the point `x` lies in this region. `Ids` and `Set` answer false here.
    pub fn contains(&self, x: DVec3) -> bool {
        match self {
            Selector::All => true,
            Selector::Box { min, max } => {
                let (a, b) = (DVec3::from(*min), DVec3::from(*max));
                x.cmpge(a).all() && x.cmple(b).all()
            }
            Selector::Plane { point, normal, tol } => {
                let n = DVec3::from(*normal).normalize();
                (x - DVec3::from(*point)).dot(n).abs() <= *tol
            }
            Selector::Sphere { centre, radius } => (x - DVec3::from(*centre)).length() <= *radius,
            Selector::Cylinder {
                base,
                axis,
                radius,
                length,
            } => {
                let a = DVec3::from(*axis).normalize();
                let d = x - DVec3::from(*base);
                let s = d.dot(a);
                s >= 0.0 && s <= *length && (d - a * s).length() <= *radius
            }
            Selector::Ids(_) | Selector::Set(_) => false,
        }
    }

    /// Check the parameters.
    pub fn validate(&self) -> Result<(), SetError> {
        match self {
            Selector::Box { min, max } if (0..3).any(|k| min[k] > max[k]) => {
                return Err(SetError::BoxInverted {
                    min: *min,
                    max: *max,
                });
            }
            Selector::Plane { normal, tol, .. } => {
                if DVec3::from(*normal).length() == 0.0 {
                    return Err(SetError::PlaneNormalZero);
                }
                if *tol < 0.0 {
                    return Err(SetError::PlaneTolNegative { tol: *tol });
                }
            }
            Selector::Sphere { radius, .. } if *radius <= 0.0 => {
                return Err(SetError::SphereRadius { radius: *radius });
            }
            Selector::Cylinder {
                axis,
                radius,
                length,
                ..
            } => {
                if DVec3::from(*axis).length() == 0.0 {
                    return Err(SetError::CylinderAxisZero);
                }
                if *radius <= 0.0 || *length <= 0.0 {
                    return Err(SetError::CylinderSize);
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// The particles of `positions` this selector picks (sorted ids).
    pub fn select(&self, positions: &[DVec3]) -> Result<Vec<u32>, SetError> {
        match self {
            Selector::Ids(ids) => {
                let mut v = ids.clone();
                v.sort_unstable();
                v.dedup();
                if let Some(&bad) = v.iter().find(|&&p| p as usize >= positions.len()) {
                    return Err(SetError::IdOutOfRange {
                        id: bad,
                        particles: positions.len(),
                    });
                }
                Ok(v)
            }
            Selector::Set(name) => Err(SetError::SetOutsideRegion { name: name.clone() }),
            _ => Ok((0..positions.len() as u32)
                .filter(|&p| self.contains(positions[p as usize]))
                .collect()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selector_errors_are_typed_with_their_messages() {
        let e = Selector::Sphere {
            centre: [0.0; 3],
            radius: -1.0,
        }
        .validate()
        .unwrap_err();
        assert_eq!(e, SetError::SphereRadius { radius: -1.0 });
        assert_eq!(e.to_string(), "Sphere radius must be > 0 m, got -1");
        let e = Selector::Box {
            min: [0.0, 1.0, 0.0],
            max: [1.0, 0.0, 1.0],
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "Box min [0.0, 1.0, 0.0] exceeds max [1.0, 0.0, 1.0]"
        );
        let x = [DVec3::ZERO, DVec3::X];
        let e = Selector::Ids(vec![1, 2]).select(&x).unwrap_err();
        assert_eq!(
            e,
            SetError::IdOutOfRange {
                id: 2,
                particles: 2
            }
        );
        assert_eq!(
            e.to_string(),
            "particle id 2 is out of range: the mesh has 2 particles"
        );
        let e = Selector::Set("core".into()).select(&x).unwrap_err();
        assert_eq!(
            e.to_string(),
            "Set(\"core\") can only be used as a material region"
        );
        assert_eq!(Selector::Ids(vec![1, 0, 1]).select(&x), Ok(vec![0, 1]));
    }
}
