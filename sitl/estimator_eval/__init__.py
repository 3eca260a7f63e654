"""Estimator evaluation harness: seeded SITL flights recorded with truth beside the sensor data
(recording), replayed through the navigation filter's forms (replay), judged by RMSE, bias
convergence time and NEES / NIS against chi-square bounds (metrics), with the tuning of each IMU
preset (tuning). bench/bench_estimators.py prints the speed, accuracy and consistency tables."""
