"""One job and its store: the CMDP loop (loop.py), its rows, the store they live in (and what
older versions wrote), and the runner that resumes a job from its checkpoint."""
