//! The ring drawn for Foxglove's 3D panel: a `foxglove.SceneUpdate` per sample.
//!
//! The scene lies in the XY plane of frame `rispa`, origin at the ring centre,
//! in metres. It holds these entities (ids in brackets), each replaced by the
//! next update with the same id:
//! - `frame`: the rigid frame's inner circle (grey line loop);
//! - `relaxed_lumen`: the relaxed soft layer, radius R0 (thin blue line loop);
//! - `spa/<i>`: SPA i as a cylinder from the frame to its tip, a sphere at the
//!   tip at (R0 − qᵢ)(cos θᵢ, sin θᵢ) and a label with its occlusion;
//! - `lumen`: the lumen polygon through the tips (line loop).
//!
//! A ring of more than [`SCENE_SPAS_MAX`] SPAs is drawn by its frame, relaxed
//! lumen and lumen polygon only: thousands of labelled cylinders per sample
//! would make the file many times larger and Foxglove unusable.
//!
//! SPAs and lumen vertices are coloured by occlusion: green at 0, yellow at
//! 0.5, red at 1 (the occlusion ratio εᵢ = qᵢ / R0).

use std::f64::consts::{FRAC_PI_2, TAU};

use rispa_core::trajectory::Trajectory;
use rispa_core::units::{m_to_mm, mm_to_m};

use crate::error::{Error, Result};
use crate::foxglove::{
    Color, CylinderPrimitive, KeyValuePair, LinePrimitive, LineType, Point3, Pose, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector3,
};
use crate::messages::Checker;

/// The Foxglove frame every scene entity is drawn in.
pub const SCENE_FRAME_ID: &str = "rispa";

/// Radial gap between the relaxed soft layer and the rigid frame (mm): the paper's
/// frame inner diameter 52 mm around a 50 mm relaxed lumen.
pub const FRAME_GAP_MM: f64 = 1.0;

/// Diameter of the cylinder drawn for a bellows (mm): the paper's 10 mm bellows.
const BELLOWS_DIAMETER_MM: f64 = 10.0;
/// Diameter of the sphere drawn at each tip (mm).
const TIP_DIAMETER_MM: f64 = 4.0;
/// Thickness of the frame and lumen lines (mm).
const LINE_THICKNESS_MM: f64 = 0.6;
/// Thickness of the relaxed-lumen line (mm).
const THIN_LINE_THICKNESS_MM: f64 = 0.3;
/// Distance of the labels outside the frame (mm).
const LABEL_OFFSET_MM: f64 = 7.0;
/// Label height (screen pixels).
const LABEL_FONT_PX: f64 = 14.0;
/// Points on a drawn circle.
const CIRCLE_POINTS: usize = 48;
/// Most SPAs drawn one by one (cylinder, tip, label); larger rings show the lumen only.
pub const SCENE_SPAS_MAX: usize = 64;
/// Percent in one ratio, for labels.
const PERCENT_PER_RATIO: f64 = 100.0;

/// What the scene needs to know about a ring (SI units).
#[derive(Debug, Clone, PartialEq)]
pub struct RingGeometry {
    /// Relaxed lumen radius R0 (m).
    pub lumen_radius_m: f64,
    /// Inner radius of the rigid frame (m).
    pub frame_inner_radius_m: f64,
    /// Angle θᵢ of each SPA in the fixed frame (rad).
    pub spa_angles_rad: Vec<f64>,
}

impl RingGeometry {
    /// A ring with the given radii and SPA angles, checked.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] if there is no SPA, a radius is not finite and
    /// positive, or an angle is not finite.
    pub fn new(
        lumen_radius_m: f64,
        frame_inner_radius_m: f64,
        spa_angles_rad: Vec<f64>,
    ) -> Result<Self> {
        let ring = Self {
            lumen_radius_m,
            frame_inner_radius_m,
            spa_angles_rad,
        };
        ring.validate()?;
        Ok(ring)
    }

    /// The ring of a trajectory, with the frame [`FRAME_GAP_MM`] outside the relaxed lumen.
    ///
    /// # Errors
    /// As [`RingGeometry::new`].
    pub fn from_trajectory(trajectory: &Trajectory) -> Result<Self> {
        Self::new(
            trajectory.lumen_radius_m,
            mm_to_m(m_to_mm(trajectory.lumen_radius_m) + FRAME_GAP_MM),
            trajectory.spa_angles_rad.clone(),
        )
    }

