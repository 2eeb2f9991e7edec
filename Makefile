# exo_gym: `make run` (quick leaderboard) and `make test` bootstrap .venv themselves.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
QUICK_OUT ?= scratch/quick
# Every controller (pftc and aftc: the tuned variant, and aftc[paper], pftc[paper]) and every
# committed RL agent; an agent recipe (baselines/agents/<recipe>/seed<k>/) as one policy, which
# the leaderboard expands into its seeds and summarises over them.
RECIPES := $(foreach a,$(sort $(wildcard baselines/agents/*/seed0/agent.json)),--policy \
	sb3:$(patsubst %/,%,$(dir $(patsubst %/,%,$(dir $(a))))))
POLICIES := --policy ctc --policy smc --policy smc_oracle --policy pftc --policy pftc_oracle \
	--policy aftc --policy aftc_oracle --policy 'pftc?variant=paper' --policy 'aftc?variant=paper' \
	$(foreach a,$(sort $(wildcard baselines/agents/*/agent.json)),--policy sb3:$(patsubst %/,%,$(dir $(a)))) \
	$(RECIPES)

# The oracles told the true effectiveness of a lost actuator instead of its lost torque (in the
# full leaderboards, not in the quick one).
EFFECTIVENESS_ORACLES := $(foreach o,smc_oracle pftc_oracle aftc_oracle,--policy '$(o)?oracle_model=effectiveness')

.PHONY: run test test-slow lint leaderboard leaderboard-contact cohorts perf wheel-check clean \
	tune-all tune-estimate rl rl-estimate rl-status rl-study

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt torch==2.13.0
	$(PY) -m pip install -q -c constraints.txt -e ".[dev,rl,cluster]"
	touch $(STAMP)

run: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/exo-gym leaderboard --suite paper --seeds 2 --duration 4 $(POLICIES) --out $(QUICK_OUT)

test: $(STAMP)
	MUJOCO_GL=egl $(PY) -m pytest -q -n 2

test-slow: $(STAMP)
	MUJOCO_GL=egl $(PY) -m pytest -q -n 2 -m slow

lint: $(STAMP)
	$(VENV)/bin/ruff check exo_gym tests baselines
	$(VENV)/bin/mypy exo_gym

leaderboard: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/exo-gym leaderboard --suite paper --seeds 20 $(POLICIES) $(EFFECTIVENESS_ORACLES) \
	  --section results/contact --out results --force
	$(VENV)/bin/exo-gym claims --store results

# The contact ground: model-based controllers only (the RL agents were trained on ExoFault-v0),
# each with the set it starts from on this ground (envs/params/contact, tuned there with the same
# budget for each), its code defaults and its set tuned on ExoFault-v0 (name[pinned]); then the
# posture holds, the double-support figure and the claims table.
CONTACT_POLICIES := --policy ctc --policy smc --policy smc_oracle --policy pftc \
	--policy pftc_oracle --policy aftc --policy aftc_oracle \
	$(EFFECTIVENESS_ORACLES) \
	--policy 'ctc?params_path=false' --policy 'smc?params_path=false' \
	--policy 'pftc?params_path=false' --policy 'aftc?params_path=false' \
	--policy 'ctc?params_path="envs/params/ctc.yaml"' \
	--policy 'smc?params_path="envs/params/smc.yaml"' \
	--policy 'pftc?params_path="envs/params/pftc.yaml"' \
	--policy 'aftc?params_path="envs/params/aftc.yaml"'
leaderboard-contact: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/exo-gym leaderboard --suite contact --env-id ExoFaultContact-v0 \
	  --duration 20 --seeds 5 $(CONTACT_POLICIES) --out results/contact --force
	$(VENV)/bin/python -m exo_gym.benchmark.holds --out results/contact/holds.md --no-progress
	MUJOCO_GL=egl $(VENV)/bin/python -m exo_gym.benchmark.support_figure --out results/contact/figures/double_support.png
	$(VENV)/bin/exo-gym claims --store results/contact

# One leaderboard per cohort of wearers and results/cohorts.md (docs/cohorts.md): the
# controllers of the paper suite on every feasible wearer of each cohort and on the default wearer.
COHORT_POLICIES := --policy ctc --policy smc --policy smc_oracle --policy pftc --policy pftc_oracle \
	--policy aftc --policy aftc_oracle
cohorts: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/exo-gym leaderboard --suite paper --seeds 3 $(COHORT_POLICIES) \
	  --cohort adults --cohort small --cohort large --workers 2 --out results --force

