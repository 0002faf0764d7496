"""The Jinja2 templates of the LAMMPS decks and batch scripts (package data, read by decks and study.schedulers)."""
