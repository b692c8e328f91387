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
    /// A coordinate or size that is NaN or infinite.
    #[error("{shape} {field} must be finite, got {value}")]
    NotFinite {
        /// The shape ("Box", "Plane", ...).
        shape: &'static str,
        /// The field ("min", "radius", ...).
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// `Set("name")` used where particles are selected (it only names a material region).
    #[error("Set(\"{name}\") can only be used as a material region")]
    SetOutsideRegion {
        /// The set named.
        name: String,
    },
}

/// The unit vector along `v` (finite, non-zero), also when |v|² overflows or underflows: the
/// vector is first scaled by its largest component.
fn unit(v: DVec3) -> DVec3 {
    let l = v.length();
    if l.is_finite() && l > 1e-150 {
        v.normalize()
    } else {
        let s = v / v.abs().max_element();
        s / s.length()
    }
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
                let n = unit(DVec3::from(*normal));
                (x - DVec3::from(*point)).dot(n).abs() <= *tol
            }
            Selector::Sphere { centre, radius } => (x - DVec3::from(*centre)).length() <= *radius,
            Selector::Cylinder {
                base,
                axis,
                radius,
                length,
            } => {
                let a = unit(DVec3::from(*axis));
                let d = x - DVec3::from(*base);
                let s = d.dot(a);
                s >= 0.0 && s <= *length && (d - a * s).length() <= *radius
            }
            Selector::Ids(_) | Selector::Set(_) => false,
        }
    }

    /// Check the parameters: every number finite, sizes positive, directions non-zero.
    pub fn validate(&self) -> Result<(), SetError> {
        self.check_finite()?;
        match self {
            Selector::Box { min, max } if (0..3).any(|k| min[k] > max[k]) => {
                return Err(SetError::BoxInverted {
                    min: *min,
                    max: *max,
                });
            }
            Selector::Plane { normal, tol, .. } => {
                if normal.iter().all(|&c| c == 0.0) {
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
                if axis.iter().all(|&c| c == 0.0) {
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

    /// Every coordinate and size is a finite number.
    fn check_finite(&self) -> Result<(), SetError> {
        let fields: Vec<(&'static str, &'static str, &[f64])> = match self {
            Selector::Box { min, max } => vec![("Box", "min", min), ("Box", "max", max)],
            Selector::Plane { point, normal, tol } => vec![
                ("Plane", "point", point),
                ("Plane", "normal", normal),
                ("Plane", "tol", std::slice::from_ref(tol)),
            ],
            Selector::Sphere { centre, radius } => vec![
                ("Sphere", "centre", centre),
                ("Sphere", "radius", std::slice::from_ref(radius)),
            ],
            Selector::Cylinder {
                base,
                axis,
                radius,
                length,
            } => vec![
                ("Cylinder", "base", base),
                ("Cylinder", "axis", axis),
                ("Cylinder", "radius", std::slice::from_ref(radius)),
                ("Cylinder", "length", std::slice::from_ref(length)),
            ],
            _ => Vec::new(),
        };
        for (shape, field, values) in fields {
            if let Some(&value) = values.iter().find(|v| !v.is_finite()) {
                return Err(SetError::NotFinite {
                    shape,
                    field,
                    value,
                });
            }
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
    fn huge_and_tiny_directions_select_the_same_plane_as_unit_ones() {
        let pts: Vec<DVec3> = (0..5)
            .flat_map(|i| (0..5).map(move |j| DVec3::new(i as f64 - 2.0, j as f64 - 2.0, 0.0)))
            .collect();
        let plane = |n: [f64; 3]| Selector::Plane {
            point: [0.0; 3],
            normal: n,
            tol: 1e-9,
        };
        // The plane x + y = 0: five of the 25 points.
        let unit = plane([1.0, 1.0, 0.0]).select(&pts).unwrap();
        assert_eq!(unit.len(), 5);
        for n in [[1e200, 1e200, 0.0], [1e-200, 1e-200, 0.0]] {
            plane(n).validate().unwrap();
            assert_eq!(plane(n).select(&pts).unwrap(), unit, "normal {n:?}");
        }
        let e = Selector::Sphere {
            centre: [0.0; 3],
            radius: f64::NAN,
        }
        .validate()
        .unwrap_err();
        assert_eq!(e.to_string(), "Sphere radius must be finite, got NaN");
        let e = plane([f64::INFINITY, 0.0, 0.0]).validate().unwrap_err();
        assert_eq!(e.to_string(), "Plane normal must be finite, got inf");
    }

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
