# The README's two commands: `make run` and `make test`. Both set up what they need.
PY := .venv/bin/python
SCENE ?= sample_scenes/courtyard

.PHONY: setup run test bench lint sky-example

setup:
	@scripts/bootstrap.sh test

run: setup
	@if [ -n "$$DISPLAY" ] || [ -n "$$WAYLAND_DISPLAY" ]; then \
		$(PY) -m app gui $(SCENE); \
	else \
		echo "make run: no display; rendering the GUI once under Xvfb into out/run.png instead"; \
		mkdir -p out && xvfb-run -a -s "-screen 0 1280x800x24" $(PY) -m app gui $(SCENE) --screenshot out/run.png --quit; \
	fi

test: setup
	SKYLIGHT_REQUIRE_GL=1 $(PY) -m pytest -q
	.venv/bin/lint-imports

bench:
	@scripts/bootstrap.sh test,bench
	$(PY) -m app bench --out out/bench

sky-example: setup
	$(PY) -m app sky --sky cie --cie-type 1 --diffuse-illuminance 10000 --horizontal
