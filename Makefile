# Set-up from nothing: `make test` and `make demo` create .venv, install the CPU build of torch
# first (so the resolver never pulls a multi-GB CUDA build), then the package with its dev extras;
# --no-compile: Python byte-compiles the modules it imports when it imports them, instead of pip
# compiling every module of torch and the rest at install (about 30 s of torch's install alone)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
TORCH  := torch==2.13.0

.PHONY: venv test demo lint bench paper render-png slew-safe slew-safe-train slew-safe-eval slew-safe-eval-plain \
	slew-safe-eval-filter slew-safe-shifted slew-safe-shifted-filter slew-safe-soft slew-safe-soft-train \
	slew-safe-soft-eval slew-safe-robust slew-safe-robust-train slew-safe-robust-eval slew-safe-soft-hold-eval \
	slew-safe-hold slew-safe-hold-train slew-safe-hold-eval slew-safe-residual slew-safe-residual-train \
	slew-safe-residual-eval slew-safe-tested slew-safe-tested-train slew-safe-tested-eval slew-safe-default \
	slew-safe-default-train slew-safe-default-eval slew-safe-sway slew-safe-sway-eval sway clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install --no-compile "$(TORCH)"
	$(PY) -m pip install --no-compile -e ".[dev]"
	touch $(STAMP)

# the suite in TEST_JOBS pytest-xdist workers, each test file in one worker (its module fixtures
# built once), after tools/compile_kernels.py has filled numba's cache in two processes (on a fresh
# clone the kernels' first compile is minutes of CPU; a failure there is left to the tests to show)
TEST_JOBS ?= 2
test: venv
	$(VENV)/bin/ruff check .
	-$(PY) tools/compile_kernels.py
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile --durations=15

# the main job: the paper reproduction, a short version of the default training (behaviour cloning,
# then PPO for DEMO_STEPS steps; the full default is 2 M steps) and its evaluation beside the fixed
# profiles, and the safety-critical SlewSafe task: short trainings of its manoeuvre-level config
# (DEMO_MANOEUVRES of the 20,480 manoeuvres) and of the closed-loop rate recipe with the safety filter
# (DEMO_RATE_STEPS of its 500 k steps), evaluated beside the baselines and both optimal-control
# references (results/ holds only generated files; each demo run starts it afresh)
DEMO_STEPS ?= 300000
DEMO_MANOEUVRES ?= 4096
DEMO_RATE_STEPS ?= 200000
demo: venv
	rm -rf results/paper results/demo
	$(PY) -m crane_env.paper --out results/paper
	$(PY) train.py --env TruckCrane/Slew-v0 --algo ppo --timesteps $(DEMO_STEPS) --seed 0 --out results/demo/run
	$(PY) evaluate.py --env TruckCrane/Slew-v0 --policy paper --policy max-rate --policy shaped \
	    --policy feedback --policy results/demo/run --policy results/demo/run@pretrained \
	    --episodes 20 --seed 1000 --out results/demo/eval
	$(PY) train.py --env TruckCrane/SlewSafeManoeuvre-v0 --algo sac --timesteps $(DEMO_MANOEUVRES) --seed 0 \
	    --out results/demo/slew_safe_run
	$(PY) train.py --env TruckCrane/SlewSafe-v0 --algo ppo --config agents/hyperparams/filtered/ppo.yml \
	    --timesteps $(DEMO_RATE_STEPS) $(FILTERED_SCHEDULE) --seed 0 --out results/demo/slew_safe_rate
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 --policy results/demo/slew_safe_run \
	    --policy results/demo/slew_safe_rate+filter --policy results/demo/slew_safe_rate --policy max-rate \
	    --policy bring-in --policy lmi --policy feedback --policy feedback+filter --policy oracle \
	    --policy oracle-free --filter "$(FILTER_SPEC)" --episodes 20 --seed 1000 --out results/demo/slew_safe
	@echo "reports: results/paper/report.md results/demo/eval/report.md results/demo/slew_safe/report.md"

