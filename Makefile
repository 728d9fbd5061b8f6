# flexarm — top-level commands. Every target that starts processes sources
# ros2_ws/activate, which keeps DDS on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
# and sets the project's ROS_DOMAIN_ID.
SHELL := /bin/bash
.SHELLFLAGS := -e -o pipefail -c
ACT := source ros2_ws/activate
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= 42
OUT ?= out
TEST_DIRS := flexarm_sim/test flexarm_estimator/test flexarm_controller/test ros2_ws/tools/test tests
PYTEST_ARGS ?=
# The pure-core tests (no rclpy node in the process): model, filter, detectors, controller.
CORE_TESTS := $(wildcard flexarm_sim/test/test_core_*.py) flexarm_estimator/test flexarm_controller/test \
	--ignore=flexarm_estimator/test/test_ukf_node.py --ignore=flexarm_controller/test/test_smc_node.py

.PHONY: setup demo test test-blas lint format bench bench-campaign bench-false-alarms clean distclean

setup:            ## venv + pinned deps + CMake fix + colcon build (idempotent)
	bash scripts/setup.sh

demo: setup       ## the main job: paper collision scenario, recorded and plotted
	$(ACT) && flexarm launch ros2_ws/config/scenarios/paper_collision.yaml --record $(OUT)/paper_collision --overwrite
	$(ACT) && flexarm plot $(OUT)/paper_collision --out $(OUT)/paper_collision/plots
	@echo "pictures: $(OUT)/paper_collision/plots/ (fig5_tracking.png, fig6_detection.png, fig7_suspend.png, summary.json)"

test: setup       ## lint + the whole test suite
	$(ACT) && ruff check . && ruff format --check .
	$(ACT) && python -m pytest $(TEST_DIRS) $(PYTEST_ARGS)

# BLAS_KERNEL=NAME picks the kernel; by default one other than the kernel the suite ran under
# (which a machine's own OPENBLAS_CORETYPE may have forced: this CI machine exports Haswell).
test-blas: setup  ## the pure-core tests again under another OpenBLAS kernel (CI runs it)
	$(ACT) && kernel=$${BLAS_KERNEL:-$$(python scripts/blas_kernel.py --other)} && \
	  echo "[test-blas] the suite ran under $$(python scripts/blas_kernel.py), testing under $$kernel" && \
	  OPENBLAS_CORETYPE=$$kernel python -m pytest $(CORE_TESTS) $(PYTEST_ARGS)

lint: setup
	$(ACT) && ruff check . && ruff format --check .

format: setup
	$(ACT) && ruff format . && ruff check --fix .

bench: setup      ## benchmarks: print figures (no pass/fail)
	$(ACT) && python bench/run_all.py

bench-campaign: setup  ## 1000 calibrated mismatch runs on the embedded Dask cluster (~15 min)
	$(ACT) && python bench/bench_campaign.py

bench-false-alarms: setup  ## 3.7 h of collision-free mismatch runs: each detector's false-alarm rate, 95 % interval (~30 min)
	$(ACT) && python bench/bench_false_alarms.py

clean:
	rm -rf $(OUT) ros2_ws/build ros2_ws/install ros2_ws/log

distclean: clean
	rm -rf .venv
