# The README's two commands: `make run` and `make test`. Both set up what they need.
PY := .venv/bin/python
SCENE ?= sample_scenes/courtyard

.PHONY: setup run test bench lint sky-example

setup:
	@scripts/bootstrap.sh test

run: setup
	$(PY) -m app gui $(SCENE)

test: setup
	SKYLIGHT_REQUIRE_GL=1 $(PY) -m pytest -q
	.venv/bin/lint-imports

bench:
	@scripts/bootstrap.sh test,bench
	$(PY) -m app bench --out out/bench

sky-example: setup
	$(PY) -m app sky --sky cie --cie-type 1 --diffuse-illuminance 10000 --horizontal
