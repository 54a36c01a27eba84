"""Benchmarks behind ``drake-dmp bench``: learning (Table 2), MPC latency, fit solvers."""
