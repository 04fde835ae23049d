from tscl.cli import app

app(prog_name="tscl")
