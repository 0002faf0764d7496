"""Running a scene: its kind, its LAMMPS deck, its packing, the run lifecycle and its launchers."""
