//! Scenario files (TOML) and data files (CSV, JSON): parsing, validation, building problems
