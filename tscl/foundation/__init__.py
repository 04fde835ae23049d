"""The bottom layer: errors, seeding, atomic writes, the terminal, process lifetime and signals,
the crash tests' kill hook, usable CPUs and plugins. Imports nothing else of tscl."""
