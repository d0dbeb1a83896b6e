//! Which kinematic parameters the chain's own motion can tell apart.
//!
//! A parameterisation with corrections per joint origin (URDF's xyz/rpy and a joint offset)
//! has more parameters than a flange pose can fix: a joint's offset turns the child frame just
//! as a yaw correction about a z axis does, two corrections along parallel axes add, and so on.
//! [`Chain::reduce_parameters`] finds these combinations from the parameter Jacobian stacked
//! over many configurations: a parameter whose column is a combination of earlier kept ones
//! moves the flange exactly as that combination does, at every configuration, so no data from
//! this chain can fix it. It is removed, and named with the combination it repeats.

use nalgebra::{DMatrix, DVector};

use crate::Chain;

/// Configurations the redundancy test samples (each adds six rows).
const SAMPLES: usize = 24;

/// A column counts as a combination of the kept ones when what is left of it, relative to its
/// norm, is below this (exact redundancies leave ~1e-15; near-parallel joints 1e-3 and more).
const TOLERANCE: f64 = 1e-9;

const PRIMES: [u32; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// One parameter removed by [`Chain::reduce_parameters`].
#[derive(Debug, Clone, PartialEq)]
pub struct Redundancy {
    /// Its index in [`Chain::parameters`].
    pub parameter: usize,
    /// Its name (`link3.dyaw`).
    pub name: String,
    /// The kept parameters (indices in [`Chain::parameters`]) and coefficients `c` such that
    /// a change `δ` of this parameter moves the flange as the changes `c·δ` of those do.
    pub combination: Vec<(usize, f64)>,
    /// The combination in words: `link3.dyaw ≡ +1·link3.offset`.
    pub description: String,
}

/// The outcome of [`Chain::reduce_parameters`]: the parameters kept and those removed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Reduction {
    /// Indices in [`Chain::parameters`] of the parameters kept, in order.
    pub kept: Vec<usize>,
    /// The parameters removed, each with the combination it repeats.
    pub removed: Vec<Redundancy>,
}

impl Chain {
    /// Splits `candidates` (indices in [`Chain::parameters`]) into an identifiable set and the
    /// parameters that only repeat a combination of earlier ones, at the current values.
    ///
    /// Earlier candidates win: listing a URDF joint's `offset` before its origin corrections
    /// keeps the offset and removes the correction it duplicates. The test is structural (this
    /// chain alone, over 24 spread configurations within the joint limits); a
    /// parameter that a cell's other unknowns absorb (the first joint's origin against an
    /// unknown base) is left to the solver's rank analysis, which names it there.
    ///
    /// ```
    /// use armcal_kinematics::{Chain, JointKind, Link, UrdfJoint};
    /// use armcal_geometry::Iso3;
    /// use nalgebra::Vector3;
    ///
    /// // One revolute joint about z: its offset and the origin's yaw correction are one motion.
    /// let joint = UrdfJoint::new("j1", Iso3::identity(), Vector3::z(), JointKind::Revolute);
    /// let chain = Chain::new(vec![Link::urdf(joint, JointKind::Revolute)]);
    /// let all: Vec<usize> = (0..chain.parameters().len()).collect();
    /// let reduction = chain.reduce_parameters(&all);
    /// let removed: Vec<&str> = reduction.removed.iter().map(|r| r.name.as_str()).collect();
    /// assert!(removed.contains(&"link1.dyaw"));
    /// assert!(reduction.removed.iter().any(|r| r.description == "link1.dyaw ≡ +1·link1.offset"));
    /// ```
    pub fn reduce_parameters(&self, candidates: &[usize]) -> Reduction {
        let names = self.parameter_names();
        let (columns, scales) = self.stacked_columns(candidates);
        let mut basis: Vec<DVector<f64>> = Vec::new();
        let mut reduction = Reduction::default();
        for (&k, column) in candidates.iter().zip(&columns) {
            let norm = column.norm();
            let mut rest = column.clone();
            // Modified Gram–Schmidt, twice for orthogonality to the working precision.
            for _ in 0..2 {
                for b in &basis {
                    let along = b.dot(&rest);
                    rest.axpy(-along, b, 1.0);
                }
            }
            let left = rest.norm();
            if norm > 0.0 && left > TOLERANCE * norm {
                basis.push(rest / left);
                reduction.kept.push(k);
                continue;
            }
            // Back from the scaled columns: δ of this parameter is c·(s_this / s_other)·δ of
            // the other's.
            let scale_of = |k: usize| {
                candidates
                    .iter()
                    .position(|&c| c == k)
                    .and_then(|i| scales.get(i).copied())
                    .unwrap_or(1.0)
            };
            let combination: Vec<(usize, f64)> =
                combination(&reduction.kept, candidates, &columns, column)
                    .into_iter()
                    .map(|(other, c)| (other, c * scale_of(k) / scale_of(other)))
                    .collect();
            let name = names.get(k).cloned().unwrap_or_default();
            let description = describe(&name, &combination, &names);
            reduction.removed.push(Redundancy {
                parameter: k,
                name,
                combination,
                description,
            });
        }
        reduction
    }

