# The README's two commands: `make run` (setup, then the main job) and `make test` (setup, then
# ctest and pytest). Setup installs only what is missing and reuses a current .venv.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BUILD := build/cmake
APT_PACKAGES := cmake ninja-build g++ libeigen3-dev libgtest-dev python3-dev python3-venv
SOURCES := $(shell find cpp python -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.py' -o -name '*.pyi' -o -name '*.json' \) 2>/dev/null)

.PHONY: run test setup system-deps ctest pytest bench clean

run: setup
	$(PY) -m plumeseek reproduce --out runs/latest

test: setup ctest pytest

setup: system-deps $(VENV)/.stamp-installed

# Debian packages, only when one of them is missing.
system-deps:
	@if ! command -v cmake >/dev/null || ! command -v ninja >/dev/null || ! command -v g++ >/dev/null \
	   || [ ! -f /usr/include/eigen3/Eigen/Core ] || [ ! -f /usr/include/gtest/gtest.h ] \
	   || ! $(PYTHON) -c 'import venv, ensurepip' 2>/dev/null; then \
	  echo "installing Debian packages: $(APT_PACKAGES)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(APT_PACKAGES); \
	fi

# The virtual environment with the build tools; made once, then reused.
$(VENV)/.stamp-venv:
	@[ -x $(PY) ] || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip "scikit-build-core>=0.10" "pybind11>=3"
	touch $@

# The package (its C++ module built by scikit-build-core) and its dependencies, reinstalled when
# a source or pyproject.toml changes; pip skips dependencies that are already current.
$(VENV)/.stamp-installed: $(VENV)/.stamp-venv pyproject.toml CMakeLists.txt $(SOURCES)
	$(PY) -m pip install -q --no-build-isolation ".[test]"
	touch $@

ctest: system-deps
	cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
	cmake --build $(BUILD)
	ctest --test-dir $(BUILD) --output-on-failure

pytest: $(VENV)/.stamp-installed
	$(PY) -m pytest -q

bench: setup
	$(PY) benchmarks/bench_sim.py

clean:
	rm -rf build $(VENV)
