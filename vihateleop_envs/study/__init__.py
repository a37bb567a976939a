"""Haptic-feedback study tooling: protocols, counterbalanced schedules, the runner, the analysis."""
