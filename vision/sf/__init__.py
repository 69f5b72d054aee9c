"""Structured Forests edge detection: features, model files, inference, training, evaluation."""