# SlewSafe's benchmark (docs/training.md, "SlewSafe-v0"): the manoeuvre-level SAC, the step-level PPO
# with the deployable safety filter in the loop and the step-level PPO-Lagrangian without it, three
# training seeds each, evaluated on the 100 test episodes (seeds 1000-1099) beside the baselines and both oracles, without and with the filter, then
# under the shifted conditions (every learner and two baselines without the filter; the rate policies
# and lmi with it, the filter's costly certification on the controllers it is built for);
# tools/slew_safe_tables.py writes the tables (results/slew_safe/tables.md)
SLEW_SAFE := results/slew_safe
SEEDS := 0 1 2
FILTER_SPEC := dict(variant='deployable', margin=0.02)
FILTER := "safety_filter:$(FILTER_SPEC)"
# the step-level runs' periodic evaluation: 200 validation episodes every 125 k steps (the step level's
# default is 1,000 every 100 k): with the filter certifying every command, an evaluation of 1,000
# episodes would cost as much as a third of the training; the Lagrangian runs keep the same schedule
FILTERED_SCHEDULE := --eval-episodes 200 --eval-freq 125000
# a step-level PPO recipe trained for every seed of SEEDS on the filtered schedule:
# $(call ppo_seeds,CONFIG,OUT,MORE) writes OUT_s0, OUT_s1, ...; MORE: further train.py arguments
ppo_seeds = for s in $(SEEDS); do $(PY) train.py --env TruckCrane/SlewSafe-v0 --algo ppo --seed $$s \
    --config $(1) $(3) $(FILTERED_SCHEDULE) --out $(2)_s$$s || exit 1; done
LEARNED = $(foreach s,$(SEEDS),--policy $(SLEW_SAFE)/sac_s$(s) --policy $(SLEW_SAFE)/ppo_filtered_s$(s) \
    --policy $(SLEW_SAFE)/ppo_lagrangian_s$(s))
RATE = $(foreach s,$(SEEDS),--policy $(SLEW_SAFE)/ppo_filtered_s$(s) --policy $(SLEW_SAFE)/ppo_lagrangian_s$(s))
slew-safe: slew-safe-train
	$(MAKE) slew-safe-eval

slew-safe-train: venv
	for s in $(SEEDS); do $(PY) train.py --env TruckCrane/SlewSafeManoeuvre-v0 --algo sac --seed $$s \
	    --out $(SLEW_SAFE)/sac_s$$s || exit 1; done
	$(call ppo_seeds,agents/hyperparams/filtered/ppo.yml,$(SLEW_SAFE)/ppo_filtered)
	$(call ppo_seeds,agents/hyperparams/lagrangian/ppo.yml,$(SLEW_SAFE)/ppo_lagrangian)

# the evaluations of the trained runs (independent of each other: make -j2 slew-safe-eval), then the tables
slew-safe-eval: slew-safe-eval-plain slew-safe-eval-filter slew-safe-shifted slew-safe-shifted-filter
	$(PY) tools/slew_safe_tables.py $(SLEW_SAFE)

slew-safe-eval-plain: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(LEARNED) --policy max-rate --policy bring-in --policy lmi \
	    --policy feedback --policy oracle --policy oracle-free --episodes 100 --seed 1000 --out $(SLEW_SAFE)/eval

slew-safe-eval-filter: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(LEARNED) --policy max-rate --policy bring-in --policy lmi \
	    --policy feedback --episodes 100 --seed 1000 --env-kwargs $(FILTER) --out $(SLEW_SAFE)/eval_filter

slew-safe-shifted: venv
	$(PY) tools/ood_table.py --conditions slew-safe $(LEARNED) --policy bring-in --policy lmi --episodes 100 \
	    --seed 1000 --out $(SLEW_SAFE)/shifted

