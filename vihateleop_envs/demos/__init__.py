"""Demonstrations: the raw episode format, the recorder, scripted experts and the collection CLI."""
