#!/usr/bin/env bash
# The learned-policy benchmark (README, "Learned policies"): train BC, DAgger, PPO, MAPPO,
# PPO-from-BC and MAPPO-from-BC on each scenario, then evaluate them beside the NMPFC and the
# potential field on held-out seeds. `make learned` runs it; OUT=dir, SCENARIOS="a b",
# EPISODES=n override, and BENCHMARK=0 trains without benchmarking (e.g. one scenario per
# machine), STEPS="bc ppo" runs only the steps named (collect bc dagger ppo ppo_from_bc mappo
# ippo mappo_from_bc rllib_ppo benchmark); MAPPO_STEPS, IPPO_STEPS and MAPPO_FROM_BC_STEPS set
# the budgets (robot-steps) of MAPPO, IPPO and MAPPO from BC.
#
# rllib_ppo (RLlib multi-agent PPO, 25 iterations of 4,000 env steps) needs the ray extra: it
# runs with $RLLIB_PY (default .venv-ray/bin/python, `make setup-ray`) when that exists, and the
# benchmark then runs there too, so that it can load the RLlib checkpoints; without it the step
# and the table's rllib_ppo rows are left out.
#
# Every step is skipped when its output exists, so an interrupted run resumes; each step's
# wall-clock time is appended to $OUT/budget.tsv. Training episodes are 15 s on a still ball (the
# experts converge in a few seconds; the rest is holding station) and the scenario's whole 30 s on
# a moving one (MOVING_SCENARIOS: the ball's track goes on, and a student trained on its first
# half never saw the second); the benchmark plays each scenario's own time limit (30 s). Training
# seeds are below 1e6, DAgger validates on seeds from 5e8, the benchmark evaluates on seeds from 1e9.
set -euo pipefail

PY=${PY:-.venv/bin/python}
# One torch thread per process: these networks are small, and PPO ran 15x slower on two threads
# while other jobs loaded the two cores. (BC and RLlib PPO set one thread themselves.)
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} MKL_NUM_THREADS=${MKL_NUM_THREADS:-1}
RLLIB_PY=${RLLIB_PY:-.venv-ray/bin/python}
OUT=${OUT:-runs/learned}
SCENARIOS=${SCENARIOS:-"paper_wall open_field moving_target door"}
EPISODES=${EPISODES:-50}
TRAIN_LIMIT_S=${TRAIN_LIMIT_S:-15}
MOVING_SCENARIOS=${MOVING_SCENARIOS:-"moving_target"}
MOVING_LIMIT_S=${MOVING_LIMIT_S:-30}
# ReLU 256 x 256: 8.5 us per action here (benchmarks/bench_policy.py), 65x under the NMPFC's
# median; tanh 128 x 128 is as fast but imitated open_field less well (about 70% against 100%
# validation success for BC on the same data).
NET=(--architecture.hidden-sizes 256 256 --architecture.activation relu)
MAPPO_STEPS=${MAPPO_STEPS:-5000000}
IPPO_STEPS=${IPPO_STEPS:-2000000}
MAPPO_FROM_BC_STEPS=${MAPPO_FROM_BC_STEPS:-1000000}
FROM_BC=(--mappo.critic-warmup-iterations 3 --mappo.anchor-coef 1.0)

mkdir -p "$OUT"
[ -f "$OUT/budget.tsv" ] || printf 'scenario\tstep\tseconds\n' > "$OUT/budget.tsv"

step() {  # step SCENARIO NAME OUTPUT -- command...
    local scenario=$1 name=$2 output=$3
    shift 4
    if [ -n "${STEPS:-}" ] && [[ " $STEPS " != *" $name "* ]]; then
        return
    fi
    if [ -e "$output" ]; then
        echo "== $scenario $name: $output exists, skipped"
        return
    fi
    echo "== $scenario $name"
    local start=$SECONDS
    "$@"
    printf '%s\t%s\t%s\n' "$scenario" "$name" "$((SECONDS - start))" >> "$OUT/budget.tsv"
}