slew-safe-shifted-filter: venv
	$(PY) tools/ood_table.py --conditions slew-safe $(RATE) --policy lmi --episodes 100 \
	    --seed 1000 --env-kwargs $(FILTER) --out $(SLEW_SAFE)/shifted_filter

# the filter with soft back-ups (docs/training.md, "Soft back-ups"): the closed-loop rate recipe
# (agents/hyperparams/soft/ppo.yml) trained and evaluated inside the filter that also certifies commands
# on back-ups braking at half and a quarter of the acceleration limits and tries the held rates slowed
# (SOFT_FILTER_SPEC, the config's env_kwargs), three seeds,
# on the 100 test episodes beside lmi and bring-in inside the same filter, lmi inside the default
# filter and the free-form oracle (the learned policies alone too), then under the shifted conditions;
# tools/slew_safe_tables.py writes the tables (results/slew_safe_soft/tables.md)
SLEW_SAFE_SOFT := results/slew_safe_soft
SOFT_FILTER_SPEC := dict(variant='deployable', margin=0.02, backups=(1.0, 0.5, 0.25), graded=(0.75, 0.5, 0.25))
SOFT_FILTER := "safety_filter:$(SOFT_FILTER_SPEC)"
SOFT_RATE = $(foreach s,$(SEEDS),--policy $(SLEW_SAFE_SOFT)/ppo_soft_s$(s))
slew-safe-soft: slew-safe-soft-train
	$(MAKE) slew-safe-soft-eval

slew-safe-soft-train: venv
	$(call ppo_seeds,agents/hyperparams/soft/ppo.yml,$(SLEW_SAFE_SOFT)/ppo_soft)

slew-safe-soft-eval: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(SOFT_RATE) --policy lmi --policy lmi+filter --policy oracle-free \
	    --filter "$(FILTER_SPEC)" --episodes 100 --seed 1000 --out $(SLEW_SAFE_SOFT)/eval
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(SOFT_RATE) --policy lmi --policy bring-in --episodes 100 \
	    --seed 1000 --env-kwargs $(SOFT_FILTER) --out $(SLEW_SAFE_SOFT)/eval_filter
	$(PY) tools/ood_table.py --conditions slew-safe $(SOFT_RATE) --policy lmi --episodes 100 --seed 1000 \
	    --env-kwargs $(SOFT_FILTER) --out $(SLEW_SAFE_SOFT)/shifted_filter
	$(PY) tools/slew_safe_tables.py $(SLEW_SAFE_SOFT) --filter-label "soft filter" --made-by "make slew-safe-soft"

# the noise-aware filter (docs/training.md, "Sensor noise"): the soft filter told its sensors' noise
# (std 0.05 on the stability readings), so that it fuses the deflection and force readings, estimates the
# ground by a ratio of running means, holds the crane at rest for a second to average its bearing
# estimate, corrects its model by a tenth of the innovation unless an innovation test fails, widens the
# margin by the estimate's uncertainty, and may bring the load in by retracting the telescope; the soft
# recipe (agents/hyperparams/soft/ppo.yml) trained inside it (ROBUST_FILTER replaces the config's
# filter), evaluated as slew-safe-soft, with the drives held at rest (hold) under the shifted conditions
# as the reference of what they do to a crane that does nothing (results/slew_safe_robust/tables.md)
SLEW_SAFE_ROBUST := results/slew_safe_robust
SENSORS := dict(xi=0.05, xi4=0.05, xi_rate=0.05, xi4_rate=0.05, support_force_share=0.05)
ROBUST_FILTER_SPEC := dict(variant='deployable', margin=0.02, backups=(1.0, 0.5, 0.25), graded=(0.75, 0.5, 0.25), \
    sensor_noise=$(SENSORS), observer_gain=0.1, calibration=1.0, retract=True)
ROBUST_FILTER := "safety_filter:$(ROBUST_FILTER_SPEC)"
ROBUST_RATE = $(foreach s,$(SEEDS),--policy $(SLEW_SAFE_ROBUST)/ppo_robust_s$(s))

