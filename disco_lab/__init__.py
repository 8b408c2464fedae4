"""The laboratory: evaluations, benchmarks, data generation, training and soak runs of the DISCO cell."""
