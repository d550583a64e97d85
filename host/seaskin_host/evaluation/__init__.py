"""Scoring exported models on datasets, with plots a person can look at."""
