"""Fitting fatigue rates to data: the data files and the least-squares fit."""
