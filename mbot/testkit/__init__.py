"""Rigs shared by the tests and the benchmarks: synthetic worlds, fuzzers, node rigs, a live LCM listener."""
