"""Estimator evaluation harness: seeded SITL flights recorded with truth beside the sensor data
(recording), replayed through the navigation filter's forms (replay), judged by RMSE, bias
convergence time and NEES / NIS against chi-square bounds (metrics). `python -m
sitl.estimator_eval` prints the tables; bench/bench_estimators.py adds the timing."""
