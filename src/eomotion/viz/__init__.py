"""Figures and the rally's HTML report; they read traces and result files only."""
