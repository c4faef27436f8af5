#!/bin/sh
# Trains the runs that best.toml names: SAC + HER on the goal-conditioned reach tasks, 3 seeds, raw and with the
# sliding-mode filter in the loop, two runs at a time (this machine has 2 cores; each run uses one thread).
#     sh baselines/train_best.sh [CONFIG ...]   (default: the SAC + HER configs; JOBS=N runs N at a time)
# Each run writes baselines/runs/<config>[-safe]-s<seed>/, its progress bar going to train.log there. A run that
# finished the config's steps (config.json) is skipped; one that was interrupted, or finished fewer steps than the
# config now asks for, continues from its checkpoint (train.py --resume).
set -e
cd "$(dirname "$0")/.."
CONFIGS=${*:-"planar6r-reach-sac-her planar6r-reach-sac-her-sparse panda-reach-sac-her iiwa-shelf-sac-her"}
for seed in 0 1 2; do
    for cfg in $CONFIGS; do
        echo "$cfg $seed raw"
        echo "$cfg $seed safe"
    done
done | xargs -P "${JOBS:-2}" -L 1 sh -c '
    if [ "$2" = safe ]; then name=$0-safe-s$1; flag=--safe; else name=$0-s$1; flag=; fi
    out=baselines/runs/$name
    want=$(sed -n "s/^steps = \([0-9]*\)$/\1/p" baselines/configs/$0.toml)
    [ -f $out/config.json ] && grep -q "^  \"steps\": $want,$" $out/config.json && { echo "$out: done"; exit 0; }
    [ -f $out/checkpoint/state.json ] && flag="$flag --resume"
    mkdir -p $out
    .venv/bin/python baselines/train.py --config baselines/configs/$0.toml --seed $1 $flag --out $out \
        2>> $out/train.log | tail -1'
