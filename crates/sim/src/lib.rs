//! Simulation support shared by constraint plugins: true systems built from nominal values and
//! perturbations, seeded random streams, and noise draws.
//!
//! Constraint-specific data collection (e.g. the paper's section 4.1 for the optical axis)
//! lives in each plugin's `Constraint::simulate`; what they all need is here.

#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

use armcal_geometry::{Iso3, Vector3, s2, so3};
use nalgebra::{Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The random generator of every simulation: ChaCha8, so that a seed gives the same numbers
/// on every platform.
pub type SimRng = ChaCha8Rng;

pub mod viewpoint;

/// A generator for one named purpose (`"measurements"`, `"validation"`), derived from the
/// scenario's seed so that adding a validation set does not change the measurements.
pub fn stream(seed: u64, purpose: &str) -> SimRng {
    // FNV-1a of the purpose, mixed into the seed.
    let h = purpose.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    });
    ChaCha8Rng::seed_from_u64(seed ^ h.rotate_left(17))
}

/// How the true value of an unknown transform differs from its nominal value. All angles in
/// radians, lengths in metres; absent parts leave the nominal value unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Perturbation {
    /// `R_pc(true) = R_pc(nominal)·Exp(ω)`: a right perturbation of `parent_from_child`
    /// (our convention, `docs/conventions.md`).
    pub rotation: Option<Vector3<f64>>,
    /// `R_cp(true) = R_cp(nominal)·Exp(ω)` with `R_cp = R_pcᵀ`: the paper's eq. (33) for
    /// `R_P^A` when the unknown is `T_A^P` (Table 3's ω).
    pub child_from_parent_rotation: Option<Vector3<f64>>,
    /// `z(true) = normalise(z(nominal) + Δz)` for the child's z axis in the parent frame,
    /// reached by the smallest rotation (the paper's `Δ^H z_E`, Table 3).
    pub z_axis: Option<Vector3<f64>>,
    /// Added to the translation of `parent_from_child`, in the parent frame (Table 4).
    pub translation: Option<Vector3<f64>>,
}

impl Perturbation {
    /// The true transform: the nominal one with the rotation parts applied in the order
    /// rotation, child_from_parent_rotation, z_axis, then the translation.
    pub fn apply(&self, nominal: &Iso3) -> Iso3 {
        let mut r = nominal.rotation;
        if let Some(w) = self.rotation {
            r *= UnitQuaternion::from_scaled_axis(w);
        }
        if let Some(w) = self.child_from_parent_rotation {
            r = (r.inverse() * UnitQuaternion::from_scaled_axis(w)).inverse();
        }
        if let Some(dz) = self.z_axis {
            let z = r * Vector3::z_axis();
            if let Ok(target) = s2::direction(&(z.into_inner() + dz)) {
                r = s2::minimal_rotation(&z, &target) * r;
            }
        }
        let t = nominal.translation.vector + self.translation.unwrap_or_else(Vector3::zeros);
        Iso3::from_parts(Translation3::from(t), r)
    }
}

/// A standard-normal 3-vector.
pub fn normal3<R: Rng + ?Sized>(rng: &mut R) -> Vector3<f64> {
    Vector3::from_fn(|_, _| StandardNormal.sample(rng))
}

/// A uniformly random unit vector.
pub fn unit_vector<R: Rng + ?Sized>(rng: &mut R) -> Vector3<f64> {
    loop {
        let v = normal3(rng);
        if v.norm() > 1e-9 {
            return v.normalize();
        }
    }
}

/// A uniformly random value in `[lo, hi]` (`lo` when the interval is empty).
pub fn uniform<R: Rng + ?Sized>(rng: &mut R, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// A pose measured with Gaussian noise as a PnP solve reports it: `R ← R·Exp(w)`,
/// `t ← t + n`, with `w ~ N(0, σ_rot²·I₃)` (rad, in the measured frame) and
/// `n ~ N(0, σ_pos²·I₃)` (m). Zero sigmas return the pose unchanged (and draw nothing).
pub fn noisy_pose<R: Rng + ?Sized>(rng: &mut R, t: &Iso3, sigma_rot: f64, sigma_pos: f64) -> Iso3 {
    if sigma_rot == 0.0 && sigma_pos == 0.0 {
        return *t;
    }
    let w = normal3(rng) * sigma_rot;
    let n = normal3(rng) * sigma_pos;
    Iso3::from_parts(
        Translation3::from(t.translation.vector + n),
        t.rotation * nalgebra::UnitQuaternion::from_scaled_axis(w),
    )
}

/// The angle between two rotations, re-exported for simulations that check poses.
pub fn rotation_angle(a: &Iso3, b: &Iso3) -> f64 {
    so3::angle_between(
        &a.rotation.to_rotation_matrix(),
        &b.rotation.to_rotation_matrix(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn child_from_parent_rotation_is_the_papers_convention() {
        // T_A^P nominal: Rz(180°), ω as in Table 3: R_P^A(true) = R_P^A(nominal)·Exp(ω).
        let nominal = Iso3::from_parts(
            Translation3::new(1.2, 0.0, 0.0),
            UnitQuaternion::from_scaled_axis(Vector3::z() * std::f64::consts::PI),
        );
        let w = Vector3::new(-0.0122, 0.0805, -0.1579);
        let p = Perturbation {
            child_from_parent_rotation: Some(w),
            ..Default::default()
        };
        let truth = p.apply(&nominal);
        let r_pa_nominal = nominal.rotation.inverse();
        let r_pa_true = truth.rotation.inverse();
        let back = (r_pa_nominal.inverse() * r_pa_true).scaled_axis();
        assert!((back - w).norm() < 1e-12);
    }

    #[test]
    fn z_axis_delta_is_normalised_and_minimal() {
        let p = Perturbation {
            z_axis: Some(Vector3::new(-0.0978, -0.0076, -0.0001)),
            ..Default::default()
        };
        let truth = p.apply(&Iso3::identity());
        let z = truth.rotation * Vector3::z();
        let expected = Vector3::new(-0.0978, -0.0076, 0.9999).normalize();
        assert!((z - expected).norm() < 1e-12);
        // The smallest rotation has no component about the axes' common normal's complement.
        assert!((truth.rotation.angle() - z.angle(&Vector3::z())).abs() < 1e-12);
    }

    #[test]
    fn streams_are_deterministic_and_distinct() {
        let a: u64 = stream(7, "measurements").random();
        let b: u64 = stream(7, "measurements").random();
        let c: u64 = stream(7, "validation").random();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
