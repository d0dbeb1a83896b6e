//! What the study tests share: the reference scenario and a pool of a given size.

use std::path::Path;

/// `scenarios/zhu2019_dual_reinovo.toml`, loaded with the workspace's registry.
pub fn reference() -> armcal_scenario::Scenario {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/zhu2019_dual_reinovo.toml");
    armcal_scenario::load(&path, &armcal::default_registry().unwrap()).unwrap()
}

/// `f` on a pool of `threads` workers.
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}
