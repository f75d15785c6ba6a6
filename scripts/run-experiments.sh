#!/usr/bin/env bash
# `make run`: the simulated cell walks through the paper's experiments
# (section 4), a teach/playback session, the guidance modes, production
# playback, a tool identification (the sensor carrying another tool than
# the configured one), a scan to program (a walked curve reduced to its
# significant points, played back), the edges of the arm (pushes into the
# reach, the singularities and every joint limit) and a finishing pass with a
# force; logs, plots, the tool file and a summary
# table go to BUILD/run/.
set -euo pipefail
build=${1:-build}
wtp="$build/wtp"
out="$build/run"
cfg=config/cell.yaml
mkdir -p "$out"
[[ -x "$wtp" ]] || { echo "run: $wtp is not built" >&2; exit 1; }

run() {  # name, extra args...
  run_with "$cfg" "$@"
}
run_with() {  # config, name, extra args...
  local config=$1 name=$2; shift 2
  echo "== $name"
  "$wtp" sim --config "$config" --scenario "config/scenarios/$name.yaml" --log "$out/$name.csv" --seed 1 "$@" \
    | tee "$out/$name.summary.txt"
}
run a_free_motion
run b_walls
run c_speed_limit
run d_teach --program-out "$out/program.yaml" --force
run d_play --program-in "$out/program.yaml"
run e_guidance
# Production playback: config/cell.yaml with program.blend 0.03 and program.move linear
# (config/playback.md, "Production playback"); the taught program is exported for the C4G.
prod_cfg=config/f_production.yaml
run_with "$prod_cfg" f_production --program-out "$out/f_program.yaml" --force
"$wtp" export --program "$out/f_program.yaml" --format pdl2 --name F_PRODUCTION --config "$prod_cfg" \
  --out "$out/f_production.pdl" --force && echo "  $out/f_production.pdl"
run g_identify --tool-out "$out/tool.yaml" --force
# (i) scan to program (config/program.md, "Significant points"): a half circle walked with a
# continuous recording on, reduced to its significant points when the recording ends, played back.
run i_scan --program-out "$out/i_program.yaml" --force
run i_play --program-in "$out/i_program.yaml"
# ... and a touch-up of one of its points (config/program.md, "Touch-up and delete").
run i_touch --program-in "$out/i_program.yaml" --program-out "$out/i_touched.yaml" --force
# (i) hands-off drift (config/sensor.md, "Drift"): 10 minutes released while the gauges drift 4 N,
# then the operator takes the robot with no force and guides it a little; the learned correction
# against the injected drift, the creep after the take (scripts/plot_drift.py).
run i_drift
/usr/bin/python3 scripts/plot_drift.py --scenario config/scenarios/i_drift.yaml --log "$out/i_drift.csv" \
  --out "$out" --name i_drift | tee "$out/i_drift.figures.txt" | sed 's/^/  /'
# (h) edges (board/robot.md "Edges"): config/cell.yaml without its walls, with the free mode and
# one joint-space mode per joint; pushes into the reach in six directions, into the shoulder and the
# wrist singularities and into each joint's limit, each at rest at the edge and then pulled back.
/usr/bin/python3 scripts/edges_experiment.py config "$cfg" config/h_edges_modes.yaml "$out/h_cell.yaml"
for s in config/scenarios/h_*.yaml; do
  n=$(basename "$s" .yaml)
  "$wtp" sim --config "$out/h_cell.yaml" --scenario "$s" --log "$out/$n.csv" --seed 1 --quiet
done
/usr/bin/python3 scripts/edges_experiment.py report --logs "$out" --out "$out" --config "$out/h_cell.yaml" | tee "$out/h_edges.figures.txt" \
  | sed 's/^/  /'
# (j) finishing pass (config/playback.md, "Force points"): onto a table at 15 N, a 0.3 m pass
# pressing, lift off; then the same pass on tables of 2 to 200 kN/m (the stiffness sweep:
# settling time and ripple per stiffness, scripts/plot_finishing.py).
run j_finishing --program-in config/scenarios/j_program.yaml
sweep_logs=() sweep_labels=()
for k in 2000 5000 20000 50000 200000; do
  sed "s/stiffness: 20000,/stiffness: $k,/" config/scenarios/j_finishing.yaml > "$out/j_finishing_k$k.yaml"
  "$wtp" sim --config "$cfg" --scenario "$out/j_finishing_k$k.yaml" --program-in config/scenarios/j_program.yaml \
    --log "$out/j_finishing_k$k.csv" --seed 1 > "$out/j_finishing_k$k.summary.txt"
  sweep_logs+=(--log "$out/j_finishing_k$k.csv") sweep_labels+=(--label "$((k / 1000)) kN/m")
done
/usr/bin/python3 scripts/plot_finishing.py --force 15 --log "$out/j_finishing.csv" --label "j_finishing (20 kN/m)" \
  "${sweep_logs[@]}" "${sweep_labels[@]}" --out "$out" --name j_finishing | tee "$out/j_finishing.figures.txt" \
  | sed 's/^/  /'

echo "== plots"
for n in a_free_motion b_walls c_speed_limit d_teach d_play e_guidance g_identify; do
  /usr/bin/python3 scripts/plot_log.py "$out/$n.csv" --config "$cfg" --out "$out" | sed 's/^/  /'
done
/usr/bin/python3 scripts/plot_log.py "$out/f_production.csv" --config "$prod_cfg" --program "$out/f_program.yaml" \
  --out "$out" | sed 's/^/  /'
/usr/bin/python3 scripts/plot_scan.py --program "$out/i_program.yaml" --log "$out/i_play.csv" \
  --tolerance "$(/usr/bin/python3 -c 'import yaml,sys; print(yaml.safe_load(open(sys.argv[1]))["program"].get("path_tolerance", 0.002))' "$cfg")" \
  --touched "$out/i_touched.yaml" --touch-log "$out/i_touch.csv" \
  --out "$out" --name i_scan | tee "$out/i_scan.figures.txt" | sed 's/^/  /'
# The operator in the loop (config/operator.md, "Stability observer", "Variable damping with a hand"):
# the stability map and the damping experiment, build/stability/.
make --no-print-directory BUILD="$build" stability
echo
/usr/bin/python3 scripts/summarize_runs.py --config "$cfg" --dir "$out" | tee "$out/summary.txt"
# Where everything is (README "The two commands" shows the same figures, kept in board/figures/).
echo
echo "figures: $(ls "$out"/*.png 2>/dev/null | wc -l) plots in $out/; those the README shows (board/figures/):"
for f in a_free_motion_exact:filters_vs_exact b_walls_xy:walls_xy c_speed_limit_speed:speed_limit \
         f_production_path:production_path f_production_playback:production_playback; do
  echo "  $out/${f%%:*}.png   (board/figures/${f##*:}.png)"
done
echo "logs: $out/*.csv (one row per 2 ms cycle); summaries $out/*.summary.txt; this table $out/summary.txt"
