# biped: every target bootstraps itself on a fresh machine.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Debian bookworm packages: ROS 1 (for the live node and its tests), urdfdom's check_urdf, ffmpeg for videos,
# Mesa EGL for offscreen rendering, Xvfb and xdotool for the test of `biped play`'s window.
DEB_PACKAGES := python3-rospy python3-rosmaster python3-roslaunch python3-dynamic-reconfigure \
	python3-sensor-msgs python3-trajectory-msgs python3-tf2-msgs python3-std-msgs python3-geometry-msgs \
	python3-rosbag python3-rostopic python3-rosnode \
	ros-robot-state-publisher liburdfdom-tools ffmpeg libegl1 libegl-mesa0 libgl1-mesa-dri xvfb xdotool
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
export MUJOCO_GL ?= egl
# The environment may set PYTHONDONTWRITEBYTECODE (this machine's does). The install does not byte-compile
# (--no-compile, below), so no bytecode would ever be cached, and every process of the tests (pytest workers, CLI
# subprocesses, Ray workers, ROS nodes) would compile torch, JAX and SB3 from source again: `import torch` took 9.4 s
# here instead of 3.5 s. make's commands let Python cache the bytecode of what they import, once.
unexport PYTHONDONTWRITEBYTECODE
DEMO_OUT ?= runs/demo

.PHONY: install debs lock demo test lint typecheck pytest bench clean

install: $(STAMP)

debs:
	@missing=""; for p in $(DEB_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
		echo "installing Debian packages:$$missing"; \
		$(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends $$missing; \
	fi

$(STAMP): pyproject.toml requirements.lock | debs
	@$(MAKE) --no-print-directory debs
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	# A venv made before has Debian's dist-packages on its path (below): off while pip installs and checks.
	rm -f $$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/zz_debian_ros.pth
	$(BIN)/pip install -q --upgrade pip
	# --no-compile: no byte-compiling every file of torch, jax and ray at install; what is imported compiles on first use.
	# The locked set first (every install the same), then the project itself with everything it declares.
	$(BIN)/pip install -q --no-compile -r requirements.lock
	$(BIN)/pip install -q --no-compile --no-deps -e '.[dev]'
	$(BIN)/pip check
	# Debian's ROS 1 is built for the system Python 3.11: append its dist-packages *after* the venv's own
	# site-packages, so `import rospy` works and the venv's pinned numpy/yaml still win.
	echo /usr/lib/python3/dist-packages > $$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/zz_debian_ros.pth
	touch $(STAMP)

# Resolve pyproject.toml's ranges afresh in a scratch venv and pin the result in requirements.lock.
lock:
	rm -rf build/lock-venv
	$(PYTHON) -m venv build/lock-venv
	build/lock-venv/bin/pip install -q --upgrade pip
	build/lock-venv/bin/pip install -q --no-compile -e '.[dev]'
	{ echo "# The exact environment \`make install\` builds (Python 3.11, Linux x86_64, CPU). Regenerate with \`make lock\`."; \
	  echo "# pyproject.toml states the ranges a library install accepts; this file pins one tested set of them."; \
	  build/lock-venv/bin/pip freeze --exclude-editable | grep -v '^biped'; } > requirements.lock
	rm -rf build/lock-venv

demo: install
	$(BIN)/biped model info
	$(BIN)/biped model export --urdf $(DEMO_OUT)/biped.urdf --mjcf $(DEMO_OUT)/biped.xml
	$(BIN)/biped walk --out $(DEMO_OUT)

lint: install
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

typecheck: install
	$(BIN)/mypy

pytest: install
	$(BIN)/pytest

# mypy beside pytest: the tests' first minutes (the ROS and Ray modules) keep pace with the wall clock and leave a
# core to spare; either one failing fails the target.
test: lint
	@$(MAKE) --no-print-directory -j2 typecheck pytest

bench: install
	$(BIN)/python benchmarks/bench_batch.py
	$(BIN)/python benchmarks/bench_env.py
	$(BIN)/python benchmarks/bench_train.py
	$(BIN)/python benchmarks/bench_servo.py
	$(BIN)/python benchmarks/bench_learners.py

clean:
	rm -rf $(VENV) runs build *.egg-info src/*.egg-info .mypy_cache .ruff_cache .pytest_cache