# the soft filter with back-ups that hold the rates for 1 or 2 s before they brake (docs/training.md,
# "Back-ups that hold the rates"): the soft recipe's runs and lmi inside it on the test episodes
HOLD_FILTER_SPEC := dict(variant='deployable', margin=0.02, backups=(1.0, 0.5, 0.25), graded=(0.75, 0.5, 0.25), \
    hold=(0.0, 1.0, 2.0))
HOLD_FILTER := "safety_filter:$(HOLD_FILTER_SPEC)"
slew-safe-soft-hold-eval: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(SOFT_RATE) --policy lmi --episodes 100 --seed 1000 \
	    --env-kwargs $(HOLD_FILTER) --out $(SLEW_SAFE_SOFT)/eval_filter_hold

# the rate recipe trained inside those held back-ups and cloned from lmi-keep, lmi set to run inside a
# filter (agents/hyperparams/hold/ppo.yml; docs/training.md, "The rate recipe inside held back-ups"):
# three seeds, on the 100 test episodes alone and inside the same filter beside lmi-keep, lmi and
# bring-in, then under the shifted conditions; tools/slew_safe_tables.py writes the tables
# (results/slew_safe_hold/tables.md), the time ratios to the free-form oracle of make slew-safe-soft's
# report of the same test episodes (SLEW_SAFE_SOFT/eval; the oracle does not depend on the policies)
SLEW_SAFE_HOLD := results/slew_safe_hold
HOLD_RATE = $(foreach s,$(SEEDS),--policy $(SLEW_SAFE_HOLD)/ppo_hold_s$(s))
slew-safe-hold: slew-safe-hold-train
	$(MAKE) slew-safe-hold-eval

slew-safe-hold-train: venv
	$(call ppo_seeds,agents/hyperparams/hold/ppo.yml,$(SLEW_SAFE_HOLD)/ppo_hold)

slew-safe-hold-eval: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(HOLD_RATE) --policy lmi-keep --policy lmi --episodes 100 \
	    --seed 1000 --out $(SLEW_SAFE_HOLD)/eval
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(HOLD_RATE) --policy lmi-keep --policy lmi --policy bring-in \
	    --episodes 100 --seed 1000 --env-kwargs $(HOLD_FILTER) --out $(SLEW_SAFE_HOLD)/eval_filter
	$(PY) tools/ood_table.py --conditions slew-safe $(HOLD_RATE) --policy lmi-keep --episodes 100 --seed 1000 \
	    --env-kwargs $(HOLD_FILTER) --out $(SLEW_SAFE_HOLD)/shifted_filter
	$(PY) tools/slew_safe_tables.py $(SLEW_SAFE_HOLD) --filter-label "soft filter with held back-ups" \
	    --made-by "make slew-safe-hold" --free-oracle $(SLEW_SAFE_SOFT)/eval/evaluation.json \
	    --compare $(SLEW_SAFE_SOFT)="soft filter"

# residual policy learning (agents/hyperparams/residual/ppo.yml; docs/training.md, "A correction to
# lmi-keep"): PPO learns a correction that the environment adds to lmi-keep's commands
# (agents.residual.ResidualVecEnv), inside the soft filter with held back-ups, three seeds; evaluated
# as slew-safe-hold (results/slew_safe_residual/tables.md), its shifted rows beside the soft recipe's
# and the cloned one's
SLEW_SAFE_RESIDUAL := results/slew_safe_residual
RESIDUAL_RATE = $(foreach s,$(SEEDS),--policy $(SLEW_SAFE_RESIDUAL)/ppo_residual_s$(s))
slew-safe-residual: slew-safe-residual-train
	$(MAKE) slew-safe-residual-eval

slew-safe-residual-train: venv
	$(call ppo_seeds,agents/hyperparams/residual/ppo.yml,$(SLEW_SAFE_RESIDUAL)/ppo_residual)

