"""Helpers shared by the tests: the golden corpus and the reference-view of DNA content."""
