# A ready-to-run sweep: `radarflow sweep run docs/sweeps/hydra-cap.yaml`.
# Hydra on the Fig. 9 scene (two humans, one outside the beam), simulated into the store on first use,
# two seeds, over the detection cap and the double-bounce leakage test (8 tasks, about 40 s here).
# Then the median error on h2, the human outside the beam, per parameter set:
#   radarflow results query "SELECT json_extract(params_json, '$.cap')::INT AS cap,
#     json_extract(params_json, '$.leakage_factor')::DOUBLE AS leakage_factor, variant,
#     round(median(value), 3) AS median_m FROM metrics WHERE sweep_id = 'hydra-cap'
#     AND metric = 'localization_error' AND target_id = 'h2' GROUP BY ALL ORDER BY ALL"
# (measured 2026-12-21: double bounce 0.181 m in every setting, single bounce 1.858 m)
sweep_id: hydra-cap
algorithm: hydra
description: Fig. 9, detection cap x double-bounce leakage test
experiments:
  - scenario: hydra-fig9
    seeds: [0, 1]
    set: {chirps: "2"}
params: {method: fast}
grid:
  product:
    cap: [3, 6]
    leakage_factor: [0, 2]
