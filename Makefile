# The two commands a fresh clone needs: `make demo` (set up and run the demo) and `make test`.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow fuzz lint bench docs schema pictures slip-data slip-weights slip-report \
  slip-transfer campaigns campaign-1000 clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# the paper's task, autonomously: the tick-by-tick tree, the detected blocks, the slip, the
# corrective action and the outcome; the run log and the Fig. 9 plot land in runs/demo/
demo: $(STAMP)
	$(BIN)/bt-assembly run trees/assembly.yaml --seed 1 --log runs/demo/assembly.jsonl \
	  --plot runs/demo/fig9.png

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

# the long property-based fuzz runs: 10,000 inputs each for the tree loader, the command line,
# the slip detectors' weights and the vision weights
fuzz: $(STAMP)
	$(BIN)/python -m pytest -m slow -k ten_thousand -rP tests/test_loader_fuzz.py \
	  tests/test_cli_fuzz.py tests/test_weights_fuzz_slip.py tests/test_weights_fuzz_vision.py

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports --no-cache --no-logo

bench: $(STAMP)
	$(BIN)/python bench/bench_tree.py
	$(BIN)/python bench/bench_world.py
	$(BIN)/python bench/bench_task.py
	$(BIN)/python bench/bench_vision.py
	$(BIN)/python bench/bench_slip_stream.py
	$(BIN)/python bench/bench_slip_guard.py
	$(BIN)/python bench/bench_slip_domains.py
	$(BIN)/python bench/bench_viewer.py

docs: $(STAMP)
	$(BIN)/python -m bt_assembly.tree.reference README.md

schema: $(STAMP)
	$(BIN)/bt-assembly --plugins builtin schema --out bt_assembly/bt-assembly.schema.json

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache

pictures: $(STAMP)
	$(BIN)/bt-assembly scene render assembly --seed 3 --camera overview --out docs/overview.png
	$(BIN)/bt-assembly scene render assembly --seed 3 --camera wrist --out docs/wrist.png
	$(BIN)/python bench/rig_plot.py
	$(BIN)/bt-assembly scene record --out docs/scripted_task.gif
	$(BIN)/bt-assembly run trees/assembly.yaml --seed 1 --quiet --log runs/demo/assembly.jsonl
	$(BIN)/python -m bt_assembly.viewer.screenshot runs/demo/assembly.jsonl docs/viewer.png

SLIP_WEIGHTS := bt_assembly/slip/weights
SLIP_DETECTORS := heuristic svm random_forest rnn cnn lstm
# the grasp-model domains of the slip zoo (bt_assembly/slip_study/domains)
SLIP_DOMAINS := load_ramp bursts vibration disturbed_hold

# the task set is made again when the one in data/task is of an older format than /2 (no
# pre-push samples)
slip-data: $(STAMP)
	$(BIN)/bt-assembly slip generate rig --out data/rig --seed 0 --overwrite
	$(BIN)/bt-assembly slip generate xarm --out data/xarm --seed 0
	grep -qs 'bt-assembly-task-slip/2' data/task/manifest.json || \
	  $(BIN)/bt-assembly slip generate task --out data/task --seed 10000 --episodes 100 --tugs
	for d in $(SLIP_DOMAINS); do \
	  $(BIN)/bt-assembly slip generate $$d --out data/$$d --seed 0 || exit 1; \
	done

# the shipped weights, Model 1 (force input, rel-motion(10)): NAME.* trained on the rig set's
# training split (split by condition; the plugins' default); NAME_task.* (what
# trees/assembly*.yaml choose) on 75 % of the task set's episodes (gentle and firm pushes, half
# of them tugged, each with the 2 s of settled grasp before it) with rel-motion(5) tags, which
# mark the short slips a tug or a re-sticking grasp makes; each evaluated on what it was not
# trained on
slip-weights: slip-data
	for d in $(SLIP_DETECTORS); do \
	  suffix=pt; case $$d in heuristic|svm) suffix=json;; random_forest) suffix=npz;; esac; \
	  $(BIN)/bt-assembly slip train --detector $$d --data data/rig --experimental data/xarm \
	    --epochs 10 --seed 0 --out $(SLIP_WEIGHTS)/$$d.$$suffix || exit 1; \
	  $(BIN)/bt-assembly slip train --detector $$d --train-on task --data data/task \
	    --tagging rel_motion_5 --experimental data/xarm --epochs 20 --seed 0 \
	    --out $(SLIP_WEIGHTS)/$${d}_task.$$suffix \
	    || exit 1; \
	done
	# the guard's second member in trees/assembly.yaml: the LSTM on the force gradient
	$(BIN)/bt-assembly slip train --detector lstm --train-on task --data data/task \
	  --tagging rel_motion_5 --input gradient --experimental data/xarm --epochs 20 --seed 0 \
	  --out $(SLIP_WEIGHTS)/lstm_task_gradient.pt
	# the grasp-normalized CNN trained on every domain of the zoo (weights: "shipped:zoo")
	$(BIN)/bt-assembly slip train-zoo --config grasp_cnn --data data --seed 0 \
	  --out $(SLIP_WEIGHTS)/cnn_zoo.pt

slip-report: slip-data
	$(BIN)/bt-assembly slip report --rig data/rig --experimental data/xarm --out reports/slip

# the leave-one-domain-out event scores of every configuration and the shipped trees' guards
# on every domain: reports/slip/transfer.md
slip-transfer: slip-data
	$(BIN)/bt-assembly slip transfer --data data --out reports/slip --max-traces 200 \
	  --windows 10000 --epochs 3

# the 100-episode campaigns of the README's task tables (the shipped tree, the paper's guard, the
# two baselines; the shipped tree and the baselines again in the wide world): summaries and
# per-episode records in reports/campaigns/, and what the wide campaign's failures drew
campaigns: $(STAMP)
	for t in assembly assembly_paper assembly_no_guard assembly_firm; do \
	  $(BIN)/bt-assembly eval trees/$$t.yaml --episodes 100 --seed 0 --workers 2 \
	    --out reports/campaigns/$$t --quiet || exit 1; \
	done
	for t in assembly assembly_no_guard assembly_firm; do \
	  $(BIN)/bt-assembly eval trees/$$t.yaml --episodes 100 --seed 0 --workers 2 \
	    --randomization wide --out reports/campaigns/$${t}_wide --quiet || exit 1; \
	done
	$(BIN)/python bench/wide_draws.py reports/campaigns/assembly_wide

# the shipped tree at 1,000 episodes, in the nominal and the wide world (about 50 min each on 2
# cores; seeds 0-99 are the 100-episode campaigns, so a copy of their records is resumed from)
campaign-1000: $(STAMP)
	mkdir -p reports/campaigns/assembly_1000 reports/campaigns/assembly_wide_1000
	test -s reports/campaigns/assembly_1000/episodes.jsonl || \
	  cp reports/campaigns/assembly/episodes.jsonl reports/campaigns/assembly_1000/
	test -s reports/campaigns/assembly_wide_1000/episodes.jsonl || \
	  cp reports/campaigns/assembly_wide/episodes.jsonl reports/campaigns/assembly_wide_1000/
	$(BIN)/bt-assembly eval trees/assembly.yaml --episodes 1000 --seed 0 --workers 2 \
	  --out reports/campaigns/assembly_1000 --quiet
	$(BIN)/bt-assembly eval trees/assembly.yaml --episodes 1000 --seed 0 --workers 2 \
	  --randomization wide --out reports/campaigns/assembly_wide_1000 --quiet
	$(BIN)/python bench/wide_draws.py reports/campaigns/assembly_wide_1000
