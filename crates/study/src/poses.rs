//! Where a trial's poses come from: the scenario's random draws, one designed pose set, or a
//! random choice from the design's candidates.

use armcal_design::{Criterion, DesignSpec, Pool, PoolSpec};
use armcal_problem::{Dataset, Values};
use armcal_scenario::Scenario;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{StudyDesign, StudyError};

/// The poses of every trial (see the [module documentation](self)).
#[derive(Debug, Clone)]
pub(crate) enum Poses {
    /// The scenario's `[simulation]`, from each trial's seed.
    Simulated,
    /// One pose set (a design's rows on `designed_on`), replayed in every trial.
    Fixed {
        rows: Dataset,
        designed_on: Box<Values>,
    },
    /// A random choice of `select` lines per block from `pool`, per trial.
    Random { pool: Box<Pool>, select: Vec<usize> },
}

impl Poses {
    /// The poses `design` asks for on `scenario` (unscaled: the candidates and the design do
    /// not depend on the noise factor). The candidates are generated on the scenario's true
    /// system, as its random draws are, so that designed and random poses differ only in the
    /// choice; a design CSV was made for the nominal system, and is re-aligned on the truth.
    pub fn prepare(scenario: &Scenario, design: Option<&StudyDesign>) -> Result<Self, StudyError> {
        let Some(design) = design else {
            return Ok(Poses::Simulated);
        };
        let fail = |e: armcal_design::DesignError| StudyError::Spec(format!("--design: {e}"));
        let sim = scenario
            .simulation
            .as_ref()
            .ok_or_else(|| StudyError::NoSimulation {
                path: scenario.path.clone(),
            })?;
        let seed = sim.seed;
        let pool_spec = PoolSpec {
            candidates: design.candidates,
            stops: None,
            seed,
        };
        if design.poses == "random" {
            let pool = Pool::generate_on(scenario, &pool_spec, &sim.truth).map_err(fail)?;
            let select = pool
                .lines_per_block
                .iter()
                .map(|&k| design.select.unwrap_or(k))
                .collect();
            return Ok(Poses::Random {
                pool: Box::new(pool),
                select,
            });
        }
        match design.poses.parse::<Criterion>() {
            Ok(criterion) => {
                let pool = Pool::generate_on(scenario, &pool_spec, &sim.truth).map_err(fail)?;
                let spec = DesignSpec {
                    criterion,
                    select: design.select,
                    choose_stops: design.choose_stops,
                    starts: armcal_design::DEFAULT_STARTS,
                    seed,
                };
                let chosen = armcal_design::design(&pool, &spec).map_err(fail)?;
                Ok(Poses::Fixed {
                    rows: pool.dataset(&chosen.choice),
                    designed_on: Box::new(pool.values.clone()),
                })
            }
            Err(_) => {
                let path = std::path::Path::new(&design.poses);
                if !path.exists() {
                    return Err(StudyError::Spec(format!(
                        "--design {}: neither random, a criterion (D, A, E, c:<frame>.translation) nor an existing design CSV",
                        design.poses
                    )));
                }
                let rows = armcal_scenario::read_dataset(path, &scenario.problem)
                    .map_err(|e| StudyError::Spec(format!("--design: {e}")))?;
                Ok(Poses::Fixed {
                    rows,
                    designed_on: Box::new(scenario.problem.system.nominal.clone()),
                })
            }
        }
    }

    /// The rows trial seed `seed` replays, with the system they were designed on; `None`
    /// for the scenario's own draws.
    pub fn rows(&self, seed: u64) -> Option<(Dataset, &Values)> {
        match self {
            Poses::Simulated => None,
            Poses::Fixed { rows, designed_on } => Some((rows.clone(), designed_on)),
            Poses::Random { pool, select } => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                Some((pool.dataset(&pool.random(select, &mut rng)), &pool.values))
            }
        }
    }
}