slew-safe-residual-eval: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(RESIDUAL_RATE) --policy lmi-keep --episodes 100 --seed 1000 \
	    --out $(SLEW_SAFE_RESIDUAL)/eval
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(RESIDUAL_RATE) --policy lmi-keep --policy lmi --episodes 100 \
	    --seed 1000 --env-kwargs $(HOLD_FILTER) --out $(SLEW_SAFE_RESIDUAL)/eval_filter
	$(PY) tools/ood_table.py --conditions slew-safe $(RESIDUAL_RATE) --policy lmi-keep --episodes 100 --seed 1000 \
	    --env-kwargs $(HOLD_FILTER) --out $(SLEW_SAFE_RESIDUAL)/shifted_filter
	$(PY) tools/slew_safe_tables.py $(SLEW_SAFE_RESIDUAL) --filter-label "soft filter with held back-ups" \
	    --made-by "make slew-safe-residual" --free-oracle $(SLEW_SAFE_SOFT)/eval/evaluation.json \
	    --compare $(SLEW_SAFE_SOFT)="soft filter" --compare $(SLEW_SAFE_HOLD)="held back-ups, cloned"

# the self-testing filter (docs/training.md, "A filter that tests its sensors at rest"): the held
# back-ups, the telescope's retraction among the recoveries, and the noise-aware estimator built for the
# datasheet's noise (std 0.05 on the stability readings), which it applies only where the rates read at
# rest show that noise (noise_test); the residual recipe on lmi-pass inside it
# (agents/hyperparams/tested/ppo.yml), three seeds, evaluated as slew-safe-residual, with lmi-pass and
# lmi-keep inside the same filter (results/slew_safe_tested/tables.md), its shifted rows beside the
# residual recipe's in the soft filter with held back-ups
SLEW_SAFE_TESTED := results/slew_safe_tested
TESTED_FILTER_SPEC := dict(variant='deployable', margin=0.02, backups=(1.0, 0.5, 0.25), graded=(0.75, 0.5, 0.25), \
    hold=(0.0, 1.0, 2.0), retract=True, sensor_noise=$(SENSORS), observer_gain=0.1, calibration=1.0, noise_test=True)
TESTED_FILTER := "safety_filter:$(TESTED_FILTER_SPEC)"
TESTED_RATE = $(foreach s,$(SEEDS),--policy $(SLEW_SAFE_TESTED)/ppo_tested_s$(s))
slew-safe-tested: slew-safe-tested-train
	$(MAKE) slew-safe-tested-eval

slew-safe-tested-train: venv
	$(call ppo_seeds,agents/hyperparams/tested/ppo.yml,$(SLEW_SAFE_TESTED)/ppo_tested)

slew-safe-tested-eval: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(TESTED_RATE) --policy lmi-pass --episodes 100 --seed 1000 \
	    --out $(SLEW_SAFE_TESTED)/eval
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(TESTED_RATE) --policy lmi-pass --policy lmi-keep --episodes 100 \
	    --seed 1000 --env-kwargs $(TESTED_FILTER) --out $(SLEW_SAFE_TESTED)/eval_filter
	$(PY) tools/ood_table.py --conditions slew-safe $(TESTED_RATE) --policy lmi-pass --policy lmi-keep --episodes 100 \
	    --seed 1000 --env-kwargs $(TESTED_FILTER) --out $(SLEW_SAFE_TESTED)/shifted_filter
	$(PY) tools/yield_bound.py --episodes 100 --seed 1000 --out $(SLEW_SAFE_TESTED)/yield_bound
	$(PY) tools/slew_safe_tables.py $(SLEW_SAFE_TESTED) --filter-label "self-testing filter" \
	    --made-by "make slew-safe-tested" --free-oracle $(SLEW_SAFE_SOFT)/eval/evaluation.json \
	    --compare $(SLEW_SAFE_RESIDUAL)="on lmi-keep, held back-ups"