for scenario in $SCENARIOS; do
    dir="$OUT/$scenario"
    mkdir -p "$dir"
    limit=$TRAIN_LIMIT_S
    if [[ " $MOVING_SCENARIOS " == *" $scenario "* ]]; then
        limit=$MOVING_LIMIT_S
    fi
    common=(--scenario "$scenario" --time-limit-s "$limit" --no-progress)
    # 200 expert episodes; BC trains on them, DAgger starts from them (its iteration 0 is the
    # same BC) and adds 10 x 20 episodes of its students' states, labelled by the NMPFC. It
    # keeps the iteration with the best success (then fewest contacts) on 50 validation
    # episodes: with 20, one contact episode in 50 on the held-out seeds went unseen.
    step "$scenario" collect "$dir/demos.npz" -- \
        $PY -m train collect "${common[@]}" --episodes 200 --out "$dir/demos.npz"
    step "$scenario" bc "$dir/bc.pt" -- \
        $PY -m train bc --demos "$dir/demos.npz" --out "$dir/bc.pt" --batch-size 512 \
        --patience 8 "${NET[@]}" --no-progress
    step "$scenario" dagger "$dir/dagger.pt" -- \
        $PY -m train dagger "${common[@]}" --demos "$dir/demos.npz" --out "$dir/dagger.pt" \
        --eval-episodes 50 --iterations 10 --episodes-per-iteration 20 \
        "${NET[@]/#--/--bc.}" --bc.batch-size 512 --bc.patience 8
    step "$scenario" ppo "$dir/ppo.pt" -- \
        $PY -m train ppo "${common[@]}" --timesteps 200000 --out "$dir/ppo.pt" "${NET[@]}"
    step "$scenario" ppo_from_bc "$dir/ppo_from_bc.pt" -- \
        $PY -m train ppo "${common[@]}" --timesteps 200000 --value-warmup-timesteps 50000 \
        --init-from "$dir/bc.pt" --out "$dir/ppo_from_bc.pt"
    # MAPPO (critic on env.state()) from scratch and from the BC student, on the batched env,
    # with the scenario's own time limit; each writes its learning curve on validation seeds
    # beside it. MAPPO from BC keeps the student's action noise and adds a critic warm-up and a
    # KL anchor to the student, without which it lost BC's success (README, "MAPPO and IPPO").
    step "$scenario" mappo "$dir/mappo.pt" -- \
        $PY -m train mappo --scenario "$scenario" --no-progress --out "$dir/mappo.pt" \
        --mappo.total-robot-steps "$MAPPO_STEPS" --mappo.num-envs 64 --mappo.num-minibatches 8 \
        --eval-every 500000 --eval-episodes 20
    # IPPO: the same actor and PPO, its critic on the robot's own observation. Its curve at
    # 2M robot-steps reads against MAPPO's at the same budget.
    step "$scenario" ippo "$dir/ippo.pt" -- \
        $PY -m train mappo --scenario "$scenario" --no-progress --out "$dir/ippo.pt" \
        --curves "$dir/curves_ippo_$scenario" --mappo.critic-input observation \
        --mappo.total-robot-steps "$IPPO_STEPS" --mappo.num-envs 64 --mappo.num-minibatches 8 \
        --eval-every 500000 --eval-episodes 20
    step "$scenario" mappo_from_bc "$dir/mappo_from_bc.pt" -- \
        $PY -m train mappo --scenario "$scenario" --no-progress --init-from "$dir/bc.pt" \
        --out "$dir/mappo_from_bc.pt" --curves "$dir/curves_from_bc_$scenario" \
        --mappo.total-robot-steps "$MAPPO_FROM_BC_STEPS" --mappo.num-envs 64 \
        --mappo.num-minibatches 8 "${FROM_BC[@]}" --eval-every 250000 --eval-episodes 20
    if [ -x "$RLLIB_PY" ]; then
        step "$scenario" rllib_ppo "$dir/rllib_ppo" -- \
            $RLLIB_PY -m train rllib_ppo "${common[@]}" --iterations 25 --out "$dir/rllib_ppo"
    fi
done

if [ "${BENCHMARK:-1}" = 0 ]; then
    exit 0
fi
POLICIES="nmpfc,apf,bc=$OUT/{scenario}/bc.pt,dagger=$OUT/{scenario}/dagger.pt,ppo=$OUT/{scenario}/ppo.pt,ppo_from_bc=$OUT/{scenario}/ppo_from_bc.pt,mappo=$OUT/{scenario}/mappo.pt,ippo=$OUT/{scenario}/ippo.pt,mappo_from_bc=$OUT/{scenario}/mappo_from_bc.pt"
BENCH_PY=$PY
TRUST=""
if [ -x "$RLLIB_PY" ]; then
    POLICIES="$POLICIES,rllib_ppo=$OUT/{scenario}/rllib_ppo"
    BENCH_PY=$RLLIB_PY
    # RLlib checkpoints are pickles; these ones were written by this script.
    TRUST="--trust-pickle"
fi
step all benchmark "$OUT/benchmark/benchmark.json" -- \
    $BENCH_PY -m train benchmark --scenarios "${SCENARIOS// /,}" --episodes "$EPISODES" \
    --policies "$POLICIES" --out "$OUT/benchmark" --no-progress $TRUST ${BENCHMARK_OPTIONS:-}
cat "$OUT/budget.tsv"
