"""Surrogate models of the membrane dataset: omega classifiers and the shape regressor.

features.py picks and scales the inputs, xgb.py and nets.py fit the models, metrics.py scores
them, io.py saves and loads them, train.py runs one model end to end for a workflow rule.
"""