# SlewSafe's default step-level config (docs/training.md, "The default step-level config"): ppo.yml's
# TruckCrane/SlewSafe-v0 entry, PPO-Lagrangian from scratch on 256 cranes with no filter, trained with
# train.py's defaults for every seed of SEEDS, evaluated on the 100 test episodes beside lmi, bring-in and
# the family oracle, alone and inside the self-testing filter (beside lmi-pass), then under the shifted
# conditions without the filter; tools/slew_safe_tables.py writes the tables (results/slew_safe_default/tables.md)
SLEW_SAFE_DEFAULT := results/slew_safe_default
DEFAULT_RATE = $(foreach s,$(SEEDS),--policy $(SLEW_SAFE_DEFAULT)/ppo_default_s$(s))
slew-safe-default: slew-safe-default-train
	$(MAKE) slew-safe-default-eval

slew-safe-default-train: venv
	for s in $(SEEDS); do $(PY) train.py --env TruckCrane/SlewSafe-v0 --algo ppo --seed $$s \
	    --out $(SLEW_SAFE_DEFAULT)/ppo_default_s$$s || exit 1; done

slew-safe-default-eval: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(DEFAULT_RATE) --policy lmi --policy bring-in --policy oracle \
	    --episodes 100 --seed 1000 --out $(SLEW_SAFE_DEFAULT)/eval
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(DEFAULT_RATE) --policy lmi-pass --episodes 100 --seed 1000 \
	    --env-kwargs $(TESTED_FILTER) --out $(SLEW_SAFE_DEFAULT)/eval_filter
	$(PY) tools/ood_table.py --conditions slew-safe $(DEFAULT_RATE) --policy lmi --episodes 100 --seed 1000 \
	    --out $(SLEW_SAFE_DEFAULT)/shifted
	$(PY) tools/slew_safe_tables.py $(SLEW_SAFE_DEFAULT) --filter-label "self-testing filter" \
	    --made-by "make slew-safe-default"

# SlewSafe with the load swinging on its rope (load_sway; docs/training.md, "The load on its rope"): the
# manoeuvre-level SAC recipe and the two closed-loop rate recipes retrained with it (one seed each: the
# soft-filter recipe with 32,768 PPO steps instead of 500,000 and one evaluation of 100 episodes, since
# the seven-DOF filter steps about ten times slower at full slew, benchmarks/bench_filter.py), the
# baselines and the family oracle on the test episodes, with the load on its rope and on the hook, and
# the learned rate policies, lmi and bring-in inside the soft filter
SLEW_SAFE_SWAY ?= results/slew_safe_sway
SWAY_POLICIES := --policy bring-in --policy lmi --policy max-rate --policy feedback --policy shaped --policy oracle
SWAY_RATE := --policy $(SLEW_SAFE_SWAY)/ppo_lagrangian_s0 --policy $(SLEW_SAFE_SWAY)/ppo_soft_s0
slew-safe-sway: venv
	$(PY) train.py --env TruckCrane/SlewSafeManoeuvre-v0 --algo sac --seed 0 --env-kwargs load_sway:True \
	    --out $(SLEW_SAFE_SWAY)/sac_s0
	$(PY) train.py --env TruckCrane/SlewSafe-v0 --algo ppo --seed 0 --config agents/hyperparams/lagrangian/ppo.yml \
	    $(FILTERED_SCHEDULE) --env-kwargs conditional_stability_cost:0.0 load_sway:True \
	    --out $(SLEW_SAFE_SWAY)/ppo_lagrangian_s0
	$(PY) train.py --env TruckCrane/SlewSafe-v0 --algo ppo --seed 0 --config agents/hyperparams/soft/ppo.yml \
	    --timesteps 32768 --eval-episodes 100 --eval-freq 32768 --env-kwargs $(SOFT_FILTER) load_sway:True \
	    --out $(SLEW_SAFE_SWAY)/ppo_soft_s0
	$(MAKE) slew-safe-sway-eval