    /// The candidates' parameter-Jacobian columns over the sampled configurations, with the
    /// translation rows and the length columns scaled by the chain's size, so that a metre and
    /// a radian weigh alike for a robot of that size.
    fn stacked_columns(&self, candidates: &[usize]) -> (Vec<DVector<f64>>, Vec<f64>) {
        let size = self.size();
        let lengths: Vec<bool> = self
            .parameters()
            .iter()
            .map(|(_, p)| p.is_length())
            .collect();
        let configurations = self.spread_configurations();
        let rows = 6 * configurations.len();
        let mut columns = vec![DVector::zeros(rows); candidates.len()];
        let scales: Vec<f64> = candidates
            .iter()
            .map(|&k| {
                if lengths.get(k).copied().unwrap_or(false) {
                    1.0 / size
                } else {
                    1.0
                }
            })
            .collect();
        for (s, q) in configurations.iter().enumerate() {
            let jacobian = self.parameter_jacobian(q);
            for (c, &k) in candidates.iter().enumerate() {
                let scale = 1.0 / scales[c];
                for r in 0..6 {
                    let row_scale = if r < 3 { 1.0 } else { 1.0 / size };
                    columns[c][6 * s + r] = jacobian[(r, k)] * scale * row_scale;
                }
            }
        }
        (columns, scales)
    }

    /// The chain's size (m): the sum of the link translations at zero, at least 0.1 m.
    fn size(&self) -> f64 {
        self.links
            .iter()
            .map(|l| l.transform(0.0).translation.vector.norm())
            .sum::<f64>()
            .max(0.1)
    }

    /// [`SAMPLES`] configurations spread over the joint ranges (±π without limits), from a
    /// fixed low-discrepancy sequence: the same every run.
    fn spread_configurations(&self) -> Vec<Vec<f64>> {
        let limits = self.joint_limits();
        (0..SAMPLES)
            .map(|s| {
                limits
                    .iter()
                    .enumerate()
                    .map(|(j, l)| {
                        // Additive recurrence with an irrational step per joint: the square
                        // roots of distinct primes are independent over the rationals.
                        let step = (PRIMES[j % PRIMES.len()] as f64).sqrt().fract()
                            + (j / PRIMES.len()) as f64 * 0.1;
                        let u = (0.5 + step * (s as f64 + 1.0)).fract();
                        let [lo, hi] = l.unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
                        let (lo, hi) = (lo.max(-1e3), hi.min(1e3));
                        lo + u * (hi - lo)
                    })
                    .collect()
            })
            .collect()
    }
}

/// The coefficients of `column` on the kept candidates' columns (least squares; exact for a
/// removed column), smaller than 1e-9 left out.
fn combination(
    kept: &[usize],
    candidates: &[usize],
    columns: &[DVector<f64>],
    column: &DVector<f64>,
) -> Vec<(usize, f64)> {
    if kept.is_empty() {
        return vec![];
    }
    let kept_columns: Vec<DVector<f64>> = kept
        .iter()
        .filter_map(|k| candidates.iter().position(|c| c == k))
        .filter_map(|i| columns.get(i).cloned())
        .collect();
    let matrix = DMatrix::from_columns(&kept_columns);
    let Ok(coefficients) = matrix.svd(true, true).solve(column, 1e-12) else {
        return vec![];
    };
    kept.iter()
        .zip(coefficients.iter())
        .filter(|(_, c)| c.abs() > 1e-9)
        .map(|(&k, &c)| (k, c))
        .collect()
}

fn describe(name: &str, combination: &[(usize, f64)], names: &[String]) -> String {
    if combination.is_empty() {
        return format!("{name} does not move the flange");
    }
    let terms: Vec<String> = combination
        .iter()
        .map(|(k, c)| {
            let other = names.get(*k).map(String::as_str).unwrap_or("?");
            format!("{:+}·{other}", round(*c))
        })
        .collect();
    format!("{name} ≡ {}", terms.join(" "))
}

/// Four significant digits: the combinations are structural, mostly ±1.
fn round(c: f64) -> f64 {
    if c == 0.0 {
        return 0.0;
    }
    let digits = 3 - c.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits);
    (c * scale).round() / scale
}
