#!/usr/bin/env bash
# Regenerate, as PNGs in OUT (default out/figures), every experiment the seed report shows as a figure.
# Each line is also a command of its own; docs/FIGURES.md says which seed figure each PNG stands for.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-out/figures}"
bin="$root/.venv/bin"
mkdir -p "$out"
cd "$root"
"$bin/mbot" calibrate --out "$out/calibration.json" --png "$out/fig05_calibration.png" -q
"$bin/mbot" step-test --sequence wheel --png "$out/fig06_step_wheel.png" -q
"$bin/mbot" step-test --sequence wheel --controller robot-frame --png "$out/fig07_step_wheel_robot_frame.png" -q
"$bin/mbot" step-test --sequence forward --controller robot-frame --png "$out/fig08_step_forward.png" -q
"$bin/mbot" step-test --sequence turn --controller robot-frame --png "$out/fig09_step_turn.png" -q
"$bin/mbot" drive-square --loops 4 --calibration "$out/calibration.json" --png "$out/fig10_11_square.png" -q
"$bin/mbot" slam --log logs/obstacle_slam_10mx10m_5cm.log --out "$out/obstacle_slam" --no-progress -q
cp "$out/obstacle_slam/slam_map.png" "$out/fig12_map.png"
cp "$out/obstacle_slam/slam_vs_true.png" "$out/fig15_slam_vs_true.png"
"$bin/python" scripts/slam_particles_figure.py logs/drive_square_10mx10m_5cm.log "$out/fig13_particles.png"
"$bin/mbot" slam --log logs/drive_square_10mx10m_5cm.log --out "$out/drive_square_slam" --no-progress -q
cp "$out/drive_square_slam/slam_vs_true.png" "$out/fig14_slam_vs_odometry.png"
"$bin/python" scripts/fig16_astar_path.py "$out/fig16_astar_path.png"
"$bin/mbot" mission --out "$out/mission" -q
cp "$out/mission/mission.png" "$out/exploration_mission.png"
"$bin/python" scripts/plot_global_localization.py "$out/global_localization.png"
"$bin/python" scripts/plot_particle_count.py "$out/particle_count.png"
echo "figures in $out"
