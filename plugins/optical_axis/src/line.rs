//! Fitting a virtual line to its feature points.

use armcal_geometry::Vector3;

/// A line `centroid + s·direction`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// The mean of the points.
    pub centroid: Vector3<f64>,
    /// Unit direction, pointing from the nearest point to the farthest.
    pub direction: Vector3<f64>,
    /// RMS distance of the points from the line (m).
    pub rms: f64,
    /// The points' spread along the line: standard deviation of their projections (m).
    pub spread: f64,
}

/// Fits a line to points by SVD of the centred points (total least squares): the direction is
/// the first right singular vector. Its sign is chosen so that the direction points away from
/// `camera` (from the nearest point to the farthest), since the axis is an oriented ray.
///
/// Returns `None` for fewer than two distinct points.
///
/// ```
/// use armcal_geometry::Vector3;
/// let points: Vec<_> = (0..4).map(|i| Vector3::new(1.0, 2.0, 0.3 + 0.1 * i as f64)).collect();
/// let line = armcal_optical_axis::fit_line(&points, &Vector3::new(1.0, 2.0, 5.0)).unwrap();
/// assert!((line.direction - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
/// ```
pub fn fit_line(points: &[Vector3<f64>], camera: &Vector3<f64>) -> Option<Line> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let centroid = points.iter().sum::<Vector3<f64>>() / n;
    let centred = faer::Mat::<f64>::from_fn(points.len(), 3, |i, j| points[i][j] - centroid[j]);
    let svd = centred.thin_svd().ok()?;
    let s = svd.S().column_vector();
    if s[0] <= 1e-12 {
        return None;
    }
    let v = svd.V();
    let mut direction = Vector3::new(v[(0, 0)], v[(1, 0)], v[(2, 0)]).normalize();
    // Points lie in front of the camera: the mean offset from it projects positively.
    if (centroid - camera).dot(&direction) < 0.0 {
        direction = -direction;
    }
    // Two points give a 2 × 3 matrix and two singular values: the third is zero.
    let across: f64 = (1..s.nrows()).map(|i| s[i] * s[i]).sum();
    let rms = (across / n).sqrt();
    let spread = s[0] / n.sqrt();
    Some(Line {
        centroid,
        direction,
        rms,
        spread,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_noisy_line_and_orients_it_away_from_the_camera() {
        let dir = Vector3::new(1.0, -2.0, 0.5).normalize();
        let origin = Vector3::new(0.1, 0.2, 0.3);
        let perp = dir.cross(&Vector3::z()).normalize();
        let points: Vec<_> = (0..5)
            .map(|i| origin + dir * (0.3 + 0.05 * f64::from(i)) + perp * 1e-6 * f64::from(i % 2))
            .collect();
        let line = fit_line(&points, &origin).unwrap();
        assert!((line.direction - dir).norm() < 1e-5);
        assert!(line.rms < 1e-6);
        let reversed: Vec<_> = points.iter().rev().copied().collect();
        assert!((fit_line(&reversed, &origin).unwrap().direction - dir).norm() < 1e-5);
        let far_camera = origin + dir * 2.0;
        assert!((fit_line(&points, &far_camera).unwrap().direction + dir).norm() < 1e-5);
    }

    /// Regression: a line of exactly two points indexed a third singular value and panicked.
    #[test]
    fn two_points_make_a_line() {
        let (a, b) = (Vector3::new(0.0, 0.0, 0.3), Vector3::new(0.0, 0.0, 0.5));
        let line = fit_line(&[a, b], &Vector3::zeros()).unwrap();
        assert!((line.direction - Vector3::z()).norm() < 1e-12);
        assert!(line.rms < 1e-12);
        assert!((line.spread - 0.1).abs() < 1e-12);
    }

    #[test]
    fn needs_two_distinct_points() {
        let p = Vector3::new(1.0, 1.0, 1.0);
        assert!(fit_line(&[p], &Vector3::zeros()).is_none());
        assert!(fit_line(&[p, p, p], &Vector3::zeros()).is_none());
    }
}
