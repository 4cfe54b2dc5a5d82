# Two commands do all set-up on a fresh machine: `make demo` and `make test` (both bootstrap first).
.PHONY: bootstrap demo test bench clean

bootstrap:
	@bash scripts/bootstrap.sh

demo: bootstrap
	@bash scripts/demo.sh

test: bootstrap
	@bash scripts/run_tests.sh

bench: bootstrap
	@bash -c 'source scripts/env.sh && python tests/benchmarks/bench_bridge.py && python tests/benchmarks/bench_bridge_period.py && \
	  python tests/benchmarks/bench_raycast.py && python tests/benchmarks/bench_perception.py && \
	  python tests/benchmarks/bench_policy.py && python tests/benchmarks/bench_lowlevel_env.py && python tests/benchmarks/bench_highlevel_env.py'

clean:
	rm -rf build install log outputs
