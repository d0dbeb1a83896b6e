#!/usr/bin/env bash
# Seeds the fuzz corpora (fuzz/corpus/<target>/, git-ignored) from the repository's inputs:
#   scenario      scenarios/*.toml and the scenario crate's test fixtures
#   measurements  fuzz/seeds/measurements/*: a selector digit (armcal_fuzz::SCENARIOS) followed
#                 by the header and 12 rows of `armcal simulate` output for that scenario
#   pose_pairs    scenarios/data/*.csv, fuzz/seeds/pose_pairs/*
#
# `./seed.sh --simulate` first regenerates fuzz/seeds/measurements/ with `armcal simulate`
# (the release CLI, built if needed; set ARMCAL=/path/to/armcal to use another binary).
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ "${1:-}" == "--simulate" ]]; then
    armcal="${ARMCAL:-}"
    if [[ -z "$armcal" ]]; then
        cargo build --release -p armcal-cli
        armcal="${CARGO_TARGET_DIR:-target}/release/armcal"
    fi
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    mkdir -p fuzz/seeds/measurements
    # The order of armcal_fuzz::SCENARIOS (fuzz/src/lib.rs).
    i=0
    for name in axbycz_dual_reinovo axxb_dual_reinovo axyb_dual_reinovo four_arm_ring \
        four_arm_star laser_line_dual_reinovo three_arm_mixed three_arm_ring \
        zhu2019_dual_reinovo zhu2019_dual_reinovo_kinematics; do
        "$armcal" simulate "scenarios/$name.toml" --out "$tmp/$name" >/dev/null
        # The header and 12 rows spread over the file (so every block has some).
        csv="$tmp/$name/measurements.csv"
        step=$((($(wc -l <"$csv") - 1) / 12))
        { printf '%d' "$i"; awk -v s=$((step > 0 ? step : 1)) 'NR == 1 || (NR - 2) % s == 0' "$csv" | head -n 13; } \
            >"fuzz/seeds/measurements/$i-$name.csv"
        i=$((i + 1))
    done
fi

mkdir -p fuzz/corpus/scenario fuzz/corpus/measurements fuzz/corpus/pose_pairs
cp scenarios/*.toml crates/scenario/tests/fixtures/*.toml fuzz/corpus/scenario/
cp fuzz/seeds/measurements/* fuzz/corpus/measurements/
cp scenarios/data/*.csv fuzz/seeds/pose_pairs/* fuzz/corpus/pose_pairs/
echo "seeded: $(ls fuzz/corpus/scenario | wc -l) scenario, $(ls fuzz/corpus/measurements | wc -l) measurements, $(ls fuzz/corpus/pose_pairs | wc -l) pose_pairs"
