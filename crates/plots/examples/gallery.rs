//! Writes one of each figure, with data shaped like armcal's studies, and a few with odd data,
//! as SVG and PNG: `cargo run -p armcal-plots --example gallery -- [DIR]` (default /tmp/plots).

use std::path::PathBuf;

use armcal_plots::{PlotError, Series, before_after, convergence, distribution, error_vs_noise};

/// A deterministic stand-in for noise, so the example needs no random-number crate.
fn jitter(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

fn main() -> Result<(), PlotError> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "/tmp/plots".into()),
    );
    let mut seed = 2019;

    let simulated = Series::new(
        "armcal (simulation)",
        [0.31, 2.1e-2, 1.4e-3, 9.0e-5, 6.1e-6, 4.0e-7]
            .iter()
            .enumerate()
            .map(|(i, v)| ((i + 1) as f64, *v)),
    );
    let paper = Series::new(
        "paper (real hardware)",
        (1..=25).map(|i| {
            (
                f64::from(i),
                0.6 * 0.78f64.powi(i) * (0.9 + 0.2 * jitter(&mut seed)),
            )
        }),
    );
    let stalled = Series::new("converged exactly", [(1.0, 0.2), (2.0, 1e-3), (3.0, 0.0)]);
    convergence(
        "Iterative rotation estimate",
        "rotation step ‖Δω‖ (rad)",
        &[simulated, paper, stalled],
    )?
    .write(&dir, "convergence")?;

    let labels: Vec<String> = (1..=10).map(|i| format!("P{i}")).collect();
    let before: Vec<f64> = (0..10).map(|_| 40.0 + 26.0 * jitter(&mut seed)).collect();
    let after: Vec<f64> = (0..10).map(|_| 0.05 + 0.06 * jitter(&mut seed)).collect();
    before_after(
        "Validation mismatch before and after calibration",
        "mismatch (mm)",
        &labels,
        &before,
        &after,
    )?
    .write(&dir, "before_after")?;

    let noise = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0];
    let solvers = [
        Series::new(
            "zhu2019",
            noise.map(|k| (k, 0.061 * k * (0.95 + 0.1 * jitter(&mut seed)))),
        ),
        Series::new(
            "lm (transforms)",
            noise.map(|k| (k, 0.034 * k * (0.95 + 0.1 * jitter(&mut seed)))),
        ),
        Series::new(
            "lm (kinematics free)",
            noise.map(|k| (k, 0.0235 * k * (0.95 + 0.1 * jitter(&mut seed)))),
        ),
    ];
    let bound = Series::new("Cramér–Rao bound", noise.map(|k| (k, 0.021 * k)));
    error_vs_noise(
        "Position error against noise",
        "noise factor (× nominal σ)",
        "RMS position error (mm)",
        &solvers,
        Some(&bound),
    )?
    .write(&dir, "error_vs_noise")?;

    let groups: Vec<(String, Vec<f64>)> = [
        ("zhu2019", 1.2),
        ("lm (transforms)", 1.23),
        ("lm (kinematics free)", 0.023),
    ]
    .iter()
    .map(|(name, scale)| {
        let mut v: Vec<f64> = (0..40)
            .map(|_| scale * (0.4 + 1.2 * jitter(&mut seed)))
            .collect();
        v.push(scale * 2.6);
        (name.to_string(), v)
    })
    .collect();
    distribution(
        "Validation mismatch per solver",
        "mismatch (mm)",
        &groups,
        Some(("bound RMS", 0.02)),
    )?
    .write(&dir, "distribution")?;

    // Odd data: each still gives a figure.
    convergence("No data at all", "step", &[])?.write(&dir, "odd_empty")?;
    let odd = Series::new(
        "odd",
        [
            (1.0, f64::NAN),
            (2.0, 0.5),
            (3.0, f64::INFINITY),
            (4.0, -1.0),
        ],
    );
    convergence("A single usable point", "step", &[odd])?.write(&dir, "odd_single")?;
    let flat = Series::new("flat", [(0.5, 0.02), (1.0, 0.02), (2.0, 0.02)]);
    error_vs_noise(
        "All equal values",
        "noise factor",
        "RMS error (mm)",
        &[flat],
        None,
    )?
    .write(&dir, "odd_equal")?;
    distribution(
        "Groups without values",
        "error (mm)",
        &[("a".into(), vec![]), ("b".into(), vec![f64::NAN])],
        None,
    )?
    .write(&dir, "odd_distribution")?;
    let many: Vec<String> = (1..=40).map(|i| format!("V{i}")).collect();
    let before: Vec<f64> = (0..40).map(|_| 30.0 + 40.0 * jitter(&mut seed)).collect();
    let after: Vec<f64> = (0..40).map(|_| 0.02 + 0.1 * jitter(&mut seed)).collect();
    before_after(
        "Forty validation points, and a title long enough that it has to be set smaller to fit the width",
        "mismatch (mm)",
        &many,
        &before,
        &after,
    )?
    .write(&dir, "odd_many_points")?;
    println!("figures written to {}", dir.display());
    Ok(())
}