    /// Number of SPAs.
    pub fn n_spas(&self) -> usize {
        self.spa_angles_rad.len()
    }

    /// Checks the invariants [`RingGeometry::new`] promises.
    ///
    /// # Errors
    /// As [`RingGeometry::new`].
    pub fn validate(&self) -> Result<()> {
        let positive = |what: &str, value_m: f64| {
            if value_m.is_finite() && value_m > 0.0 {
                Ok(())
            } else {
                Err(Error::InvalidInput {
                    what: format!("{what} = {value_m} m"),
                    why: "it must be finite and positive".into(),
                })
            }
        };
        positive("lumen radius", self.lumen_radius_m)?;
        positive("frame inner radius", self.frame_inner_radius_m)?;
        if self.spa_angles_rad.is_empty() {
            return Err(Error::InvalidInput {
                what: "a ring with no SPA".into(),
                why: "a ring has at least one SPA".into(),
            });
        }
        if let Some(angle) = self.spa_angles_rad.iter().find(|a| !a.is_finite()) {
            return Err(Error::InvalidInput {
                what: format!("SPA angle {angle} rad"),
                why: "angles must be finite".into(),
            });
        }
        Ok(())
    }
}

/// The colour of an occlusion ratio: green at 0, yellow at 0.5, red at 1 (clamped).
pub fn occlusion_color(occlusion: f64) -> Color {
    const GREEN: [f64; 3] = [0.15, 0.75, 0.25];
    const YELLOW: [f64; 3] = [1.0, 0.8, 0.0];
    const RED: [f64; 3] = [0.9, 0.1, 0.1];
    let t = if occlusion.is_finite() {
        occlusion.clamp(0.0, 1.0)
    } else {
        1.0
    };
    let (from, to, s) = if t < 0.5 {
        (GREEN, YELLOW, t * 2.0)
    } else {
        (YELLOW, RED, (t - 0.5) * 2.0)
    };
    let mix = |k: usize| from[k] + (to[k] - from[k]) * s;
    Color {
        r: mix(0),
        g: mix(1),
        b: mix(2),
        a: 1.0,
    }
}

/// Scene coordinates are rounded to this (m): a micrometre, far below what a
/// 3D view shows, and short numbers keep every sample's scene small.
const SCENE_RESOLUTION_M: f64 = 1e-6;

/// `value_m` rounded to [`SCENE_RESOLUTION_M`].
fn rounded(value_m: f64) -> f64 {
    (value_m / SCENE_RESOLUTION_M).round() * SCENE_RESOLUTION_M
}

fn point(radius_m: f64, angle_rad: f64) -> Point3 {
    let (sin, cos) = angle_rad.sin_cos();
    Point3 {
        x: rounded(radius_m * cos),
        y: rounded(radius_m * sin),
        z: 0.0,
    }
}

fn position(radius_m: f64, angle_rad: f64) -> Vector3 {
    vector(point(radius_m, angle_rad))
}

