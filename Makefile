# The README's two commands: `make run` (setup, then the main job) and `make test` (setup, then
# ctest and pytest). Setup installs only what is missing and reuses a current .venv.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BUILD := build/cmake
APT_PACKAGES := cmake ninja-build g++ clang clang-format libeigen3-dev libgtest-dev python3-dev python3-venv
SANITIZE_BUILD := build/sanitize
FUZZ_BUILD := build/fuzz
FUZZ_TARGETS := fuzz_config fuzz_env fuzz_belief fuzz_baselines
FUZZ_RUNS ?= 50000
SHARED_BUILD := build/shared
PACKAGE_PREFIX := build/prefix
SOURCES := $(shell find cpp python -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.py' -o -name '*.pyi' -o -name '*.json' \) 2>/dev/null)

.PHONY: run test setup system-deps lint ctest ctest-sanitize fuzz cpp-package pytest bench clean

# After the pipeline, every baseline and the learner it trained on the robustness grid, whose
# plume section adds the puff plume and a movie world: no_walls's puff plume recorded by
# `plumeseek movie` for 2,000 steps and replayed from a start frame each episode picks.
ROBUSTNESS_POLICIES := random greedy infotaxis space_aware_infotaxis oracle
MOVIE_WORLD := runs/latest/movie/no_walls-puff.toml

run: setup
	$(PY) -m plumeseek reproduce --out runs/latest
	$(PY) -m plumeseek movie --config no_walls --set plume=puff --frames 2000 --out $(MOVIE_WORLD:.toml=.npz)
	for config in all_random no_walls fixed_start; do \
	  $(PY) -m plumeseek robustness --config $$config --policies $(ROBUSTNESS_POLICIES) runs/latest/$$config/policy.onnx \
	    --episodes 1000 --movie $(MOVIE_WORLD) --out runs/latest/robustness-$$config || exit 1; \
	done

test: setup lint ctest ctest-sanitize fuzz cpp-package pytest

setup: system-deps $(VENV)/.stamp-installed

# Debian packages, only when one of them is missing.
system-deps:
	@if ! command -v cmake >/dev/null || ! command -v ninja >/dev/null || ! command -v g++ >/dev/null || ! command -v clang++ >/dev/null \
	   || ! command -v clang-format >/dev/null \
	   || [ ! -f /usr/include/eigen3/Eigen/Core ] || [ ! -f /usr/include/gtest/gtest.h ] \
	   || ! $(PYTHON) -c 'import venv, ensurepip' 2>/dev/null; then \
	  echo "installing Debian packages: $(APT_PACKAGES)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(APT_PACKAGES); \
	fi
	@# libFuzzer and the sanitizer runtimes: the Debian packages of the installed clang's version.
	@if [ ! -f "$$(clang++ -print-file-name=libclang_rt.fuzzer-$$(uname -m).a)" ]; then \
	  major=$$(clang++ --version | sed -n 's/.*clang version \([0-9]*\).*/\1/p'); \
	  echo "installing libFuzzer for clang $$major"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libfuzzer-$$major-dev libclang-rt-$$major-dev; \
	fi

# The virtual environment with the build tools at the versions of constraints.txt.
$(VENV)/.stamp-venv: constraints.txt
	@[ -x $(PY) ] || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip -c constraints.txt scikit-build-core pybind11
	touch $@

# The package (its C++ module built by scikit-build-core) and its dependencies, reinstalled when
# a source or pyproject.toml changes; pip skips dependencies that are already current. Every
# dependency comes at its version in constraints.txt, those the docs' numbers came from.
$(VENV)/.stamp-installed: $(VENV)/.stamp-venv pyproject.toml constraints.txt CMakeLists.txt $(SOURCES)
	$(PY) -m pip install -q --no-build-isolation -c constraints.txt ".[test,sweep]"
	touch $@

# Python lint and format (ruff, configured in pyproject.toml) and the C++ format (.clang-format).
CXX_SOURCES = $(shell git ls-files '*.cpp' '*.hpp' 2>/dev/null || find cpp tests examples -name '*.[ch]pp')
lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	clang-format --dry-run -Werror $(CXX_SOURCES)

ctest: system-deps
	cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
	cmake --build $(BUILD)
	ctest --test-dir $(BUILD) --output-on-failure

# The library and its GoogleTest suite under AddressSanitizer and UndefinedBehaviorSanitizer.
ctest-sanitize: system-deps
	cmake -S . -B $(SANITIZE_BUILD) -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DPLUMESEEK_SANITIZE=address,undefined >/dev/null
	cmake --build $(SANITIZE_BUILD)
	ctest --test-dir $(SANITIZE_BUILD) --output-on-failure

# Every libFuzzer target for FUZZ_RUNS inputs, from the seed corpus of tests/fuzz/corpus (new
# inputs go to build/fuzz/corpus, never into the tree); a crash or a broken invariant fails. The
# working corpus starts empty on every run, so a reused checkout fuzzes what a clean clone does,
# in the same time, instead of replaying a corpus that grows from run to run.
fuzz: system-deps
	cmake -S . -B $(FUZZ_BUILD) -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DPLUMESEEK_FUZZ=ON >/dev/null
	cmake --build $(FUZZ_BUILD)
	@for target in $(FUZZ_TARGETS); do \
	  rm -rf $(FUZZ_BUILD)/corpus/$$target; mkdir -p $(FUZZ_BUILD)/corpus/$$target; \
	  if ! $(FUZZ_BUILD)/$$target $(FUZZ_BUILD)/corpus/$$target tests/fuzz/corpus/$$target -runs=$(FUZZ_RUNS) -seed=1 \
	       -print_final_stats=1 -artifact_prefix=$(FUZZ_BUILD)/ >$(FUZZ_BUILD)/$$target.log 2>&1; then \
	    tail -n 40 $(FUZZ_BUILD)/$$target.log; echo "fuzz: $$target failed (input in $(FUZZ_BUILD)/, log $(FUZZ_BUILD)/$$target.log)"; exit 1; \
	  fi; \
	  echo "fuzz: $$target $$(grep -o 'Done [0-9]* runs in [0-9]* second(s)' $(FUZZ_BUILD)/$$target.log), $$(grep -o 'stat::average_exec_per_sec: *[0-9]*' $(FUZZ_BUILD)/$$target.log)"; \
	done

# The library built shared and installed into a fresh prefix as a CMake package, then a downstream
# project (tests/cpp_package) and the robot loop example (examples/cpp) that find it, link it and run.
cpp-package: system-deps
	cmake -S . -B $(SHARED_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DBUILD_SHARED_LIBS=ON -DBUILD_TESTING=OFF >/dev/null
	cmake --build $(SHARED_BUILD)
	rm -rf $(PACKAGE_PREFIX) build/downstream
	cmake --install $(SHARED_BUILD) --prefix $(PACKAGE_PREFIX) >/dev/null
	cmake -S tests/cpp_package -B build/downstream -G Ninja -DCMAKE_PREFIX_PATH=$(abspath $(PACKAGE_PREFIX)) >/dev/null
	cmake --build build/downstream
	build/downstream/downstream
	cmake -S examples/cpp -B build/robot_loop -G Ninja -DCMAKE_PREFIX_PATH=$(abspath $(PACKAGE_PREFIX)) >/dev/null
	cmake --build build/robot_loop
	build/robot_loop/robot_loop examples/robot_log.txt | tail -n 2

# One worker per core; a file's tests stay on one worker, so its module fixtures run once.
pytest: $(VENV)/.stamp-installed
	$(PY) -m pytest -q -n auto --dist loadfile

bench: setup
	$(PY) benchmarks/bench_sim.py

clean:
	rm -rf build $(VENV)