slew-safe-sway-eval: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 --policy $(SLEW_SAFE_SWAY)/sac_s0 $(SWAY_POLICIES) --policy oracle-free \
	    --episodes 100 --seed 1000 --env-kwargs load_sway:True --out $(SLEW_SAFE_SWAY)/eval
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(SWAY_POLICIES) --episodes 100 --seed 1000 \
	    --out $(SLEW_SAFE_SWAY)/eval_hook
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(SWAY_RATE) --episodes 100 --seed 1000 \
	    --env-kwargs load_sway:True --out $(SLEW_SAFE_SWAY)/eval_rate
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 --policy $(SLEW_SAFE_SWAY)/ppo_lagrangian_s0 --policy lmi \
	    --policy bring-in --episodes 100 --seed 1000 --env-kwargs load_sway:True $(SOFT_FILTER) \
	    --out $(SLEW_SAFE_SWAY)/eval_filter
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 --policy $(SLEW_SAFE_SWAY)/ppo_soft_s0 --episodes 100 \
	    --seed 1000 --env-kwargs load_sway:True $(SOFT_FILTER) --out $(SLEW_SAFE_SWAY)/eval_filter_soft

slew-safe-robust: slew-safe-robust-train
	$(MAKE) slew-safe-robust-eval

slew-safe-robust-train: venv
	$(call ppo_seeds,agents/hyperparams/soft/ppo.yml,$(SLEW_SAFE_ROBUST)/ppo_robust,--env-kwargs $(ROBUST_FILTER))

slew-safe-robust-eval: venv
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(ROBUST_RATE) --policy lmi --policy lmi+filter --policy oracle-free \
	    --filter "$(FILTER_SPEC)" --episodes 100 --seed 1000 --out $(SLEW_SAFE_ROBUST)/eval
	$(PY) evaluate.py --env TruckCrane/SlewSafe-v0 $(ROBUST_RATE) --policy lmi --policy bring-in --episodes 100 \
	    --seed 1000 --env-kwargs $(ROBUST_FILTER) --out $(SLEW_SAFE_ROBUST)/eval_filter
	$(PY) tools/ood_table.py --conditions slew-safe --policy hold --episodes 100 --seed 1000 \
	    --out $(SLEW_SAFE_ROBUST)/shifted
	$(PY) tools/ood_table.py --conditions slew-safe $(ROBUST_RATE) --policy lmi --episodes 100 \
	    --seed 1000 --env-kwargs $(ROBUST_FILTER) --out $(SLEW_SAFE_ROBUST)/shifted_filter
	$(PY) tools/slew_safe_tables.py $(SLEW_SAFE_ROBUST) --filter-label "noise-aware filter" \
	    --made-by "make slew-safe-robust" \
	    $(if $(wildcard $(SLEW_SAFE_SOFT)/shifted_filter/ood.json),--compare "$(SLEW_SAFE_SOFT)=soft filter")

paper: venv
	$(PY) -m crane_env.paper --out results/paper

# the seven-DOF crane's checks and the slews with the load on its rope (docs/model.md, section 14):
# results/sway/sway.json (with the host and the date), sway.md and docs/img/sway_bearing.png
sway: venv
	$(PY) tools/sway_report.py

# the speed table: BENCH_RUNS runs of each benchmark (each with its own repeats and same-process
# anchors), interleaved, appended to benchmarks/results/*.json with the host and date, then the
# table rendered into README.md and benchmarks/results/README.md (benchmarks/README.md)
BENCH_RUNS ?= 3
bench: venv
	$(PY) benchmarks/run_all.py --runs $(BENCH_RUNS)
	$(PY) benchmarks/speed_table.py

# the README's frame of a lifted support (tools/render_lifted.py: a seeded max-rate episode)
render-png: venv
	$(PY) tools/render_lifted.py --out docs/img/render_lifted.png

lint: venv
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) results
