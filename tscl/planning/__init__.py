"""A grid before and during a run: --only selection and job status, the cost model and its
calibration, the teacher-collapse notes and the progress display."""
