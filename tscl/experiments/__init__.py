"""The experiment language: what a job is (spec.py) and the TOML files that declare jobs
(parser.py, with the built-in scales and suite defaults beside it)."""