# The fair tuning plan (exo_gym/tuning/plan.py, docs/controllers.md "Fair tuning"): ctc, smc,
# pftc[paper], pftc[tuned], aftc[paper], aftc[tuned], each with harmony search, CMA-ES and TPE,
# study seeds 0 1 2, 300 trials per study, on the tune suite. It prints its wall-time estimate
# (measured trial times), then runs in the background (log: $(TUNE_OUT)/tune-all.log); the Optuna
# storage $(TUNE_OUT)/tuning.db is the record, so `make tune-all` again resumes where it stopped.
# At the end it writes the best sets (envs/params, with recalibrated AFTC thresholds) and
# results/tuning.md.
# The budget is the same for every controller whatever it is set to; that of the committed
# sets is in results/tuning.md (TUNE_TRIALS=100 TUNE_SEEDS=0 TUNE_SAMPLERS=harmony).
TUNE_OUT ?= runs/tuning-fair
TUNE_TRIALS ?= 300
TUNE_SEEDS ?= 0 1 2
TUNE_SAMPLERS ?= harmony cmaes tpe
TUNE_ALL := --out $(TUNE_OUT) --trials $(TUNE_TRIALS) --seeds $(TUNE_SEEDS) \
	--samplers $(TUNE_SAMPLERS) --params-dir envs/params --report results/tuning.md
tune-estimate: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/exo-gym tune-all $(TUNE_ALL) --estimate

tune-all: tune-estimate
	MUJOCO_GL=egl nohup $(VENV)/bin/exo-gym tune-all $(TUNE_ALL) --no-estimate \
	  >> $(TUNE_OUT)/tune-all.log 2>&1 &
	@echo "tune-all runs in the background: tail -f $(TUNE_OUT)/tune-all.log (rerun to resume)"

# The RL programme (exo_gym/rl/plan.py, docs/rl.md): pure PPO and pure SAC, residual PPO over
# the SMC, PFTC and AFTC, and PPO with the AFTC's fault estimate in its observation (its
# comparison: pure PPO), 3 training seeds each, on the vector env; each run's budget is 5 M env
# steps, or less once its evaluation curve plateaus. rl-estimate measures every recipe now and
# prints the wall time of each run left; rl prints it, then trains in the background (log:
# $(RL_OUT)/rl.log, state: $(RL_OUT)/plan.json; `make rl` again resumes) and exports each agent
# to baselines/agents/<recipe>/seed<k>/, with the recipe's learning curves over seeds.
# rl-study (before rl): the Optuna study whose best set the programme's PPO recipes take
# (baselines/hyperparams/study/ppo.yml; RL_STUDY_ALGO=sac for SAC's), in the background
# (log: $(RL_OUT)/study.log; rerun to resume).
RL_OUT ?= baselines/runs
RL_JOBS ?= 2
RL_STUDY_ALGO ?= ppo
rl-estimate: $(STAMP)
	MUJOCO_GL=egl $(PY) -m exo_gym.rl.plan estimate --jobs $(RL_JOBS) --runs-dir $(RL_OUT)

rl: rl-estimate
	mkdir -p $(RL_OUT)
	MUJOCO_GL=egl nohup $(PY) -m exo_gym.rl.plan run --no-estimate --jobs $(RL_JOBS) \
	  --runs-dir $(RL_OUT) >> $(RL_OUT)/rl.log 2>&1 &
	@echo "the RL programme runs in the background: tail -f $(RL_OUT)/rl.log (make rl-status; rerun to resume)"

rl-status: $(STAMP)
	$(PY) -m exo_gym.rl.plan status --runs-dir $(RL_OUT)

rl-study: $(STAMP)
	mkdir -p $(RL_OUT)
	MUJOCO_GL=egl nohup $(PY) baselines/study.py --algo $(RL_STUDY_ALGO) --trials 20 \
	  --trial-env-steps 300000 --no-progress >> $(RL_OUT)/study.log 2>&1 &
	@echo "the study runs in the background: tail -f $(RL_OUT)/study.log (rerun to resume)"

perf: $(STAMP)
	MUJOCO_GL=egl $(VENV)/bin/exo-gym perf --out results --repeats 3 --episodes 32 --episode-s 4

clean:
	rm -rf build dist *.egg-info scratch

# The results site (results/site/, from results/ and results/contact/), then its screenshot
# (results/site/preview.png) taken by the browser test in Debian's chromium.
.PHONY: site
site: $(STAMP)
	$(VENV)/bin/exo-gym site --from results --out results/site
	EXO_GYM_WRITE_PREVIEW=1 MUJOCO_GL=egl $(PY) -m pytest -q -rs -p no:xdist tests/test_site.py -k committed_site_preview
