//! armcal facade