/// `p` as a vector from the origin (m).
fn vector(p: Point3) -> Vector3 {
    Vector3 {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

/// The size of a sphere of diameter `diameter_m` (m).
fn sphere_size(diameter_m: f64) -> Vector3 {
    Vector3 {
        x: diameter_m,
        y: diameter_m,
        z: diameter_m,
    }
}

fn circle(radius_m: f64, thickness_mm: f64, color: Color) -> LinePrimitive {
    LinePrimitive {
        kind: LineType::LineLoop,
        pose: Pose::default(),
        thickness: mm_to_m(thickness_mm),
        scale_invariant: false,
        points: (0..CIRCLE_POINTS)
            .map(|k| point(radius_m, TAU * k as f64 / CIRCLE_POINTS as f64))
            .collect(),
        color,
        colors: Vec::new(),
        indices: Vec::new(),
    }
}

fn entity(id: String, timestamp: Timestamp) -> SceneEntity {
    SceneEntity {
        timestamp,
        frame_id: SCENE_FRAME_ID.into(),
        id,
        ..SceneEntity::default()
    }
}

/// The scene of the ring with tip displacements `displacement_m` at `timestamp`.
///
/// # Errors
/// [`Error::DimensionMismatch`] unless there is one displacement per SPA,
/// [`Error::NotFinite`] for a NaN or infinite displacement, and the errors of
/// [`RingGeometry::validate`].
pub fn ring_scene(
    ring: &RingGeometry,
    displacement_m: &[f64],
    timestamp: Timestamp,
) -> Result<SceneUpdate> {
    ring.validate()?;
    check_displacements(ring, "displacement_m", displacement_m)?;
    let r0_m = ring.lumen_radius_m;
    let frame_m = ring.frame_inner_radius_m;
    let mut entities = Vec::with_capacity(ring.n_spas() + 3);
    entities.push(circle_entity(
        "frame",
        timestamp,
        circle(frame_m, LINE_THICKNESS_MM, FRAME_GREY),
        "inner_diameter_mm",
        frame_m,
    ));
    entities.push(circle_entity(
        "relaxed_lumen",
        timestamp,
        circle(r0_m, THIN_LINE_THICKNESS_MM, RELAXED_BLUE),
        "diameter_mm",
        r0_m,
    ));
    let mut lumen = LinePrimitive {
        kind: LineType::LineLoop,
        thickness: mm_to_m(LINE_THICKNESS_MM),
        color: LUMEN_BLUE,
        ..LinePrimitive::default()
    };
    let each_spa = ring.n_spas() <= SCENE_SPAS_MAX;
    for (i, (&angle_rad, &q_m)) in ring.spa_angles_rad.iter().zip(displacement_m).enumerate() {
        lumen.points.push(point(r0_m - q_m, angle_rad));
        lumen.colors.push(occlusion_color(q_m / r0_m));
        if each_spa {
            entities.push(spa_entity(ring, i, q_m, timestamp));
        }
    }
    let mut lumen_entity = entity("lumen".into(), timestamp);
    lumen_entity.lines.push(lumen);
    entities.push(lumen_entity);
    Ok(SceneUpdate {
        deletions: Vec::new(),
        entities,
    })
}

/// The colour of the rigid frame.
const FRAME_GREY: Color = Color {
    r: 0.55,
    g: 0.55,
    b: 0.6,
    a: 1.0,
};
/// The colour of the relaxed lumen.
const RELAXED_BLUE: Color = Color {
    r: 0.35,
    g: 0.6,
    b: 0.95,
    a: 0.6,
};
/// The colour of the lumen polygon (its vertices are coloured by occlusion).
const LUMEN_BLUE: Color = Color {
    r: 0.1,
    g: 0.3,
    b: 0.9,
    a: 1.0,
};

/// That `displacement_m` holds one finite displacement per SPA of `ring`.
///
/// # Errors
/// [`Error::DimensionMismatch`] or [`Error::NotFinite`], naming `what`.
fn check_displacements(ring: &RingGeometry, what: &str, displacement_m: &[f64]) -> Result<()> {
    let mut n_spas = Some(ring.n_spas());
    Checker {
        topic: "/rispa/scene",
        n_spas: &mut n_spas,
    }
    .finite(what, displacement_m)
}

/// Entity `id`: the `line` loop of a circle of radius `radius_m`, its
/// diameter in the metadata under `diameter_key` (mm).
fn circle_entity(
    id: &str,
    timestamp: Timestamp,
    line: LinePrimitive,
    diameter_key: &str,
    radius_m: f64,
) -> SceneEntity {
    let mut circle = entity(id.into(), timestamp);
    circle.lines.push(line);
    circle.metadata.push(KeyValuePair {
        key: diameter_key.into(),
        value: format!("{:.3}", m_to_mm(2.0 * radius_m)),
    });
    circle
}

/// Entity `spa/<i>`: SPA `i` with its tip displaced by `q_m` (m) as a
/// cylinder from the frame to the tip, a sphere at the tip and a label.
fn spa_entity(ring: &RingGeometry, i: usize, q_m: f64, timestamp: Timestamp) -> SceneEntity {
    let angle_rad = ring.spa_angles_rad[i];
    let frame_m = ring.frame_inner_radius_m;
    let occlusion = q_m / ring.lumen_radius_m;
    let color = occlusion_color(occlusion);
    let tip_m = ring.lumen_radius_m - q_m;
    let mut spa = entity(format!("spa/{i}"), timestamp);
    // The cylinder's axis (its z) turned onto the radial direction of the SPA.
    let radial = Quaternion::from_axis_angle([0.0, 0.0, 1.0], angle_rad)
        .compose(Quaternion::from_axis_angle([0.0, 1.0, 0.0], FRAC_PI_2));
    spa.cylinders.push(CylinderPrimitive {
        pose: Pose {
            position: position((frame_m + tip_m) / 2.0, angle_rad),
            orientation: radial,
        },
        size: Vector3 {
            x: mm_to_m(BELLOWS_DIAMETER_MM),
            y: mm_to_m(BELLOWS_DIAMETER_MM),
            z: (frame_m - tip_m).abs(),
        },
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Color { a: 0.7, ..color },
    });
    spa.spheres.push(SpherePrimitive {
        pose: Pose {
            position: position(tip_m, angle_rad),
            orientation: Quaternion::IDENTITY,
        },
        size: sphere_size(mm_to_m(TIP_DIAMETER_MM)),
        color,
    });
    spa.texts.push(TextPrimitive {
        pose: Pose {
            position: position(frame_m + mm_to_m(LABEL_OFFSET_MM), angle_rad),
            orientation: Quaternion::IDENTITY,
        },
        billboard: true,
        font_size: LABEL_FONT_PX,
        scale_invariant: true,
        color,
        text: format!("SPA {i}: {:.1} %", occlusion * PERCENT_PER_RATIO),
    });
    spa.metadata = vec![
        KeyValuePair {
            key: "occlusion".into(),
            value: format!("{occlusion:.4}"),
        },
        KeyValuePair {
            key: "displacement_mm".into(),
            value: format!("{:.3}", m_to_mm(q_m)),
        },
    ];
    spa
}

/// The ring of a rig run: the measured tips drawn as the SPAs (as [`ring_scene`]
/// draws them), the true ring where the rig knows it (`truth`, green), and the
/// reference as a ghost (`reference`, translucent red): a line loop through the
/// tips and a small sphere at each, per extra entity.
///
/// # Errors
/// As [`ring_scene`], for each of the three sets of displacements (m).
pub fn rig_scene(
    ring: &RingGeometry,
    measured_m: &[f64],
    truth_m: Option<&[f64]>,
    reference_m: Option<&[f64]>,
    timestamp: Timestamp,
) -> Result<SceneUpdate> {
    let mut scene = ring_scene(ring, measured_m, timestamp)?;
    let green = Color {
        r: 0.0,
        g: 0.55,
        b: 0.3,
        a: 0.9,
    };
    let ghost = Color {
        r: 0.9,
        g: 0.1,
        b: 0.1,
        a: 0.35,
    };
    let overlays = [
        ("truth", truth_m, green, "the rig's ground truth (mock rig)"),
        (
            "reference",
            reference_m,
            ghost,
            "the reference (desired tips), as a ghost",
        ),
    ];
    for (id, displacement_m, color, what) in overlays {
        let Some(displacement_m) = displacement_m else {
            continue;
        };
        check_displacements(ring, id, displacement_m)?;
        let mut overlay = entity(id.into(), timestamp);
        let tips: Vec<Point3> = ring
            .spa_angles_rad
            .iter()
            .zip(displacement_m)
            .map(|(&angle_rad, &q_m)| point(ring.lumen_radius_m - q_m, angle_rad))
            .collect();
        for tip in &tips {
            overlay.spheres.push(SpherePrimitive {
                pose: Pose {
                    position: vector(*tip),
                    orientation: Quaternion::IDENTITY,
                },
                size: sphere_size(mm_to_m(TIP_DIAMETER_MM / 2.0)),
                color,
            });
        }
        overlay.lines.push(LinePrimitive {
            kind: LineType::LineLoop,
            thickness: mm_to_m(LINE_THICKNESS_MM),
            color,
            points: tips,
            ..LinePrimitive::default()
        });
        overlay.metadata.push(KeyValuePair {
            key: "what".into(),
            value: what.into(),
        });
        scene.entities.push(overlay);
    }
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn five_spas() -> RingGeometry {
        let angles = (0..5).map(|i| TAU * i as f64 / 5.0).collect();
        RingGeometry::new(0.025, 0.026, angles).unwrap()
    }

    #[test]
    fn tips_sit_at_r0_minus_q_along_each_spa() {
        let ring = five_spas();
        let q_m = [0.0, 0.005, 0.01, 0.02, 0.025];
        let scene = ring_scene(&ring, &q_m, Timestamp::default()).unwrap();
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "frame",
                "relaxed_lumen",
                "spa/0",
                "spa/1",
                "spa/2",
                "spa/3",
                "spa/4",
                "lumen"
            ]
        );
        for (i, &q) in q_m.iter().enumerate() {
            let spa = &scene.entities[2 + i];
            let tip = spa.spheres[0].pose.position;
            let angle = ring.spa_angles_rad[i];
            // Rounded to the scene's resolution, not further.
            let half = SCENE_RESOLUTION_M / 2.0 + 1e-15;
            assert!((tip.x - (0.025 - q) * angle.cos()).abs() <= half);
            assert!((tip.y - (0.025 - q) * angle.sin()).abs() <= half);
            // The cylinder spans the frame to the tip along the radial direction.
            let cylinder = &spa.cylinders[0];
            assert!((cylinder.size.z - (0.026 - (0.025 - q))).abs() < 1e-12);
            let axis = cylinder.pose.orientation.rotate([0.0, 0.0, 1.0]);
            assert!((axis[0] - angle.cos()).abs() < 1e-12);
            assert!((axis[1] - angle.sin()).abs() < 1e-12);
            assert_eq!(spa.frame_id, "rispa");
        }
        let lumen = &scene.entities[7].lines[0];
        assert_eq!(lumen.kind, LineType::LineLoop);
        assert_eq!(lumen.points.len(), 5);
        assert_eq!(lumen.colors.len(), 5);
        let frame = &scene.entities[0].lines[0];
        let r = (frame.points[0].x.powi(2) + frame.points[0].y.powi(2)).sqrt();
        assert!((r - 0.026).abs() <= SCENE_RESOLUTION_M);
    }

    #[test]
    fn a_rig_scene_adds_the_truth_and_the_reference_ghost() {
        let ring = five_spas();
        let q_m = [0.01; 5];
        let truth = [0.011; 5];
        let reference = [0.02; 5];
        let scene = rig_scene(
            &ring,
            &q_m,
            Some(&truth),
            Some(&reference),
            Timestamp::default(),
        )
        .unwrap();
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(&ids[ids.len() - 2..], ["truth", "reference"]);
        let ghost = &scene.entities[ids.len() - 1];
        assert!(ghost.lines[0].color.a < 0.5);
        let tip = ghost.spheres[3].pose.position;
        let r = (tip.x.powi(2) + tip.y.powi(2)).sqrt();
        // The scene is drawn to a micrometre.
        assert!((r - (0.025 - 0.02)).abs() <= 0.75e-6, "{r}");
        let only_measured = rig_scene(&ring, &q_m, None, None, Timestamp::default()).unwrap();
        assert_eq!(
            only_measured,
            ring_scene(&ring, &q_m, Timestamp::default()).unwrap()
        );
        assert!(rig_scene(&ring, &q_m, Some(&[0.0; 4]), None, Timestamp::default()).is_err());
    }

    #[test]
    fn colours_go_from_green_to_red() {
        let relaxed = occlusion_color(0.0);
        let closed = occlusion_color(1.0);
        assert!(relaxed.g > relaxed.r);
        assert!(closed.r > closed.g);
        assert_eq!(occlusion_color(2.0), closed);
        assert_eq!(occlusion_color(-1.0), relaxed);
    }

    #[test]
    fn bad_input_is_an_error() {
        let ring = five_spas();
        assert!(matches!(
            ring_scene(&ring, &[0.0; 4], Timestamp::default()),
            Err(Error::DimensionMismatch {
                expected: 5,
                got: 4,
                ..
            })
        ));
        assert!(matches!(
            ring_scene(&ring, &[0.0, 0.0, f64::NAN, 0.0, 0.0], Timestamp::default()),
            Err(Error::NotFinite { index: 2, .. })
        ));
        assert!(RingGeometry::new(0.0, 0.026, vec![0.0]).is_err());
        assert!(RingGeometry::new(0.025, 0.026, vec![]).is_err());
    }
}
